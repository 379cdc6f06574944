"""The caregivers (domain/caregiver.py): their advice, their learning alongside, their replay."""

from __future__ import annotations

import numpy as np
import pytest

from domain.caregiver import Caregiver, CaregiverStep, caregiver_seed, check_trust
from domain.errors import Invalid
from domain.sarsa import LearnerParams
from domain.step import DRAWS, Perception, StepRecord

N = 20


def _trust(rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(-0.5, 1.0, size=(N, N))


def _learner_step(k: int, s: int, a: int, a2: int, r: int, cumulative: int, asked: bool) -> StepRecord:
    return StepRecord(step=k, state=s, action=a, next_state=a, next_action=a2, energy_state=10, energy_next=12,
                      reward=r, cumulative_reward=cumulative, td_error=0.0, td_error_after=0.0, asked=asked,
                      suggestion=a2 if asked else None, explored=False, relation="stored", recalled="p0",
                      overlap=1.0, frame=k)


def _walk(caregiver: Caregiver, steps: int, seed: int) -> list[CaregiverStep]:
    """The caregiver following a random learner path with random energies of its own."""
    rng = np.random.default_rng(seed)
    s = int(rng.integers(N))
    caregiver.begin(Perception(s, int(rng.integers(50)), "stored", "p0", 1.0, 0))
    a = int(rng.integers(N))
    cumulative, records = 0, []
    for k in range(1, steps + 1):
        r = int(rng.choice([-1, 1]))
        cumulative += r
        asked = r < 0
        a2 = caregiver.advise(a)[0] if asked else int(rng.integers(N))
        rec = caregiver.record(_learner_step(k, s, a, a2, r, cumulative, asked),
                               Perception(a, int(rng.integers(50)), "stored", "p0", 1.0, k))
        caregiver.apply(rec)
        records.append(rec)
        s, a = a, a2
    return records


def test_the_new_draw_kind_comes_last_so_no_other_draw_moves():
    assert DRAWS[:7] == ("explore", "random_action", "instructor", "camera", "recall", "q", "start")
    assert DRAWS[7] == "caregiver"
    assert caregiver_seed(5) != caregiver_seed(6) and 0 <= caregiver_seed(5) < 2**63


def test_theory_of_mind_suggests_the_learners_best_rewarded_transition_else_its_own_q():
    q = np.zeros((N, N))
    q[3, 7] = 1.0
    tom = Caregiver("tom", N, 1, trust=q)
    assert tom.advise(3) == (7, "q")  # nothing learnt of the learner yet: its Q's best
    tom.tom[3, 11] = 2
    tom.tom[3, 12] = 1
    assert tom.advise(3) == (11, "tom")
    tom.tom[3, :] = -1  # the learner was never rewarded from 3: its Q again
    assert tom.advise(3) == (7, "q")
    trust = Caregiver("trust", N, 1, trust=q)
    trust.tom[3, 11] = 5  # a trust caregiver has no theory of mind to ask
    assert trust.advise(3) == (7, "q")


def test_base_starts_fresh_and_the_others_from_the_trust_component():
    rng = np.random.default_rng(0)
    q = _trust(rng)
    base = Caregiver("base", N, 4)
    assert base.q.shape == (N, N) and (-0.5 <= base.q).all() and (base.q < -0.4).all()
    assert np.array_equal(Caregiver("base", N, 4).q, base.q) and not np.array_equal(Caregiver("base", N, 5).q, base.q)
    for kind in ("trust", "tom"):
        c = Caregiver(kind, N, 4, trust=q)
        assert np.array_equal(c.q, q) and c.q is not q
        with pytest.raises(Invalid, match="trust component"):
            Caregiver(kind, N, 4)
    with pytest.raises(Invalid, match=r"shape \(4, 4\)"):
        check_trust(np.zeros((4, 4)), N)
    with pytest.raises(Invalid, match="NaN"):
        check_trust(np.full((N, N), np.nan), N)
    with pytest.raises(Invalid, match="unknown caregiver kind"):
        Caregiver("teacher", N, 1)
    with pytest.raises(Invalid, match="out of range"):
        base.advise(N)


def test_it_learns_by_sarsa_on_its_own_rewards_and_sums_the_learners_rewards():
    params = LearnerParams()
    q0 = _trust(np.random.default_rng(1))
    c = Caregiver("tom", N, 2, trust=q0, params=params)
    records = _walk(c, 300, seed=3)
    expected = q0.copy()
    tom = np.zeros((N, N))
    for rec in records:
        td = rec.reward + params.gamma * expected[rec.action, rec.next_action] - expected[rec.state, rec.action]
        assert rec.td_error == pytest.approx(td)
        expected[rec.state, rec.action] += params.mu * td
        tom[rec.state, rec.action] += rec.learner_reward
        # its own reward: Eq. 4 on its own energies
        assert rec.reward == (1 if rec.energy_state >= rec.energy_next else -1)
    np.testing.assert_allclose(c.q, expected)
    np.testing.assert_array_equal(c.tom, tom)
    assert c.tom.sum() == sum(r.learner_reward for r in records)  # as the study's tom_mat: the learner's total
    assert c.cumulative == sum(r.reward for r in records)
    assert c.suggestions == sum(1 for r in records if r.suggestion is not None) > 0
    assert {r.source for r in records if r.suggestion is not None} <= {"tom", "q"}
    assert all(r.source is None for r in records if r.suggestion is None)


def test_replaying_its_records_rebuilds_it_exactly():
    q0 = _trust(np.random.default_rng(2))
    live = Caregiver("tom", N, 7, trust=q0)
    records = _walk(live, 120, seed=8)
    rebuilt = Caregiver("tom", N, 7, trust=q0)
    first = records[0]
    rebuilt.begin(Perception(first.state, first.energy_state, "stored", "p0", 1.0, 0))
    for rec in (CaregiverStep.from_dict(r.as_dict()) for r in records):
        rebuilt.apply(rec)
    for name in ("q", "tom"):
        np.testing.assert_array_equal(getattr(rebuilt, name), getattr(live, name))
    assert rebuilt.final() == live.final()
    assert (rebuilt.cumulative, rebuilt.steps_done, rebuilt.state) == (live.cumulative, live.steps_done, live.state)
    assert rebuilt.advise(live.state) == live.advise(live.state)


def test_reports_out_of_order_are_refused():
    c = Caregiver("base", N, 1)
    seen = Perception(4, 10, "stored", "p0", 1.0, 1)
    with pytest.raises(Invalid, match="begin"):
        c.record(_learner_step(1, 2, 4, 5, 1, 1, False), seen)
    c.begin(Perception(2, 10, "stored", "p0", 1.0, 0))
    with pytest.raises(Invalid, match="out of order"):
        c.record(_learner_step(2, 2, 4, 5, 1, 1, False), seen)
    with pytest.raises(Invalid, match="out of order"):
        c.record(_learner_step(1, 3, 4, 5, 1, 1, False), seen)
    with pytest.raises(Invalid, match="looked at cell 4"):
        c.record(_learner_step(1, 2, 6, 5, 1, 1, False), seen)
    c.apply(c.record(_learner_step(1, 2, 4, 5, 1, 1, False), seen))
    assert c.steps_done == 1 and c.state == 4
