"""The comparison's measures, from the runs' traces (live) or the fed outcomes (offline).

- *identification*: the first step after which the model's choice stays on the best instructor
  for ``window`` choices in a row (W); the share of runs whose model trusts the best one at the
  end (``trusted``), with a bootstrap interval;
- *regret*: the oracle's cumulative reward (same seeds) minus the model's, per step, averaged
  over runs; its final value, its area (summed over the steps) and what it gains after a switch;
- *a switch* (swap, drift): the detection delay (steps from the switch until the choice stays on
  the new best for W choices), over the runs whose last choice before the switch was the old best
  (the others had nothing to notice), and the false switches (choices off the best instructor of the
  moment after it was first identified, the best unchanged);
- *calibration*: each choice's trust (P(helpful) of the instructor asked) against the outcome of
  its advice: Brier score, log loss, expected calibration error over ten bins, the reliability
  diagram's bins; and each trust against the instructors' true rate of helpful advice (pooled over
  every model's runs of the scenario, per phase).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from domain.stats import bootstrap_ci

#: choices in a row that identify the best instructor
WINDOW = 20
BINS = 10
_EPS = 1e-6


def identified_at(steps: Sequence[int], choices: Sequence[int], best: Callable[[int], int], *, start: int = 0,
                  window: int = WINDOW) -> int | None:
    """The first step (>= ``start``) whose choice and the next ``window - 1`` are all the best at
    their steps; None if there is none."""
    ok = [c == best(s) for s, c in zip(steps, choices)]
    run, ahead = 0, [0] * len(ok)
    for j in range(len(ok) - 1, -1, -1):  # how many best choices in a row from j on
        run = run + 1 if ok[j] else 0
        ahead[j] = run
    for j, s in enumerate(steps):
        if s >= start and ahead[j] >= window:
            return int(s)
    return None


def false_switches(steps: Sequence[int], choices: Sequence[int], best: Callable[[int], int],
                   identified: int | None) -> int:
    """Choices off the best instructor of the moment after it was first identified, the step before's
    best the same (the switch itself is no false switch)."""
    if identified is None:
        return 0
    count = 0
    for (s0, c0), (s1, c1) in zip(zip(steps, choices), zip(steps[1:], choices[1:])):
        if s1 > identified and c0 == best(s0) and c1 != best(s1) and best(s0) == best(s1):
            count += 1
    return count


def share_ci(values: Sequence[float], seed: int) -> dict[str, Any]:
    """Mean of ``values`` with its bootstrap interval (None for no values)."""
    values = np.asarray(values, dtype=np.float64)
    if values.size == 0:
        return {"mean": None, "low": None, "high": None, "n": 0}
    low, high = bootstrap_ci(values, np.random.default_rng(seed), resamples=2000)
    return {"mean": float(values.mean()), "low": low, "high": high, "n": int(values.size)}


def median_ci(values: Sequence[float], total: int, seed: int) -> dict[str, Any]:
    """Median of the values found (runs that never got there left out, counted in ``of``) and a
    bootstrap interval of the mean."""
    found = [v for v in values if v is not None]
    out = share_ci(found, seed)
    out["median"] = float(np.median(found)) if found else None
    out["of"] = int(total)
    return out


def calibration(forecasts: np.ndarray, outcomes: np.ndarray) -> dict[str, Any]:
    """Brier score, log loss, ECE and the reliability diagram's bins of probability forecasts."""
    p = np.asarray(forecasts, dtype=np.float64)
    y = np.asarray(outcomes, dtype=np.float64)
    if p.size == 0:
        return {"brier": None, "log_loss": None, "ece": None, "bins": [], "n": 0}
    q = np.clip(p, _EPS, 1 - _EPS)
    which = np.minimum((p * BINS).astype(int), BINS - 1)
    bins, ece = [], 0.0
    for b in range(BINS):
        inside = which == b
        if inside.any():
            mean_p, mean_y = float(p[inside].mean()), float(y[inside].mean())
            ece += inside.mean() * abs(mean_p - mean_y)
            bins.append({"low": b / BINS, "high": (b + 1) / BINS, "forecast": mean_p, "observed": mean_y,
                         "count": int(inside.sum())})
    return {"brier": float(np.mean((p - y) ** 2)), "log_loss": float(-np.mean(y * np.log(q) + (1 - y) * np.log(1 - q))),
            "ece": float(ece), "bins": bins, "n": int(p.size)}


