"""Experiment shards: [index, count] posts give the whole experiment's runs, split, exactly."""

from __future__ import annotations

import asyncio

import pytest

from trustlab.system import inprocess_system

PROTOCOL = {"instructors": ["reliable", "random"], "runs": 3, "iterations": 12, "seed": 11}


@pytest.fixture
async def agent(tmp_path):
    async with inprocess_system(db=tmp_path / "agent.sqlite") as clients:
        yield clients["agent"]


async def finished(agent, body: dict) -> dict:
    r = await agent.post("/experiments", json=body)
    assert r.status_code == 201, r.text
    info = r.json()
    while info["status"] == "running":
        await asyncio.sleep(0.05)
        info = (await agent.get(f"/experiments/{info['id']}")).json()
    assert info["status"] == "done", info
    return info


async def runs_of(agent, info: dict) -> dict[tuple[str, int], tuple[dict, list[dict]]]:
    """(instructor, run) -> (session config, its step records)."""
    out = {}
    for s in info["sessions"]:
        steps = (await agent.get(f"/sessions/{s['id']}/steps")).json()
        out[(s["instructor"], s["config"]["run"])] = (s["config"], steps)
    return out


async def test_shards_split_the_whole_experiment_exactly(agent):
    whole = await finished(agent, PROTOCOL)
    everything = await runs_of(agent, whole)
    order = [(name, run) for name in PROTOCOL["instructors"] for run in range(PROTOCOL["runs"])]
    assert list(everything) == order
    seen = {}
    for index in range(4):  # 4 shards of 6 runs: positions {0, 4}, {1, 5}, {2}, {3}
        shard = await finished(agent, PROTOCOL | {"shard": [index, 4]})
        mine = await runs_of(agent, shard)
        assert list(mine) == order[index::4]
        assert shard["steps_total"] == shard["steps_done"] == len(mine) * PROTOCOL["iterations"]
        # the same seeds, run indices, configs and so the very same steps as in the whole experiment
        assert mine == {key: everything[key] for key in mine}
        # the summary is the shard's own: its runs only
        finals = {name: [steps[-1]["cumulative_reward"] for (n, _), (_, steps) in mine.items() if n == name]
                  for name in PROTOCOL["instructors"]}
        assert {n: v["final_rewards"] for n, v in shard["summary"]["instructors"].items()} == \
            {n: f for n, f in finals.items() if f}
        seen |= mine
    assert seen == everything  # together, the shards are the whole experiment, each run once


async def test_one_shard_of_one_is_the_whole_experiment(agent):
    whole = await finished(agent, PROTOCOL | {"iterations": 3})
    shard = await finished(agent, PROTOCOL | {"iterations": 3, "shard": [0, 1]})
    assert await runs_of(agent, shard) == await runs_of(agent, whole)


@pytest.mark.parametrize("shard, says", [
    ([2, 2], "0 <= index < count <= 1000"),
    ([-1, 2], "0 <= index < count <= 1000"),
    ([0, 0], "0 <= index < count <= 1000"),
    ([0, 1001], "0 <= index < count <= 1000"),
    ([6, 10], "holds no run: the experiment has 6 run(s)"),
    ([True, 2], "valid integer"),
    ([0.5, 2], "valid integer"),  # (0.0 is an integer, in JSON Schema as in the document)
    (["0", "2"], "valid integer"),
    ([0], "required"),
    ([0, 1, 2], "at most 2"),
    ("0/2", "valid tuple"),
    ({"index": 0, "count": 2}, "valid tuple"),
])
async def test_a_bad_shard_is_refused_and_says_why(agent, shard, says):
    r = await agent.post("/experiments", json=PROTOCOL | {"shard": shard})
    assert r.status_code == 422, r.text
    assert says in r.text, r.text
    assert "shard" in r.text
    assert (await agent.get("/sessions")).json() == []  # nothing started
