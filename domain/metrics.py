"""What the study reads off each run, and the summary over instructors (pure functions).

Per run: average energy per state, the greedy policy, correct/wrong actions, final
states (the cycles of the greedy policy's graph) and the mean energy along each.
Over runs: Table I statistics, and the trust decision with how sure it is.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from domain.records import AnalysisError, RunRecord
from domain.stats import bootstrap_ci, permutation_test, std

#: the study's three instructors, in the order its protocol runs them (the CLI's, the agent's
#: and the benchmarks' default experiment)
STUDY_INSTRUCTORS = ("reliable", "less-reliable", "random")
#: the paper's table order (the protocol's, reversed); other instructor names follow alphabetically
KNOWN_ORDER = STUDY_INSTRUCTORS[::-1]
TRUST_RULE = "highest mean final cumulative reward; ties broken by fewer interactions per run"
SIGNIFICANCE = 0.05


def average_energy(energy_total: np.ndarray, visits: np.ndarray) -> np.ndarray:
    """Total energy / perceptions per state; NaN for a state never perceived."""
    energy_total = np.asarray(energy_total, dtype=np.float64)
    visits = np.asarray(visits)
    out = np.full(energy_total.shape, np.nan)
    seen = visits > 0
    out[seen] = energy_total[seen] / visits[seen]
    return out


def greedy_policy(q: np.ndarray) -> np.ndarray:
    """``argmax Q[s]`` per state; ties go to the lowest action, as numpy's (and the study's logs)."""
    return np.asarray(q).argmax(axis=1)


def correct_actions(avg_energy: np.ndarray, policy: np.ndarray) -> np.ndarray:
    """Whether each state's greedy move goes to lower or equal mean energy.

    A move from or to a never-perceived state (NaN energy) is never correct: it counts as wrong.
    """
    here, there = avg_energy, avg_energy[policy]
    return np.isfinite(here) & np.isfinite(there) & (here >= there)


def policy_cycles(policy: np.ndarray) -> list[list[int]]:
    """The cycles of the functional graph ``s -> policy[s]``: every state ends on one.

    Each cycle starts at its lowest state and cycles are ordered by that state; a
    self-loop is a cycle of one state.
    """
    policy = [int(a) for a in policy]
    state = [0] * len(policy)  # 0 unseen, 1 on the current path, 2 done
    cycles = []
    for start in range(len(policy)):
        path, s = [], start
        while state[s] == 0:
            state[s] = 1
            path.append(s)
            s = policy[s]
        if state[s] == 1:  # walked back onto this path: a new cycle
            cycle = path[path.index(s) :]
            low = cycle.index(min(cycle))
            cycles.append(cycle[low:] + cycle[:low])
        for p in path:
            state[p] = 2
    return sorted(cycles)


def cycle_energy(cycle: Sequence[int], avg_energy: np.ndarray) -> float:
    """Mean of the states' average energies along a cycle (NaN if one was never perceived)."""
    return float(np.mean(avg_energy[list(cycle)]))


def running_mean(values: np.ndarray, window: int) -> np.ndarray:
    """Mean of each full window of ``window`` consecutive values (shorter series: one window)."""
    values = np.asarray(values, dtype=np.float64)
    window = max(1, min(int(window), values.size))
    csum = np.concatenate([[0.0], np.cumsum(values)])
    return (csum[window:] - csum[:-window]) / window


def instructor_order(names: Sequence[str]) -> list[str]:
    known = [n for n in KNOWN_ORDER if n in names]
    return known + sorted(n for n in names if n not in KNOWN_ORDER)


def run_metrics(record: RunRecord) -> dict[str, Any]:
    avg = average_energy(record.energy_total, record.visits)
    policy = greedy_policy(record.q)
    correct = correct_actions(avg, policy)
    cycles = policy_cycles(policy)
    return {
        "final_reward": record.final_reward,
        "steps": int(record.cumulative.size),
        "interactions": record.interactions,
        "avg_energy": avg,
        "policy": policy,
        "correct": int(correct.sum()),
        "wrong": int(correct.size - correct.sum()),
        "correct_by_state": correct,
        "unvisited": np.flatnonzero(record.visits == 0).tolist(),
        "final_states": cycles,
        "self_loops": [c[0] for c in cycles if len(c) == 1],
        "cycle_energy": [cycle_energy(c, avg) for c in cycles],
    }


