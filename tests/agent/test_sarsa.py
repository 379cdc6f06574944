"""The learner on its own: Eq. 3 and Eq. 4, epsilon-greedy, parameters, seeding."""

import numpy as np
import pytest

from domain.sarsa import (
    LearnerParams,
    epsilon_greedy,
    initial_q,
    reward,
    sarsa_update,
    td_error,
    td_error_after,
)


def test_reward_is_eq_4():
    assert reward(10, 3) == 1
    assert reward(3, 3) == 1  # no more costly: still positive
    assert reward(3, 10) == -1


def test_initial_q_is_uniform_in_the_study_range_and_seeded():
    params = LearnerParams()
    a = initial_q(20, params, np.random.default_rng(4))
    b = initial_q(20, params, np.random.default_rng(4))
    assert a.shape == (20, 20) and np.array_equal(a, b)
    assert a.min() >= -0.5 and a.max() < -0.4
    assert not np.array_equal(a, initial_q(20, params, np.random.default_rng(5)))


def test_sarsa_update_is_eq_3():
    params = LearnerParams(mu=0.7, gamma=0.4)
    q = np.full((3, 3), -0.45)
    q[1, 2] = 0.5
    td = sarsa_update(q, 0, 1, 1, 1, 2, params)
    assert td == pytest.approx(1 + 0.4 * 0.5 + 0.45)
    assert q[0, 1] == pytest.approx(-0.45 + 0.7 * td)
    assert td_error(q, 0, 1, -1, 1, 2, 0.4) == pytest.approx(-1 + 0.2 - q[0, 1])
    others = np.delete(q.ravel(), [1, 5])
    assert np.all(others == -0.45)


@pytest.mark.parametrize("pair", [(1, 2, 2, 3), (2, 2, 2, 2)], ids=["another pair", "a self-loop"])
def test_the_td_error_after_the_update_is_the_error_taken_again_on_the_updated_q(pair):
    params = LearnerParams()
    s, a, s2, a2 = pair
    for r in (1, -1):
        q = initial_q(4, params, np.random.default_rng(r + 7))
        td = sarsa_update(q, s, a, r, s2, a2, params)
        again = td_error(q, s, a, r, s2, a2, params.gamma)
        assert td_error_after(td, (s, a) == (s2, a2), params) == pytest.approx(again, abs=1e-12)
    assert td_error_after(1.0, False, params) == pytest.approx(1 - params.mu)  # the study's (1 - mu) delta


def test_epsilon_greedy_explores_with_the_given_rate():
    row = np.array([0.1, 0.9, 0.2])
    assert epsilon_greedy(row, 0.3, 0.5, 0) == (1, False)
    assert epsilon_greedy(row, 0.3, 0.1, 2) == (2, True)
    rng = np.random.default_rng(0)
    explored = [epsilon_greedy(row, 0.3, rng.random(), 0)[1] for _ in range(20000)]
    assert abs(np.mean(explored) - 0.3) < 0.02


def test_learning_converges_toward_the_cheaper_state():
    """On a toy world where state 1 costs less than state 0, the greedy policy learns to go there."""
    params = LearnerParams()
    rng = np.random.default_rng(1)
    q = initial_q(2, params, rng)
    cost = [5, 0]
    s, a = 0, 0
    for _ in range(300):
        r = reward(cost[s], cost[a])
        a2, _ = epsilon_greedy(q[a], params.epsilon, rng.random(), int(rng.integers(2)))
        sarsa_update(q, s, a, r, a, a2, params)
        s, a = a, a2
    # leaving the cheap state for the costly one is punished (Eq. 4), staying is not
    assert q[1, 1] > q[1, 0]


@pytest.mark.parametrize("kw", [{"epsilon": 1.5}, {"mu": 0}, {"gamma": -0.1}, {"q_low": 0, "q_high": 0}])
def test_bad_parameters_are_refused(kw):
    with pytest.raises(ValueError):
        LearnerParams(**kw)
