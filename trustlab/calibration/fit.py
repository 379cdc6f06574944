"""Fit the simulated camera and the study profile's free parameter (U) to the study's robot.

The search is Optuna's TPE sampler, seeded; each trial runs the full protocol on the core
(:func:`~trustlab.calibration.simulate.simulate`, the calibration's seed for every trial,
so trials differ by their parameters alone) and scores the scale-free statistics of its
records against the recorded sessions' (:func:`objective`). Trials run two at a time in
worker processes and are told to the study in the order they were asked, so one seed gives
one sequence of trials and one fitted profile whatever the machine's speed.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from domain.records import RunRecord
from trustlab.analysis.against_study import statistics
from trustlab.analysis.published import TABLE_I

from .simulate import simulate


@dataclass(frozen=True)
class Param:
    """One free parameter: its range and whether it is searched on a log scale."""

    name: str
    low: float
    high: float
    log: bool = False
    help: str = ""


#: what a calibration fits: the camera's jitter, noise and lighting, and the rule's U
SPACE: tuple[Param, ...] = (
    Param("pose_deg", 0.0, 0.5, help="head pose jitter per look: max yaw, pitch and roll (degrees)"),
    Param("scale_jitter", 0.0, 0.01, help="distance jitter per look (relative size of the screen)"),
    Param("screen_fraction", 0.46, 0.56, help="screen height in the image (fraction): how close the robot stands"),
    Param("noise_sigma", 0.0, 16.0, help="sensor noise per pixel (gray levels)"),
    Param("gain", 0.8, 1.15, help="the room's mean light (gain of the panel's levels)"),
    Param("look_gain", 0.0, 0.15, help="light change per look: gain in gain*(1 +- this)"),
    Param("look_offset", 0.0, 15.0, help="light change per look: offset in +-this (gray levels)"),
    Param("run_gain", 0.0, 0.2, help="light change per run: gain in 1 +- this"),
    Param("run_offset", 0.0, 20.0, help="light change per run: offset in +-this (gray levels)"),
    Param("energy_window", 500, 6000, log=True, help="U of the study energy rule"),
)

#: where the study's fixed crop (rows 232:452, columns 238:464 of 640x480) has its centre
STUDY_SCREEN_CENTER = ((238 + 464) / 2 / 640, (232 + 452) / 2 / 480)

#: how much each group of statistics weighs in the objective (squared relative gaps)
WEIGHTS = {"kind_ratios": 2.0, "negative_share": 4.0, "plus_after_asking": 1.0, "final_reward": 3.0,
           "interactions": 2.0, "cell_spread": 0.5}


def profile_of(point: Mapping[str, float]) -> dict[str, dict[str, Any]]:
    """The camera fields and memory settings of a point of :data:`SPACE`."""
    pose, gain = float(point["pose_deg"]), float(point["gain"])
    camera = {
        "screen_center": list(STUDY_SCREEN_CENTER),
        "screen_fraction": round(float(point["screen_fraction"]), 4),
        "max_yaw_deg": round(pose, 3), "max_pitch_deg": round(pose, 3), "max_roll_deg": round(pose, 3),
        "max_scale_jitter": round(float(point["scale_jitter"]), 4),
        "noise_sigma": round(float(point["noise_sigma"]), 2),
        "gain": [round(gain * (1 - point["look_gain"]), 4), round(gain * (1 + point["look_gain"]), 4)],
        "offset": [round(-float(point["look_offset"]), 2), round(float(point["look_offset"]), 2)],
        "run_gain": [round(1 - float(point["run_gain"]), 4), round(1 + float(point["run_gain"]), 4)],
        "run_offset": [round(-float(point["run_offset"]), 2), round(float(point["run_offset"]), 2)],
    }
    memory = {"perception": "study", "energy_window": int(round(point["energy_window"]))}
    return {"camera": camera, "memory": memory}


def cell_spread(runs: Mapping[str, list[RunRecord]]) -> float:
    """How much a cell's mean energy changes from run to run: the mean over cells of the
    coefficient of variation of its per-run means (runs that perceived it)."""
    means = np.array([np.where(r.visits > 0, r.energy_total / np.maximum(r.visits, 1), np.nan)
                      for recs in runs.values() for r in recs])
    means[means <= 0] = np.nan
    with np.errstate(invalid="ignore", divide="ignore"):
        cv = np.nanstd(means, axis=0) / np.nanmean(means, axis=0)
    cv = cv[np.isfinite(cv)]
    return float(cv.mean()) if cv.size else math.nan


def fit_statistics(runs: Mapping[str, list[RunRecord]]) -> dict[str, Any]:
    """Every statistic a calibration compares, of run records per instructor."""
    stats = statistics(runs)
    return {
        "kind_ratios": stats["kind_ratios"],
        "negative_share": stats["negative_share"],
        "plus_after_asking": stats["plus_after_asking"],
        "final_reward": {n: float(np.mean([r.cumulative[-1] for r in recs])) for n, recs in runs.items()},
        "interactions": {n: int(sum(r.interactions for r in recs)) for n, recs in runs.items()},
        "cell_spread": cell_spread(runs),
    }


def targets(recorded_runs: Mapping[str, list[RunRecord]]) -> dict[str, Any]:
    """The statistics of the recorded sessions, with Table I's averages and interactions."""
    out = fit_statistics(recorded_runs)
    out["final_reward"] = {n: TABLE_I[n]["avg"] for n in out["final_reward"] if n in TABLE_I}
    out["interactions"] = {n: TABLE_I[n]["interactions"] for n in out["interactions"] if n in TABLE_I}
    return out


