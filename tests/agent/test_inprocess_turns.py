"""In-process (ASGI transports) a step's awaits can all complete without suspending: the
session loop must still give the event loop a turn every step, or one session would run
to its end before any other task (another session, a progress poll, Ctrl-C) ran."""

from __future__ import annotations

import asyncio

import pytest

from trustlab.system import inprocess_system

ITERATIONS = 100_000


@pytest.mark.timeout(60)  # without the turns this hangs: the first session never lets go
async def test_inprocess_sessions_take_turns_and_answer_polls():
    async with inprocess_system() as clients:
        agent = clients["agent"]
        ids = []
        for seed in (1, 2):
            r = await agent.post("/sessions", json={"instructor": "reliable", "iterations": ITERATIONS, "seed": seed})
            assert r.status_code == 201, r.text
            ids.append(r.json()["id"])
        seen = {i: 0 for i in ids}
        for _ in range(200):  # a poll gets its turn while both sessions run
            await asyncio.sleep(0.02)
            for i in ids:
                seen[i] = (await agent.get(f"/sessions/{i}")).json()["steps_done"]
            if all(10 <= n for n in seen.values()):
                break
        assert all(10 <= n < ITERATIONS for n in seen.values()), seen
