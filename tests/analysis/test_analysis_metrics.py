"""Per-run metrics, the statistics and the trust decision, on small hand-made cases."""

from __future__ import annotations

import json

import numpy as np
import pytest

from domain.metrics import (
    average_energy,
    correct_actions,
    greedy_policy,
    policy_cycles,
    running_mean,
    summarize,
)
from domain.records import AnalysisError
from domain.stats import bootstrap_ci, permutation_test


def test_average_energy_marks_unvisited_as_nan_and_never_correct():
    avg = average_energy(np.array([10.0, 0.0, 30.0, 8.0]), np.array([2, 0, 3, 4]))
    np.testing.assert_array_equal(avg[[0, 2, 3]], [5.0, 10.0, 2.0])
    assert np.isnan(avg[1])
    policy = np.array([1, 0, 0, 3])  # 0 -> unvisited, 1 (unvisited) -> 0, 2 -> lower, 3 -> itself
    np.testing.assert_array_equal(correct_actions(avg, policy), [False, False, True, True])


def test_greedy_policy_breaks_ties_towards_the_lowest_action():
    q = np.array([[0.1, 0.5, 0.5], [-0.5, -0.5, -0.5], [0.0, 0.0, 1.0]])
    np.testing.assert_array_equal(greedy_policy(q), [1, 0, 2])


def test_policy_cycles_finds_every_cycle_rotated_to_its_lowest_state():
    #          0  1  2  3  4  5  6  7
    policy = [5, 1, 7, 2, 0, 4, 3, 3]  # 4->0->5->4, 1 self-loop, 2->7->3->2, 6 -> 3 (tail)
    assert policy_cycles(policy) == [[0, 5, 4], [1], [2, 7, 3]]
    assert policy_cycles([0]) == [[0]]
    assert policy_cycles([1, 2, 0]) == [[0, 1, 2]]


def test_running_mean_uses_full_windows_and_shrinks_for_short_series():
    np.testing.assert_allclose(running_mean(np.arange(6.0), 3), [1, 2, 3, 4])
    np.testing.assert_allclose(running_mean(np.array([2.0, 4.0]), 200), [3.0])


def test_bootstrap_is_seeded_and_brackets_the_mean():
    values = np.array([72.0, 124.0, 84.0, 126.0, 120.0])
    a = bootstrap_ci(values, np.random.default_rng(5))
    assert a == bootstrap_ci(values, np.random.default_rng(5))
    assert values.min() <= a[0] < values.mean() < a[1] <= values.max()


def test_exact_permutation_test_counts_all_252_splits():
    res = permutation_test(np.arange(6.0, 11.0), np.arange(1.0, 6.0), np.random.default_rng(0))
    assert (res.splits, res.exact, res.difference) == (252, True, 5.0)
    assert res.p_value == pytest.approx(2 / 252)  # only this split and its mirror are as extreme
    same = permutation_test(np.ones(5), np.ones(5), np.random.default_rng(0))
    assert same.p_value == 1.0


def test_permutation_test_samples_when_splits_are_too_many():
    rng = np.random.default_rng(1)
    res = permutation_test(rng.normal(1, 1, 20), rng.normal(0, 1, 20), np.random.default_rng(2), resamples=2000)
    assert not res.exact and res.splits == 2000 and 0 < res.p_value < 0.05


def test_summarize_follows_design_and_decides(make_run):
    runs = {
        "reliable": [make_run("reliable", k, seed=k, p_up=0.9) for k in range(3)],
        "random": [make_run("random", k, seed=10 + k, p_up=0.3, unvisited=(4,)) for k in range(3)],
    }
    s = summarize(runs, seed=3)
    json.dumps(s, allow_nan=False)  # strict JSON: NaN became null
    r = s["instructors"]["reliable"]
    finals = [run.final_reward for run in runs["reliable"]]
    assert r["final_rewards"] == finals
    assert (r["min"], r["max"], r["avg"]) == (min(finals), max(finals), np.mean(finals))
    assert r["std"] == pytest.approx(np.std(finals))  # population
    assert r["interactions"] == sum(run.interactions for run in runs["reliable"])
    assert all(c + w == 20 for c, w in zip(r["correct"], r["wrong"]))
    assert r["ci95"][0] <= r["avg"] <= r["ci95"][1]
    assert s["instructors"]["random"]["avg_energy"][0][4] is None
    assert s["instructors"]["random"]["unvisited"] == [[4], [4], [4]]
    assert s["trusted"] == s["decision"]["trusted"] == "reliable"
    assert s["decision"]["ranking"] == ["reliable", "random"] and s["decision"]["test"]["splits"] == 20
    assert "The robot trusts the reliable instructor" in s["decision"]["statement"]
    assert s["decision"]["test"]["min_p_value"] == pytest.approx(0.1)  # 3 vs 3 runs: 20 splits
    assert "too few runs to tell the two instructors apart" in s["decision"]["statement"]
    assert summarize(runs, seed=3) == s


def test_a_clear_difference_over_five_runs_is_called_significant(make_run):
    runs = {
        "reliable": [make_run("reliable", k, seed=k, p_up=0.95) for k in range(5)],
        "random": [make_run("random", k, seed=20 + k, p_up=0.1) for k in range(5)],
    }
    d = summarize(runs)["decision"]
    assert d["test"]["p_value"] == pytest.approx(2 / 252) and not d["ci_overlap"]
    assert "well supported (significant at the 5% level)" in d["statement"]


def test_a_tie_on_the_mean_goes_to_fewer_interactions(make_run):
    a = make_run("reliable", 0, seed=1, p_up=0.6, ask=0.5)
    b = make_run("random", 0, seed=1, p_up=0.6, ask=0.2)  # same rewards, fewer interactions
    s = summarize({"reliable": [a], "random": [b]})
    assert s["instructors"]["reliable"]["avg"] == s["instructors"]["random"]["avg"]
    assert s["trusted"] == "random" and s["decision"]["tie_on_mean"]
    assert "the tie goes to the random instructor, which needed fewer interactions" in s["decision"]["statement"]


def test_a_single_instructor_is_trusted_without_a_test(make_run):
    s = summarize({"reliable": [make_run("reliable", 0, seed=1, p_up=0.6)]})
    assert s["trusted"] == "reliable" and s["decision"]["runner_up"] is None and "test" not in s["decision"]


def test_runs_from_different_scenes_are_refused(make_run):
    a = make_run("reliable", 0, seed=1, p_up=0.6)
    b = make_run("random", 0, seed=2, p_up=0.6)
    b.stored_cells = [2, 3]
    with pytest.raises(AnalysisError, match="different scenes"):
        summarize({"reliable": [a], "random": [b]})
    with pytest.raises(AnalysisError, match="no runs"):
        summarize({})
