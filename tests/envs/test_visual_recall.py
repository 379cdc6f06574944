"""trustlab/VisualRecall-v0: the checker, seeding, Eq. 4 on real recalls, the instructors' advice."""

from __future__ import annotations

import asyncio
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from services.common.scene import default_scene
from services.memory.settings import DEFAULT_PERCEPTION
from trustlab.envs import ENV_ID

SCENE = default_scene()
STORED = set(SCENE.stored_cells())


def trajectory(env: gym.Env, seed: int, actions: list[int]) -> list[tuple]:
    obs, info = env.reset(seed=seed)
    out = [(obs, 0.0, info["energy"], info["advice"])]
    for a in actions:
        obs, r, _, _, info = env.step(a)
        out.append((obs, r, info["energy"], info["advice"]))
    return out


def test_passes_the_gymnasium_checker_without_warnings():
    env = gym.make(ENV_ID, max_steps=20)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    # ResourceWarnings are the garbage collector finding files other tests left open,
    # whenever it happens to run; the checker's own warnings are what this test is about
    assert [str(w.message) for w in caught if not issubclass(w.category, ResourceWarning)] == []


def test_spaces_and_truncation_after_max_steps():
    env = gym.make(ENV_ID, max_steps=5)
    assert env.observation_space == gym.spaces.Discrete(20) == env.action_space
    obs, _ = env.reset(seed=0, options={"start": 13})
    assert obs == 13
    flags = [env.step(k)[2:4] for k in (1, 2, 3, 4, 5)]
    assert flags == [(False, False)] * 4 + [(False, True)]


def test_same_seed_same_trajectory_and_another_seed_another():
    actions = [int(a) for a in np.random.default_rng(3).integers(20, size=40)]
    one, two = gym.make(ENV_ID), gym.make(ENV_ID)
    first = trajectory(one, 11, actions)
    assert trajectory(two, 11, actions) == first
    assert trajectory(one, 11, actions) == first  # reseeding the same env repeats it too
    other = trajectory(one, 12, actions)
    assert [t[2:] for t in other] != [t[2:] for t in first]  # films, recalls, advice all differ


def test_reward_is_eq4_on_the_energies_in_info():
    env = gym.make(ENV_ID, instructor="random")
    _, info = env.reset(seed=5)
    previous = info["energy"]
    assert info["previous_energy"] == previous
    rewards = []
    for a in np.random.default_rng(8).integers(20, size=60):
        _, r, _, _, info = env.step(int(a))
        assert info["previous_energy"] == previous
        assert r == (1.0 if info["previous_energy"] >= info["energy"] else -1.0)
        previous = info["energy"]
        rewards.append(r)
    assert set(rewards) == {1.0, -1.0}


def test_clean_cells_cost_less_than_their_variants():
    env = gym.make(ENV_ID, perception="clean")
    env.reset(seed=2)
    energy: dict[bool, list[int]] = {True: [], False: []}
    for cell in list(range(20)) * 3:
        _, _, _, _, info = env.step(cell)
        assert (info["kind"] == "stored") == (cell in STORED)
        energy[cell in STORED].append(info["energy"])
    clean, variants = np.mean(energy[True]), np.mean(energy[False])
    # under the clean perception light pixel noise mostly averages away (those cells cost
    # about what a clean copy does); heavy noise and the boxes keep the variants' mean high
    assert clean < variants / 5, (clean, variants)


def test_without_camera_stored_cells_cost_nothing():
    env = gym.make(ENV_ID, camera=None, perception="clean")
    env.reset(seed=0)
    energies = {cell: env.step(cell)[4]["energy"] for cell in range(20)}
    assert all(energies[c] == 0 for c in STORED)  # each stored pattern is a fixed point
    # the white boxes always cost; the pixel noise mostly averages away before the memory
    occluded = {c.id for c in SCENE.cells if c.kind == "occluded"}
    assert occluded and all(energies[c] > 0 for c in occluded)
    assert sum(energies[c] for c in set(range(20)) - STORED) > 5 * len(occluded)


