"""The two-robot task as a PettingZoo parallel env (trustlab/envs/scaffolding.py)."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pettingzoo", reason="pettingzoo is not installed (pip install -e '.[gym]')")

from pettingzoo.test import parallel_api_test  # noqa: E402

from domain.caregiver import Caregiver, caregiver_seed  # noqa: E402
from domain.sarsa import LearnerParams  # noqa: E402
from domain.step import LearnerState, Perception  # noqa: E402
from trustlab.core import CoreSystem  # noqa: E402
from trustlab.envs.scaffolding import ScaffoldingEnv  # noqa: E402
from trustlab.scaffold import run_session  # noqa: E402


@pytest.fixture(scope="module")
def system():
    return CoreSystem.of()


def _seen(cell: int, info: dict) -> Perception:
    return Perception(cell, info["energy"], info["relation"], info["recalled"], info["overlap"], info["frame"])


def test_the_pettingzoo_api(system):
    parallel_api_test(ScaffoldingEnv(max_steps=30, system=system), num_cycles=40)


def test_the_study_pair_on_the_env_is_the_scaffold_run(system):
    seed, steps = 11, 40
    expected = run_session(system, "caregiver-base", 0, seed, steps, robot="sim:nao", params=LearnerParams(),
                           trust=None)
    env = ScaffoldingEnv(max_steps=steps, system=system)
    obs, infos = env.reset(seed=seed)
    learner, caregiver = LearnerState(LearnerParams(), 20, seed), Caregiver("base", 20, caregiver_seed(seed))
    learner.begin(_seen(obs["learner"], infos["learner"]))
    caregiver.begin(_seen(obs["caregiver"], infos["caregiver"]))
    got, rewards = [], []
    while env.agents:
        # the learner's action already holds the caregiver's advice where it asked: both robots name it
        obs, reward, _, _, infos = env.step({"learner": learner.action, "caregiver": learner.action})
        outcome = learner.outcome(_seen(obs["learner"], infos["learner"]))
        assert outcome.reward == reward["learner"]
        advice = caregiver.advise(learner.action)[0] if outcome.asks else None
        record = learner.record(outcome, learner.draws(infos["learner"]["step"]), advice)
        caregiver.apply(caregiver.record(record, _seen(obs["caregiver"], infos["caregiver"])))
        learner.apply(record)
        got.append(record.as_dict())
        rewards.append(reward["caregiver"])
    assert got == expected.steps
    assert rewards == [s["reward"] for s in expected.caregiver_steps]  # the caregiver's own rewards


def test_after_a_negative_reward_the_learner_takes_the_caregivers_suggestion(system):
    env = ScaffoldingEnv(max_steps=200, system=system)
    obs, _ = env.reset(seed=3, options={"start": 0})
    rng = np.random.default_rng(0)
    last, asked = 1.0, 0
    while env.agents:
        proposed, suggested = (int(c) for c in rng.integers(20, size=2))
        obs, reward, _, trunc, infos = env.step({"learner": proposed, "caregiver": suggested})
        taken = suggested if last < 0 else proposed
        assert obs == {"learner": taken, "caregiver": taken} and infos["learner"]["asked"] == (last < 0)
        for agent in ("learner", "caregiver"):
            info = infos[agent]
            assert reward[agent] == (1.0 if info["previous_energy"] >= info["energy"] else -1.0)
        asked += last < 0
        last = reward["learner"]
    assert asked > 0 and trunc == {"learner": True, "caregiver": True}
    again = ScaffoldingEnv(max_steps=5, system=system)
    a, _ = again.reset(seed=8)
    b, _ = again.reset(seed=8)
    assert a == b
    with pytest.raises(ValueError, match="missing"):
        again.step({"learner": 1})
    with pytest.raises(ValueError, match="caregiver's action"):
        again.step({"learner": 1, "caregiver": 20})
    with pytest.raises(ValueError, match="simulated robot"):
        ScaffoldingEnv(learner_robot="tcp://10.0.0.1:9559", system=system)