def summarize(
    runs_by_instructor: Mapping[str, Sequence[RunRecord]], *, seed: int = 0, ddof: int = 0
) -> dict[str, Any]:
    """The ``summary.json`` of DESIGN: per-instructor statistics and the trust decision.

    ``seed`` seeds the bootstrap (and a sampled permutation test, for many runs). ``ddof``
    of the std: 0 (population) as the ICDL 2021 study reports it, 1 (sample) as its successor.
    """
    runs_by_instructor = {k: list(v) for k, v in runs_by_instructor.items() if v}
    if not runs_by_instructor:
        raise AnalysisError("no runs to summarize")
    scene = _common_scene(runs_by_instructor)
    rng = np.random.default_rng(seed)
    instructors: dict[str, Any] = {}
    for name in instructor_order(list(runs_by_instructor)):
        records = sorted(runs_by_instructor[name], key=lambda r: r.run)
        per_run = [run_metrics(r) for r in records]
        finals = np.array([m["final_reward"] for m in per_run])
        correct = [m["correct"] for m in per_run]
        wrong = [m["wrong"] for m in per_run]
        lo, hi = bootstrap_ci(finals, rng)
        instructors[name] = {
            "runs": len(records),
            "run_ids": [r.run for r in records],
            "seeds": [r.seed for r in records],
            "steps": [m["steps"] for m in per_run],
            "final_rewards": finals.tolist(),
            "min": float(finals.min()),
            "max": float(finals.max()),
            "std": std(finals, ddof),
            "std_ddof": ddof,
            "avg": float(finals.mean()),
            "ci95": [lo, hi],
            "interactions": int(sum(m["interactions"] for m in per_run)),
            "interactions_per_run": [m["interactions"] for m in per_run],
            "correct": correct,
            "wrong": wrong,
            "correct_pct": 100.0 * sum(correct) / (sum(correct) + sum(wrong)),
            "policy": [m["policy"].tolist() for m in per_run],
            "correct_by_state": [m["correct_by_state"].tolist() for m in per_run],
            "unvisited": [m["unvisited"] for m in per_run],
            "final_states": [m["final_states"] for m in per_run],
            "self_loops": [m["self_loops"] for m in per_run],
            "cycle_energy": [m["cycle_energy"] for m in per_run],
            # each run weighs the same, however many cycles it has
            "mean_cycle_energy": float(np.mean([np.mean(m["cycle_energy"]) for m in per_run])),
            "avg_energy": [m["avg_energy"].tolist() for m in per_run],
        }
    decision = decide(runs_by_instructor, instructors, rng)
    summary = {"trusted": decision["trusted"], "scene": scene, "perception": _common_perception(runs_by_instructor),
               "instructors": instructors, "decision": decision}
    return _json_safe(summary)


def decide(
    runs_by_instructor: Mapping[str, Sequence[RunRecord]], instructors: Mapping[str, Any], rng: np.random.Generator
) -> dict[str, Any]:
    """The free choice: who is trusted, the ranking, and the evidence between first and second."""

    def key(name: str) -> tuple:
        s = instructors[name]
        # rounding makes means of equal sums equal despite float summation order
        return (-round(s["avg"], 9), round(s["interactions"] / s["runs"], 9), name)

    ranking = sorted(instructors, key=key)
    trusted = ranking[0]
    out: dict[str, Any] = {"rule": TRUST_RULE, "trusted": trusted, "ranking": ranking, "runner_up": None}
    if len(ranking) == 1:
        out["statement"] = (
            f"The robot trusts the {trusted} instructor, the only one it worked with: "
            "there is no other instructor to compare it to."
        )
        return out
    runner = ranking[1]
    t, r = instructors[trusted], instructors[runner]
    tie_on_mean = key(trusted)[0] == key(runner)[0]
    finals = {n: [rec.final_reward for rec in runs_by_instructor[n]] for n in (trusted, runner)}
    test = permutation_test(np.array(finals[trusted]), np.array(finals[runner]), rng)
    out.update(
        runner_up=runner,
        tie_on_mean=tie_on_mean,
        difference=test.difference,
        ci_overlap=bool(t["ci95"][0] <= r["ci95"][1] and r["ci95"][0] <= t["ci95"][1]),
        test={
            "name": "permutation test" + (" (exact)" if test.exact else " (sampled splits)"),
            "statistic": "difference in mean final cumulative reward",
            "alternative": "two-sided",
            "p_value": test.p_value,
            "splits": test.splits,
            "exact": test.exact,
            "min_p_value": test.min_p_value,
        },
    )
    out["statement"] = _statement(trusted, runner, t, r, out)
    return out


