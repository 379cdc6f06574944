"""The core's agent cancels as the service's does: stopped between two steps, steps kept."""

from __future__ import annotations

import asyncio

import pytest

from domain.errors import NotFound
from services.agent.schemas import ExperimentCreate
from trustlab.core import core_system


async def test_a_cancelled_core_experiment_keeps_its_steps_and_stops(tmp_path):
    async with core_system(db=tmp_path / "agent.sqlite") as (agent, _):
        info = await agent.create_experiment(ExperimentCreate(instructors=["reliable", "random"], runs=1,
                                                               iterations=100_000, seed=3))
        while (info := await agent.experiment(info.id)).steps_done < 20:
            await asyncio.sleep(0.01)
        cancelled = await agent.cancel_experiment(info.id)
        assert cancelled.status == "cancelled"
        assert {s.status for s in cancelled.sessions} == {"cancelled"}
        kept = {s.id: len(await agent.steps(s.id)) for s in cancelled.sessions}
        assert sum(kept.values()) == cancelled.steps_done >= 20
        await asyncio.sleep(0.2)  # nothing steps any more
        assert {s.id: len(await agent.steps(s.id)) for s in cancelled.sessions} == kept
        for s in cancelled.sessions:  # the records run 1..n without a gap: stopped between two steps
            assert [r["step"] for r in await agent.steps(s.id)] == list(range(1, kept[s.id] + 1))
        with pytest.raises(NotFound):
            await agent.cancel_experiment("no-such-experiment")