@pytest.mark.parametrize(("name", "params", "allowed"), [
    ("reliable", {}, STORED),
    ("less-reliable", {}, set(range(20)) - STORED),
    ("mixed", {"reliability": 1.0}, STORED),
    ("mixed", {"reliability": 0.0}, set(range(20)) - STORED),
])
def test_advice_comes_from_the_configured_instructor(name, params, allowed):
    env = gym.make(ENV_ID, instructor=name, instructor_params=params, camera=None)
    _, info = env.reset(seed=4)
    advice = {info["advice"]} | {env.step(k % 20)[4]["advice"] for k in range(30)}
    assert advice <= allowed and len(advice) > 1


def test_refuses_what_it_cannot_do():
    with pytest.raises(ValueError, match="unknown instructor 'human'"):
        gym.make(ENV_ID, instructor="human")
    with pytest.raises(Exception, match="reliability"):
        gym.make(ENV_ID, instructor="mixed", instructor_params={"reliability": 2})
    env = gym.make(ENV_ID).unwrapped
    with pytest.raises(RuntimeError, match="reset"):
        env.step(0)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must be a cell 0..19"):
        env.step(20)
    with pytest.raises(ValueError, match="start"):
        env.reset(options={"start": 99})


def test_renders_the_last_camera_image():
    env = gym.make(ENV_ID, render_mode="rgb_array")
    env.reset(seed=0)
    env.step(3)
    image = env.render()
    assert image.shape == (480, 640, 3) and image.dtype == np.uint8


async def test_the_study_learner_on_the_env_is_the_agents_session_of_that_seed():
    """One step for both: the agent's session (its real app, in-process) and the agent's learner
    on the env give the very same records for one seed, frame numbers included."""
    from domain.step import StepRecord
    from trustlab.envs.visual_recall import study_learner
    from trustlab.system import inprocess_system

    seed, iterations = 21, 60
    async with inprocess_system() as clients:
        agent = clients["agent"]
        body = {"instructor": "less-reliable", "iterations": iterations, "seed": seed}
        session_id = (await agent.post("/sessions", json=body)).json()["id"]
        for _ in range(600):
            if (await agent.get(f"/sessions/{session_id}")).json()["status"] in ("done", "failed"):
                break
            await asyncio.sleep(0.05)
        steps = (await agent.get(f"/sessions/{session_id}/steps")).json()
    env = gym.make(ENV_ID, instructor="less-reliable", max_steps=iterations)
    records = [r.as_dict() for r in study_learner(env, seed)]
    assert len(steps) == iterations and any(s["asked"] for s in steps) and any(s["explored"] for s in steps)
    assert records == steps
    assert [StepRecord.from_dict(s).as_dict() for s in steps] == steps  # the record type is the JSON's


def test_perception_picks_the_memorys_profile_and_the_variable_sets_it(monkeypatch):
    monkeypatch.delenv("TRUSTLAB_MEMORY_PERCEPTION", raising=False)
    actions = [0, 5, 2, 9, 17, 13]
    clean = gym.make(ENV_ID, max_steps=10, perception="clean").unwrapped
    study = gym.make(ENV_ID, max_steps=10, perception="study").unwrapped
    assert gym.make(ENV_ID).unwrapped.perception.profile == DEFAULT_PERCEPTION
    assert (clean.perception.profile, clean.perception.order, clean.perception.energy) == ("clean", 3, "flips")
    assert (study.perception.profile, study.perception.order, study.perception.energy) == ("study", 2, "study")
    study_energies = [e for _, _, e, _ in trajectory(study, 4, actions)]
    assert study_energies != [e for _, _, e, _ in trajectory(clean, 4, actions)]
    assert gym.make(ENV_ID, perception="study", order=3).unwrapped.perception.order == 3  # a part over its profile
    monkeypatch.setenv("TRUSTLAB_MEMORY_PERCEPTION", "study")  # the environment, as a user's shell sets it
    from_env = gym.make(ENV_ID, max_steps=10).unwrapped
    assert from_env.perception == study.perception
    assert [e for _, _, e, _ in trajectory(from_env, 4, actions)] == study_energies
    with pytest.raises(ValueError, match="perception must be one of clean, study"):
        gym.make(ENV_ID, perception="fuzzy")
