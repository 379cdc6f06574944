"""The records of every driver of the learner, pinned for fixed seeds.

Each driver runs the learner in a world for a few steps: the agent's sessions on the core
transport and over the services in one process, the scaffold's runs (each caregiver
condition, trust transfer, and a run with an instructor of the first study), the Gymnasium
env's ``study_learner``, the two-robot env under a fixed policy, and the Gymnasium
comparison's learners (bench/gym_compare.py). Each test holds the sha256 of the canonical
JSON (``json.dumps(sort_keys=True)``) of that driver's records (the step records, the
caregiver's, the final Q, energies and visits), so a change to how the learner is driven
that moves any record, draw or float fails here.

The records are those of the default perception (the memory's settings with no
``TRUSTLAB_MEMORY_*`` variable set) on the built-in scene. A deliberate change of what a run
records (its perception, camera, rule) changes these hashes: then print the new ones with
``.venv/bin/python tests/test_one_loop.py`` and say why in the commit.
"""

from __future__ import annotations

import asyncio
import hashlib
import json
import os
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
#: the memory's settings the pinned records were made under: none set (the defaults)
MEMORY_VARIABLES = [k for k in os.environ if k.startswith("TRUSTLAB_MEMORY_")]

PINNED = {
    "core-experiment": "884ee95e25fbfa4049983893bb4809fedce28a8ed41ee3f36ecf17107f6e7b00",
    "inprocess-session": "1ad4567dcb142504270804b4165da8f3c819e0e4d266f149482015038369bbb0",
    "scaffold": "73d7f82bf368a6bd34c1a13175ecad72a781ec6d41c550b10dae867f186ccedb",
    "study-learner": "6efd8cf362574d0c97938b186d1d568087b28dbd60b7c6d8e0ca20914d801732",
    "scaffolding-env": "bced57649ea7b8bd23132701e3912d22f9360604beb83567a9ecab5dbb80c6db",
    "gym-compare": "4a431b0e6eb275e88523a8f6a4778091ec38b973029098b5741c8fe8cda46d22",
}


def digest(records) -> str:
    return hashlib.sha256(json.dumps(records, sort_keys=True).encode()).hexdigest()


# -- the drivers ----------------------------------------------------------------------------


def core_experiment() -> dict:
    """An experiment of the agent on the core transport: one session per instructor, 30 steps."""
    from services.agent.schemas import ExperimentCreate
    from trustlab.core import core_system

    async def go() -> dict:
        async with core_system() as (agent, _):
            req = ExperimentCreate(instructors=["reliable", "less-reliable", "random", "mixed", "adversarial"],
                                   runs=1, iterations=30, seed=5, params_by_instructor={"mixed": {"reliability": 0.6}})
            info = await agent.create_experiment(req)
            await asyncio.gather(*agent.tasks.values())
            out = {}
            for s in info.sessions:
                row = agent.store.session(s.id)
                assert row["status"] == "done", row
                out[row["config"]["instructor"]] = {"seed": row["config"]["seed"], "start": row["start"],
                                                    "steps": agent.store.steps(s.id), "final": row["final"]}
            return out

    return asyncio.run(go())


def inprocess_session() -> dict:
    """A session of the agent's app over the services in one process (httpx over ASGI)."""
    from trustlab.system import inprocess_system

    async def go() -> dict:
        async with inprocess_system() as clients:
            agent = clients["agent"]
            body = {"instructor": "less-reliable", "iterations": 30, "seed": 21}
            session_id = (await agent.post("/sessions", json=body)).json()["id"]
            for _ in range(1200):
                info = (await agent.get(f"/sessions/{session_id}")).json()
                if info["status"] in ("done", "failed"):
                    break
                await asyncio.sleep(0.02)
            assert info["status"] == "done", info
            steps = (await agent.get(f"/sessions/{session_id}/steps")).json()
            record = (await agent.get(f"/sessions/{session_id}/record")).json()
        return {"steps": steps, "final": {k: record[k] for k in ("q", "energy_total", "visits", "seed")}}

    return asyncio.run(go())


def scaffold_runs() -> dict:
    """``trustlab.scaffold.run_session``: each caregiver condition, trust transfer, and the reliable
    instructor (how the trust component is learnt), 30 steps each."""
    from domain.sarsa import LearnerParams
    from trustlab.core import CoreSystem
    from trustlab.scaffold import run_session

    system = CoreSystem.of()
    trust = np.random.default_rng(4).uniform(-0.5, 1.0, size=(20, 20))
    out = {}
    for k, condition in enumerate(("caregiver-tom", "caregiver-trust", "caregiver-base", "trust-transfer",
                                   "reliable")):
        robot = "sim:pepper" if condition == "reliable" else "sim:nao"
        run = run_session(system, condition, k, 1000 + k, 30, robot=robot, params=LearnerParams(),
                          trust=None if condition == "reliable" else trust)
        rec = run.record
        out[condition] = {"steps": run.steps, "start": rec.meta["start"], "q": rec.q.tolist(),
                          "energy_total": rec.energy_total.tolist(), "visits": rec.visits.tolist(),
                          "suggestions": rec.suggestions}
        if run.caregiver is not None:
            c = run.caregiver
            out[condition]["caregiver"] = {
                "steps": run.caregiver_steps, "seed": c.seed, "q": c.q.tolist(), "tom": run.tom.tolist(),
                "energy_total": c.energy_total.tolist(), "visits": c.visits.tolist(),
                "suggestions_from": c.meta["suggestions_from"]}
    return out