def residuals(simulated: Mapping[str, Any], target: Mapping[str, Any]) -> dict[str, float]:
    """``simulated / target - 1`` of every statistic, keyed ``group.name`` (``cell_spread`` alone)."""
    out = {}
    for group in WEIGHTS:
        want, got = target[group], simulated[group]
        if isinstance(want, Mapping):
            for key, value in want.items():
                have = got.get(key)
                out[f"{group}.{key}"] = math.inf if have is None or not value else have / value - 1.0
        else:
            out[group] = got / want - 1.0 if want and got == got else math.inf
    return out


def objective(simulated: Mapping[str, Any], target: Mapping[str, Any]) -> float:
    """The weighted sum of squared relative gaps (lower is closer to the study's robot)."""
    total = 0.0
    for key, gap in residuals(simulated, target).items():
        total += WEIGHTS[key.split(".")[0]] * min(gap * gap, 100.0)
    return total


def evaluate(point: Mapping[str, float], seed: int, runs: int, iterations: int) -> dict[str, Any]:
    """One trial in a worker: the point's profile, its statistics over the protocol."""
    import cv2

    cv2.setNumThreads(1)
    profile = profile_of(point)
    records = simulate(profile["memory"], profile["camera"], seed=seed, runs=runs, iterations=iterations)
    return fit_statistics(records)


#: how many of the search's best trials are run again on other seeds, and on how many
FINALISTS, RECHECK_SEEDS = 6, 4


def recheck_seeds(seed: int, count: int = RECHECK_SEEDS) -> list[int]:
    """The seeds the finalists run again on: apart from the search's and from the 1-5 that
    ``bench/bench_study.py`` judges the defaults on."""
    return [seed + 10 + i for i in range(count)]


@dataclass
class Fit:
    best_point: dict[str, float]
    best_value: float  #: the chosen finalist's mean objective over its seeds
    best_statistics: dict[str, Any]  #: its statistics on the search's seed
    history: list[dict[str, Any]]
    finalists: list[dict[str, Any]]  #: trial, params, objective per seed and their mean


def fit(target: Mapping[str, Any], *, seed: int, trials: int, workers: int = 2, runs: int = 5,
        iterations: int = 500, finalists: int = FINALISTS, rechecks: int = RECHECK_SEEDS,
        progress: Callable[[int, float, float], None] | None = None,
        on_trial: Callable[[dict[str, Any]], None] | None = None) -> Fit:
    """Search :data:`SPACE` with ``trials`` trials, all on ``seed``; then run the best
    ``finalists`` again on ``rechecks`` other seeds and keep the one whose mean objective is
    lowest, so that the choice is not one seed's luck. Returns it and every trial's figures."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sampler = optuna.samplers.TPESampler(seed=seed, n_startup_trials=min(20, trials), multivariate=True)
    study = optuna.create_study(direction="minimize", sampler=sampler)
    distributions = {p.name: optuna.distributions.FloatDistribution(p.low, p.high, log=p.log) for p in SPACE}
    history: list[dict[str, Any]] = []
    with ProcessPoolExecutor(max_workers=workers) as pool:
        done = 0
        while done < trials:
            batch = [study.ask(distributions) for _ in range(min(workers, trials - done))]
            futures = [pool.submit(evaluate, t.params, seed, runs, iterations) for t in batch]
            for trial, future in zip(batch, futures):
                stats = future.result()
                value = objective(stats, target)
                study.tell(trial, value)
                history.append({"trial": trial.number, "params": trial.params, "value": value,
                                "statistics": stats})
                if on_trial:
                    on_trial(history[-1])
                done += 1
                if progress:
                    progress(done, value, study.best_value)
        chosen = sorted(history, key=lambda h: h["value"])[:finalists]
        seeds = recheck_seeds(seed, rechecks)
        futures = [[pool.submit(evaluate, h["params"], s, runs, iterations) for s in seeds] for h in chosen]
        rows = []
        for h, runs_of in zip(chosen, futures):
            values = [h["value"]] + [objective(f.result(), target) for f in runs_of]
            rows.append({"trial": h["trial"], "params": h["params"], "seeds": [seed, *seeds], "values": values,
                         "mean": float(np.mean(values))})
    best = min(rows, key=lambda r: r["mean"])
    statistics_of = next(h["statistics"] for h in history if h["trial"] == best["trial"])
    return Fit(dict(best["params"]), best["mean"], statistics_of, history, rows)
