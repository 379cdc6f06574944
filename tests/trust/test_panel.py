"""A learner choosing whom to ask among several instructors, on the core: the records, the replay."""

from __future__ import annotations

import numpy as np
import pytest

from domain.sarsa import LearnerParams
from domain.step import LearnerState, StepDraws, perceive, run_learner, run_sync
from domain.trust import make_model
from domain.trust.panel import Panel
from services.instructors.strategies import STRATEGIES, SceneView, reliability_at

LABELS = ("reliable", "less-reliable", "random")


@pytest.fixture(scope="module")
def system():
    from trustlab.core import CoreSystem

    return CoreSystem.of()


def panel(system, model: str = "thompson", params=None) -> Panel:
    from trustlab.core import CoreInstructor

    return Panel({name: CoreInstructor(system.view, name, {}) for name in LABELS}, make_model(model, 3, params))


def begun(world, seed: int) -> LearnerState:
    learner = LearnerState(LearnerParams(), 20, seed)
    learner.start = run_sync(perceive(world, learner.initial_state, learner.draws(0)))
    learner.begin(learner.start)
    return learner


def run(system, seed: int, steps: int, model: str = "thompson", params=None):
    chooser = panel(system, model, params)
    world = system.robot_world(chooser, robot="sim")
    learner, records = begun(world, seed), []
    run_sync(run_learner(world, learner, steps, on_step=records.append))
    learner.world = world
    return chooser, learner, records


def test_each_step_records_whom_it_asked_and_every_instructors_trust(system):
    chooser, learner, records = run(system, 4, 120)
    asked = [r for r in records if r.asked]
    assert asked and all(r.asked_instructor in LABELS for r in asked)
    assert all(r.asked_instructor is None for r in records if not r.asked)
    assert all(set(r.trust) == set(LABELS) and all(set(t) == {"mean", "low", "high"} for t in r.trust.values())
               for r in records)
    assert all(t["low"] <= t["mean"] <= t["high"] for r in records for t in r.trust.values())
    assert learner.interactions == len(asked)
    # the model saw each advice's outcome: the reward of the step after it
    fresh = make_model("thompson", 3)
    for before, after in zip(records, records[1:]):
        if before.asked:
            fresh.observe(LABELS.index(before.asked_instructor), after.reward > 0)
        assert {k: v for k, v in zip(LABELS, (t.as_dict() for t in fresh.trust()))} == after.trust
    assert len({r.asked_instructor for r in asked}) >= 2
    as_dict = records[0].as_dict()
    assert list(as_dict)[-2:] == ["asked_instructor", "trust"]


def test_a_session_of_one_instructor_records_neither_field(system):
    from trustlab.core import CoreInstructor

    world = system.robot_world(CoreInstructor(system.view, "reliable", {}), robot="sim")
    learner, records = begun(world, 4), []
    run_sync(run_learner(world, learner, 20, on_step=records.append))
    assert all("trust" not in r.as_dict() and "asked_instructor" not in r.as_dict() for r in records)


@pytest.mark.parametrize("model, params", [("thompson", None), ("bayes-net", {"episodic": True}),
                                           ("cumulative", {"rounds": 3}), ("beta", None), ("latent", None)])
def test_a_panel_rebuilt_from_the_records_continues_as_the_uninterrupted_one(system, model, params):
    _, _, whole = run(system, 11, 80, model, params)
    chooser, first, cut = run(system, 11, 30, model, params)
    again_panel = panel(system, model, params)
    world = first.world  # its monitor as it was (the frame numbers go on)
    world.instructor = again_panel
    again = LearnerState(first.params, 20, 11)
    again.begin(first.start)
    for record in cut:
        again.apply(record)
    again_panel.replay(cut, lambda k: StepDraws(11, k, 20))
    assert again_panel.model.trust() == chooser.model.trust() and again_panel.pending == chooser.pending
    run_sync(run_learner(world, again, 80, on_step=cut.append))
    assert [r.as_dict() for r in cut] == [r.as_dict() for r in whole]


def test_a_replay_of_records_the_panel_did_not_make_is_refused(system):
    _, _, records = run(system, 11, 30)
    other = panel(system, "cumulative", {"rounds": 50})  # asks reliable first, whatever thompson drew
    forged = [r for r in records if r.asked and r.asked_instructor != "reliable"]
    assert forged
    with pytest.raises(ValueError, match="the records are not this panel's"):
        other.replay(records, lambda k: StepDraws(11, k, 20))


def test_a_panel_needs_two_instructors_and_a_model_of_as_many(system):
    from trustlab.core import CoreInstructor

    one = {"reliable": CoreInstructor(system.view, "reliable", {})}
    with pytest.raises(ValueError, match="two instructors or more"):
        Panel(one, make_model("beta", 1))
    with pytest.raises(ValueError, match="follows 2 instructors, the panel has 3"):
        Panel({n: CoreInstructor(system.view, n, {}) for n in LABELS}, make_model("beta", 2))


def test_the_scheduled_instructor_swaps_or_drifts_with_the_learners_step(system):
    view: SceneView = system.view
    scheduled = STRATEGIES["scheduled"]
    swap = scheduled.bind({"reliability": "1", "reliability_after": "0", "after": "250"})
    stored, variants = set(view.stored), set(view.variants)
    for step, cells in ((1, stored), (249, stored), (250, variants), (500, variants)):
        assert {scheduled.advise(view, np.random.default_rng(s), swap, step) for s in range(30)} <= cells
    assert [reliability_at(k, 1.0, 0.0, 0, 500) for k in (0, 125, 250, 500, 600)] == [1, 0.75, 0.5, 0, 0]
    assert reliability_at(10, 0.2, 0.8, 100, 0) == 0.2 and reliability_at(100, 0.2, 0.8, 100, 0) == 0.8
    assert STRATEGIES["reliable"].advise(view, np.random.default_rng(1), {}, 400) in stored  # no schedule


def test_the_core_instructor_tells_a_scheduled_strategy_the_step(system):
    from trustlab.core import CoreInstructor

    swapped = CoreInstructor(system.view, "scheduled", {"reliability": 0, "reliability_after": 1, "after": 5})
    assert swapped.takes_step and not CoreInstructor(system.view, "random", {}).takes_step
    early = {run_sync(swapped.suggest(0, seed=s, step=4)) for s in range(20)}
    late = {run_sync(swapped.suggest(0, seed=s, step=5)) for s in range(20)}
    assert early <= set(system.view.variants) and late <= set(system.view.stored)