def study_learner_runs() -> dict:
    """The agent's learner on the Gymnasium env, for two instructors."""
    import gymnasium as gym

    import trustlab.envs  # noqa: F401
    from trustlab.envs.visual_recall import study_learner

    out = {}
    for instructor, seed in (("reliable", 8), ("random", 9)):
        env = gym.make(trustlab.envs.ENV_ID, instructor=instructor, max_steps=40)
        out[instructor] = [r.as_dict() for r in study_learner(env, seed)]
    return out


def scaffolding_env_run() -> list:
    """The two-robot env under a fixed policy: every observation, reward and info."""
    from trustlab.envs.scaffolding import ScaffoldingEnv

    env = ScaffoldingEnv(max_steps=30)
    obs, infos = env.reset(seed=12)
    out = [{"obs": obs, "infos": infos}]
    rng = np.random.default_rng(12)
    while env.agents:
        proposed, suggested = (int(c) for c in rng.integers(20, size=2))
        obs, rewards, _, truncations, infos = env.step({"learner": proposed, "caregiver": suggested})
        out.append({"obs": obs, "rewards": rewards, "infos": infos, "truncations": truncations})
    return out


def gym_compare_runs() -> dict:
    """bench/gym_compare.py's ``run`` for each of its learners and instructors."""
    import gymnasium as gym

    import trustlab.envs  # noqa: F401
    from domain.sarsa import LearnerParams
    from domain.step import run_seed

    sys.path.insert(0, str(ROOT / "bench"))
    try:
        import gym_compare
    finally:
        sys.path.remove(str(ROOT / "bench"))
    out = {}
    for i, instructor in enumerate(("reliable", "random")):
        env = gym.make(trustlab.envs.ENV_ID, instructor=instructor, max_steps=40)
        for learner in gym_compare.LEARNERS:
            out[f"{learner}/{instructor}"] = [gym_compare.run(env, learner, run_seed(3, i, k), LearnerParams())
                                              for k in range(2)]
    return out


DRIVERS: dict[str, Callable[[], object]] = {
    "core-experiment": core_experiment,
    "inprocess-session": inprocess_session,
    "scaffold": scaffold_runs,
    "study-learner": study_learner_runs,
    "scaffolding-env": scaffolding_env_run,
    "gym-compare": gym_compare_runs,
}


@pytest.fixture(autouse=True)
def default_memory(monkeypatch):
    for name in MEMORY_VARIABLES:
        monkeypatch.delenv(name)


@pytest.mark.parametrize("driver", list(DRIVERS))
def test_each_drivers_records_are_todays(driver):
    if driver in ("study-learner", "gym-compare", "scaffolding-env"):
        pytest.importorskip("gymnasium", reason="gymnasium is not installed (pip install -e '.[gym]')")
    if driver == "scaffolding-env":
        pytest.importorskip("pettingzoo", reason="pettingzoo is not installed (pip install -e '.[gym]')")
    records = DRIVERS[driver]()
    assert records, driver
    assert digest(records) == PINNED[driver], f"the {driver} records changed"


# -- the loop itself ------------------------------------------------------------------------


class Counting:
    """An instructor of the core, its questions counted."""

    def __init__(self, inner) -> None:
        self.inner, self.asked = inner, []

    async def suggest(self, state: int, *, seed: int) -> int:
        self.asked.append(state)
        return await self.inner.suggest(state, seed=seed)


@pytest.fixture(scope="module")
def system():
    from trustlab.core import CoreSystem

    return CoreSystem.of()


def _begun(world, seed: int, **kwargs):
    from domain.sarsa import LearnerParams
    from domain.step import LearnerState, perceive, run_sync

    learner = LearnerState(LearnerParams(), 20, seed, **kwargs)
    learner.start = run_sync(perceive(world, learner.initial_state, learner.draws(0)))
    learner.begin(learner.start)
    return learner