def forecasts_of(trace: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """(the trust in the instructor asked at each asking step, whether its advice helped: the next
    step's reward was +1); the last step's advice has no outcome."""
    asked, rewards, trust = trace["asked"], trace["rewards"], trace["trust"]
    k = np.flatnonzero(asked[:-1] >= 0)
    return trust[k, asked[k], 0].astype(np.float64), (rewards[k + 1] > 0).astype(np.float64)


def true_rates(traces: Sequence[dict[str, Any]], n: int, phases: Sequence[tuple[int, int]]) -> np.ndarray:
    """(phase, instructor) share of helpful advice over every run of a scenario (all its models)."""
    helped, asked = np.zeros((len(phases), n)), np.zeros((len(phases), n))
    for trace in traces:
        a, r = trace["asked"], trace["rewards"]
        k = np.flatnonzero(a[:-1] >= 0)
        for p, (lo, hi) in enumerate(phases):
            inside = k[(k + 1 >= lo) & (k + 1 < hi)]
            np.add.at(asked[p], a[inside], 1)
            np.add.at(helped[p], a[inside], (r[inside + 1] > 0).astype(float))
    return np.divide(helped, asked, out=np.full_like(helped, np.nan), where=asked > 0)


def live_metrics(traces: Sequence[dict[str, Any]], oracle: Sequence[dict[str, Any]], best: Callable[[int], int],
                 switch: int | None, iterations: int, rates: np.ndarray, phases: Sequence[tuple[int, int]],
                 *, window: int = WINDOW, seed: int = 0) -> dict[str, Any]:
    """Every measure of one model in one scenario from its runs (and the oracle's, paired by run)."""
    oracle_by_run = {t["run"]: t for t in oracle}
    ident, correct, delays, falses, regrets, final, interactions = [], [], [], [], [], [], []
    on_old = 0
    p_all, y_all, trust_error = [], [], []
    end_best = best(iterations)
    for t in traces:
        steps = np.flatnonzero(t["asked"] >= 0) + 1
        choices = t["asked"][steps - 1]
        first = identified_at(steps, choices, best, window=window)
        ident.append(first)
        correct.append(float(t["trusted"] == end_best))
        before = choices[steps < switch] if switch is not None else choices[:0]
        if before.size and before[-1] == best(switch - 1):  # on the old best: a switch to notice
            after = identified_at(steps, choices, best, start=switch, window=window)
            delays.append(None if after is None else after - switch)
            on_old += 1
        falses.append(false_switches(steps, choices, best, first))
        cumulative = np.cumsum(t["rewards"].astype(np.int64))
        final.append(float(cumulative[-1]))
        interactions.append(float(steps.size))
        if t["run"] in oracle_by_run:
            regrets.append(np.cumsum(oracle_by_run[t["run"]]["rewards"].astype(np.int64)) - cumulative)
        p, y = forecasts_of(t)
        p_all.append(p)
        y_all.append(y)
        for ph, (lo, hi) in enumerate(phases):
            err = np.abs(t["trust"][max(lo - 1, 0):hi - 1, :, 0] - rates[ph][None, :])  # row k: step k + 1
            trust_error.append(np.nanmean(err))
    regret = np.mean(regrets, axis=0) if regrets else np.zeros(iterations)
    out = {
        "runs": len(traces),
        "identified_share": share_ci(correct, seed),
        "steps_to_identify": median_ci(ident, len(traces), seed + 1),
        "false_switches": share_ci(falses, seed + 2),
        "final_reward": share_ci(final, seed + 3),
        "interactions": share_ci(interactions, seed + 4),
        "regret": float(regret[-1]),
        "regret_ci": share_ci([r[-1] for r in regrets], seed + 5) if regrets else None,
        "regret_area": float(regret.sum()),
        "regret_curve": regret.tolist(),
        "calibration": calibration(np.concatenate(p_all), np.concatenate(y_all)),
        "trust_error": float(np.mean(trust_error)),
    }
    if switch is not None:
        out["detection_delay"] = median_ci(delays, on_old, seed + 6)
        out["regret_after_switch"] = float(regret[-1] - regret[switch - 1])
    return out
