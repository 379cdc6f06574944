"""The one step's pieces on their own: the seed tree, the record, the learner's bookkeeping."""

from __future__ import annotations

import asyncio

import numpy as np
import pytest

from domain.sarsa import LearnerParams
from domain.step import (
    DRAWS,
    LearnerState,
    Perception,
    StepDraws,
    StepRecord,
    draw_seed,
    run_sync,
)


def test_a_steps_draws_are_the_children_of_its_node_of_the_runs_tree():
    seed, k = 123456789, 57
    step_node = np.random.SeedSequence(seed).spawn(k + 1)[k]  # the k-th child, made the long way
    children = dict(zip(DRAWS, step_node.spawn(len(DRAWS))))
    for what, child in children.items():
        assert np.array_equal(draw_seed(seed, k, what).generate_state(4), child.generate_state(4))
    draws = StepDraws(seed, k, 20)
    word = int(children["explore"].generate_state(1, np.uint64)[0])
    assert draws.explore == (word >> 11) * 2.0**-53
    assert draws.random_action == int(children["random_action"].generate_state(1, np.uint64)[0]) % 20
    assert draws.recall_seed == int(children["recall"].generate_state(1, np.uint64)[0]) >> 1 < 2**63
    assert np.array_equal(draws.camera_rng().random(12),
                          np.random.Generator(np.random.PCG64(children["camera"])).random(12))


def test_draws_differ_between_steps_seeds_and_kinds_and_repeat_for_the_same():
    assert StepDraws(5, 3, 20).explore == StepDraws(5, 3, 20).explore
    many = [StepDraws(seed, k, 20) for seed in (5, 6) for k in range(50)]
    assert len({d.explore for d in many}) == len({d.recall_seed for d in many}) == len(many)
    assert {d.random_action for d in many} == set(range(20))
    assert abs(np.mean([d.explore < 0.3 for d in many]) - 0.3) < 0.15
    d = StepDraws(5, 3, 20)
    assert len({d.instructor_seed, d.recall_seed}) == 2


def perception(cell: int, energy: int, frame: int) -> Perception:
    return Perception(cell, energy, "mixture", None, 0.25, frame)


def test_a_record_is_the_step_json_and_the_learner_replays_it():
    learner = LearnerState(LearnerParams(), 20, 9)
    learner.begin(perception(learner.initial_state, 30, 1))
    worse = perception(learner.action, 50, 2)
    outcome = learner.outcome(worse)
    assert (outcome.reward, outcome.asks) == (-1, True) and not learner.outcome(worse, alone=True).asks
    with pytest.raises(ValueError, match="give its advice"):
        learner.record(outcome, learner.draws(1))
    with pytest.raises(ValueError, match="not at its action"):
        learner.record(learner.outcome(perception((learner.action + 1) % 20, 50, 2)), learner.draws(1), 4)
    record = learner.record(outcome, learner.draws(1), 4)
    assert (record.step, record.reward, record.asked, record.suggestion, record.next_action) == (1, -1, True, 4, 4)
    as_json = record.as_dict()
    assert list(as_json) == ["step", "state", "action", "next_state", "next_action", "energy_state", "energy_next",
                             "reward", "cumulative_reward", "td_error", "td_error_after", "asked", "suggestion", "explored",
                             "relation", "recalled", "overlap", "frame"]
    assert StepRecord.from_dict(as_json) == record
    replayed = LearnerState(LearnerParams(), 20, 9)
    replayed.begin(perception(learner.initial_state, 30, 1))
    learner.apply(record)
    replayed.apply(StepRecord.from_dict(as_json))
    assert np.array_equal(learner.q, replayed.q) and learner.state == replayed.state == record.next_state
    with pytest.raises(ValueError, match="out of order"):
        learner.apply(record)  # the same step twice


def test_run_sync_runs_what_never_waits_and_refuses_what_does():
    async def ready() -> int:
        return 7

    async def waits() -> None:
        await asyncio.sleep(0)  # a bare yield to the loop

    assert run_sync(ready()) == 7
    with pytest.raises(RuntimeError, match="suspended"):
        run_sync(waits())


async def test_a_session_cancelled_and_resumed_is_the_uninterrupted_one():
    """Resuming draws step k's randomness from its node of the tree: nothing is replayed but Q."""
    from services.agent.session import SessionConfig, SessionRunner
    from services.agent.store import Store
    from trustlab.core import CoreSystem

    system = CoreSystem.of()
    config = SessionConfig(instructor="random", iterations=80, seed=17, n_states=20)
    store = Store(":memory:")
    for session_id in ("whole", "cut"):
        store.create_session(session_id, config.as_dict())
    await SessionRunner("whole", config, store, system.session_world(config)).run()
    task = asyncio.create_task(SessionRunner("cut", config, store, system.session_world(config)).run())
    while store.session("cut")["steps_done"] < 30:
        await asyncio.sleep(0)
    task.cancel()
    with pytest.raises(asyncio.CancelledError):
        await task
    cut_at = store.session("cut")["steps_done"]
    assert 30 <= cut_at < 80
    # resumed by a runner of its own, with a world of its own (a fresh monitor: frames restart)
    await SessionRunner("cut", config, store, system.session_world(config)).run()
    strip = lambda steps: [{k: v for k, v in s.items() if k != "frame"} for s in steps]  # noqa: E731
    assert store.session("cut")["status"] == "done"
    assert strip(store.steps("cut")) == strip(store.steps("whole"))
    assert store.session("cut")["final"] == store.session("whole")["final"]


def test_each_records_td_error_after_is_its_error_taken_again_once_the_learner_applied_it():
    from domain.sarsa import td_error

    params = LearnerParams()
    learner = LearnerState(params, 3, 5)  # three cells: self-loops come often
    rng = np.random.default_rng(5)
    learner.begin(perception(learner.initial_state, 20, 0))
    loops = 0
    for k in range(1, 300):
        seen = perception(learner.action, int(rng.integers(0, 40)), k)
        record = learner.record(learner.outcome(seen), learner.draws(k), int(rng.integers(3)))
        learner.apply(record)
        again = td_error(learner.q, record.state, record.action, record.reward, record.next_state,
                         record.next_action, params.gamma)
        assert record.td_error_after == pytest.approx(again, abs=1e-12), k
        loops += (record.state, record.action) == (record.next_state, record.next_action)
    assert loops > 5