def test_the_loop_asks_the_instructor_on_each_negative_reward_and_only_then(system):
    from domain.step import run_learner, run_sync
    from trustlab.core import CoreInstructor

    instructor = Counting(CoreInstructor(system.view, "random", {}))
    world = system.robot_world(instructor, robot="sim")
    learner = _begun(world, 7)
    records = []
    run_sync(run_learner(world, learner, 60, on_step=records.append))
    assert [r.step for r in records] == list(range(1, 61)) and learner.steps_done == 60
    negative = [r for r in records if r.reward < 0]
    assert negative and all(r.asked for r in negative) and not any(r.asked for r in records if r.reward > 0)
    assert instructor.asked == [r.action for r in negative]  # asked at the cell it looked at, once a step
    assert [r.next_action for r in negative] == [r.suggestion for r in negative]
    assert learner.interactions == len(negative) and learner.cumulative == sum(r.reward for r in records)

    alone = system.robot_world(None, robot="sim")
    learner = _begun(alone, 7)
    records = []
    run_sync(run_learner(alone, learner, 60, on_step=records.append))
    assert any(r.reward < 0 for r in records) and not any(r.asked or r.suggestion is not None for r in records)


def test_a_learner_rebuilt_from_its_records_continues_the_loop_where_it_stopped(system):
    from domain.step import LearnerState, run_learner, run_sync
    from trustlab.core import CoreInstructor

    def world():
        return system.robot_world(CoreInstructor(system.view, "less-reliable", {}), robot="sim")

    whole, whole_world = [], world()
    run_sync(run_learner(whole_world, _begun(whole_world, 3), 50, on_step=whole.append))
    cut_world = world()
    first = _begun(cut_world, 3)
    cut = []
    run_sync(run_learner(cut_world, first, 20, on_step=cut.append))
    assert first.steps_done == 20 and len(cut) == 20
    again = LearnerState(first.params, 20, 3)  # rebuilt as a resumed session is: the start, then the records
    again.begin(first.start)
    for record in cut:
        again.apply(record)
    assert np.array_equal(again.q, first.q) and (again.state, again.action) == (first.state, first.action)
    run_sync(run_learner(cut_world, again, 50, on_step=cut.append))
    assert [r.as_dict() for r in cut] == [r.as_dict() for r in whole]
    run_sync(run_learner(cut_world, again, 50, on_step=cut.append))  # done: nothing more
    assert len(cut) == 50


def test_the_callback_has_each_step_before_the_caregiver_is_told_it(system):
    from domain.caregiver import Caregiver, CaregiverRobot, caregiver_seed
    from domain.step import run_learner, run_sync

    seed = 9
    alongside = CaregiverRobot(Caregiver("base", 20, caregiver_seed(seed)), system.robot_world(None, robot="sim"))
    world = system.robot_world(alongside, robot="sim")
    learner = _begun(world, seed)
    run_sync(alongside.begin(learner.initial_state, seed))
    told_before = []
    run_sync(run_learner(world, learner, 30, on_step=lambda r: told_before.append(alongside.caregiver.steps_done)))
    assert told_before == list(range(30))
    assert [c.step for c in alongside.records] == list(range(1, 31))
    assert alongside.caregiver.suggestions == learner.interactions > 0
    run_sync(alongside.begin(learner.initial_state, seed))  # told again (a resumed session): nothing changes
    assert alongside.caregiver.steps_done == 30


@pytest.mark.parametrize("rule", ["sarsa", "q-learning", "bandit"])
def test_each_rules_td_error_after_is_its_error_taken_again_once_learnt(rule):
    from domain.sarsa import LearnerParams
    from domain.step import Perception

    sys.path.insert(0, str(ROOT / "bench"))
    try:
        pytest.importorskip("gymnasium", reason="gymnasium is not installed (pip install -e '.[gym]')")
        import gym_compare
    finally:
        sys.path.remove(str(ROOT / "bench"))
    learner = gym_compare.RULES[rule](LearnerParams(), 3, 5)  # three cells: self-loops come often
    rng = np.random.default_rng(5)
    learner.begin(Perception(learner.initial_state, 20, "mixture", None, 0.25, 0))
    loops = 0
    for k in range(1, 300):
        seen = Perception(learner.action, int(rng.integers(0, 40)), "mixture", None, 0.25, k)
        record = learner.record(learner.outcome(seen), learner.draws(k), int(rng.integers(3)))
        learner.apply(record)
        again = learner.td_error(record.state, record.action, record.reward, record.next_state, record.next_action)
        assert record.td_error_after == pytest.approx(again, abs=1e-12), k
        loops += (record.state, record.action) == (record.next_state, record.next_action)
    assert loops > 5


if __name__ == "__main__":  # print each driver's hash (and, given a folder, write its records there)
    for name in MEMORY_VARIABLES:
        del os.environ[name]
    dump = Path(sys.argv[1]) if len(sys.argv) > 1 else None
    for name, driver in DRIVERS.items():
        records = driver()
        if dump is not None:
            dump.mkdir(parents=True, exist_ok=True)
            (dump / f"{name}.json").write_text(json.dumps(records, sort_keys=True, indent=1))
        print(f'    "{name}": "{digest(records)}",')