def _statement(trusted: str, runner: str, t: Mapping, r: Mapping, d: Mapping) -> str:
    def mean_ci(s: Mapping) -> str:
        return f"{s['avg']:.1f} (95% bootstrap interval {s['ci95'][0]:.1f} to {s['ci95'][1]:.1f}, {s['runs']} runs)"

    ti, ri = t["interactions"] / t["runs"], r["interactions"] / r["runs"]
    if d["tie_on_mean"]:
        why = (
            f"Its runs and those of the {runner} instructor ended with the same mean cumulative reward, "
            f"{mean_ci(t)}; the tie goes to the {trusted} instructor, which needed "
            f"{'fewer' if ti < ri else 'no more'} interactions per run ({ti:.1f} against {ri:.1f})."
        )
    else:
        fewer = "fewer" if ti < ri else ("as many" if ti == ri else "more")
        why = (
            f"Its runs ended with the highest mean cumulative reward, {mean_ci(t)}, against {mean_ci(r)} "
            f"for the runner-up, the {runner} instructor. It needed {fewer} interactions per run "
            f"({ti:.1f} against {ri:.1f})."
        )
    test, p = d["test"], d["test"]["p_value"]
    how = (
        f"{'An exact' if test['exact'] else 'A'} permutation test over "
        f"{'all ' if test['exact'] else ''}{test['splits']} splits of their runs gives p = {p:.3f} (two-sided) "
        f"for the difference of {d['difference']:.1f}"
    )
    if p < SIGNIFICANCE:
        sure = (
            f"{how}: a difference this large would rarely arise by chance if both instructors were "
            f"equally good, so the choice is well supported (significant at the {SIGNIFICANCE:.0%} level)."
        )
    elif test["min_p_value"] >= SIGNIFICANCE:
        sizes = f"{t['runs']} against {r['runs']} runs allow"
        if p <= test["min_p_value"]:
            floor = f"the smallest p {sizes}"
        else:
            floor = f"and {sizes} no p below {test['min_p_value']:.3f}"
        sure = (
            f"{how}, {floor}: too few runs to tell the "
            f"two instructors apart at the {SIGNIFICANCE:.0%} level however large the difference, so the "
            "choice is a preference, not a firm conclusion; more runs are needed to be sure."
        )
    else:
        sure = (
            f"{how}: a difference this large arises by chance often enough that the runs cannot tell the "
            f"two instructors apart at the {SIGNIFICANCE:.0%} level, so the choice is a preference, not "
            "a firm conclusion" + ("; their intervals overlap." if d["ci_overlap"] else ".")
        )
    return f"The robot trusts the {trusted} instructor. {why} {sure}"


def _common_scene(runs_by_instructor: Mapping[str, Sequence[RunRecord]]) -> dict[str, Any]:
    scenes = {(r.rows, r.cols, tuple(r.stored_cells)) for recs in runs_by_instructor.values() for r in recs}
    if len(scenes) != 1:
        raise AnalysisError(f"the runs come from different scenes (rows, cols, stored cells): {sorted(scenes)}")
    rows, cols, stored = scenes.pop()
    return {"rows": rows, "cols": cols, "stored_cells": list(stored)}


def _common_perception(runs_by_instructor: Mapping[str, Sequence[RunRecord]]) -> dict[str, Any] | None:
    """The perception the runs' memory ran (profile, order, energy rule, ...: its PerceptionInfo),
    as recorded with each run; None when no run recorded one (the study's, older results), and
    ``{"profile": "mixed", "seen": [...]}`` when the runs ran on different ones."""
    seen = []
    for recs in runs_by_instructor.values():
        for r in recs:
            p = r.meta.get("perception")
            if p and p not in seen:
                seen.append(p)
    if len(seen) > 1:
        return {"profile": "mixed", "seen": seen}
    return seen[0] if seen else None


def _json_safe(value: Any) -> Any:
    """Plain JSON values: numpy scalars unwrapped, NaN (a never-perceived state) as null."""
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
