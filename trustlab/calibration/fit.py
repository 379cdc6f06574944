"""Fit the simulated camera's physical parameters and the study profile's U to the study's robot.

The search is Optuna's TPE sampler, seeded; each trial runs the full protocol on the core
(:func:`~trustlab.calibration.simulate.simulate`, the calibration's seed for every trial,
so trials differ by their parameters alone) on the calibration's scene and scores the
scale-free statistics of its records against the recorded sessions' (:func:`objective`).
When the scene shows the study's cells (its shape and its cells' kinds, as the study's
imported scene does), the objective also holds each cell's mean energy against the
study's recorded one. Trials run two at a time in worker processes and are told to the
study in the order they were asked, so one seed gives one sequence of trials and one
fitted profile whatever the machine's speed.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from domain.records import RunRecord
from trustlab.analysis.against_study import KINDS, per_cell_energy, rank_correlation, statistics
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


#: what a calibration fits: physical parameters of the camera, and the rule's U. The screen's
#: place and size in the image are not searched: the study's fixed crop framed it
#: (``CameraModel``'s screen_fraction, pixel_aspect and screen_center)
SPACE: tuple[Param, ...] = (
    Param("exposure", 1.0, 2.0, help="the camera's exposure (a luminance of 1/exposure saturates)"),
    Param("noise_sigma", 0.0, 16.0, help="sensor noise per pixel (sigma, output levels)"),
    Param("blur_sigma", 0.3, 1.5, help="focus blur (a Gaussian's sigma, pixels)"),
    Param("run_shift_px", 0.0, 3.0, help="where the robot stands in a run: the picture shifted by up to this (pixels)"),
    Param("energy_window", 2000, 12000, log=True, help="U of the study energy rule"),
)

#: the scalar statistics' groups (squared relative gaps), then the per-cell terms (when the
#: scene shows the study's cells): the mean squared log ratio of each cell's mean energy to the
#: study's, and the rank disagreement 1 - Spearman's rho
STATISTIC_GROUPS = ("kind_ratios", "negative_share", "plus_after_asking", "final_reward", "interactions",
                    "cell_spread")
CELL_GROUPS = ("cell_log_ratio", "cell_rank")
#: how much each group weighs in the objective
WEIGHTS = {"kind_ratios": 2.0, "negative_share": 4.0, "plus_after_asking": 1.0, "final_reward": 3.0,
           "interactions": 2.0, "cell_spread": 0.5, "cell_log_ratio": 2.0, "cell_rank": 4.0}
#: a cell no run perceived counts as this squared log ratio (as if off by a factor of 10)
_MISSING_CELL = math.log(10.0) ** 2
#: the kinds of the study's cells, in the order cross-validation deals them to folds
FOLD_KINDS = ("stored", "light-noise", "heavy-noise", "occluded")


def profile_of(point: Mapping[str, float]) -> dict[str, dict[str, Any]]:
    """The camera fields and memory settings of a point of :data:`SPACE` (the other camera
    fields keep ``CameraModel``'s defaults: the study's set-up)."""
    blur = round(float(point["blur_sigma"]), 3)
    camera = {
        "exposure": round(float(point["exposure"]), 4),
        "noise_sigma": round(float(point["noise_sigma"]), 2),
        "blur_sigma": [blur, blur],
        "run_shift_px": round(float(point["run_shift_px"]), 3),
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
    """Every statistic a calibration compares, of run records per instructor (with each
    cell's mean energy, for the per-cell terms and the cross-validation over cells)."""
    stats = statistics(runs)
    return {
        "kind_ratios": stats["kind_ratios"],
        "negative_share": stats["negative_share"],
        "plus_after_asking": stats["plus_after_asking"],
        "final_reward": {n: float(np.mean([r.cumulative[-1] for r in recs])) for n, recs in runs.items()},
        "interactions": {n: int(sum(r.interactions for r in recs)) for n, recs in runs.items()},
        "cell_spread": cell_spread(runs),
        "per_cell_energy": stats["per_cell_energy"],
    }


def targets(recorded_runs: Mapping[str, list[RunRecord]], *, per_cell: bool = False) -> dict[str, Any]:
    """The statistics of the recorded sessions, with Table I's averages and interactions;
    with ``per_cell``, also each cell's recorded mean energy and kind (the per-cell terms)."""
    out = fit_statistics(recorded_runs)
    out["final_reward"] = {n: TABLE_I[n]["avg"] for n in out["final_reward"] if n in TABLE_I}
    out["interactions"] = {n: TABLE_I[n]["interactions"] for n in out["interactions"] if n in TABLE_I}
    if per_cell:
        kinds = {tuple(r.cell_kinds) for recs in recorded_runs.values() for r in recs if r.cell_kinds is not None}
        if len(kinds) != 1:
            raise ValueError("the recordings give no single list of cell kinds: no per-cell targets")
        out["cell_kinds"] = list(kinds.pop())
    else:
        del out["per_cell_energy"]
    return out


def per_cell(target: Mapping[str, Any]) -> bool:
    """Whether ``target`` holds the per-cell terms."""
    return "per_cell_energy" in target and "cell_kinds" in target


def kind_ratios_of(means: Sequence[float | None], kinds: Sequence[str],
                   cells: Sequence[int] | None = None) -> dict[str, float | None]:
    """Each kind's mean over the stored cells' mean, over ``cells`` only (default: all), as
    :func:`~trustlab.analysis.against_study.kind_ratios` computes it from per-cell means."""
    use = range(len(kinds)) if cells is None else cells

    def mean_of(kind: str) -> float | None:
        values = [means[c] for c in use if kinds[c] == kind and means[c] is not None and means[c] == means[c]]
        return float(np.mean(values)) if values else None

    stored = mean_of("stored")
    return {k: (None if (m := mean_of(k)) is None or not stored else m / stored) for k in KINDS}


def residuals(simulated: Mapping[str, Any], target: Mapping[str, Any]) -> dict[str, float]:
    """``simulated / target - 1`` of every scalar statistic, keyed ``group.name`` (``cell_spread`` alone)."""
    out = {}
    for group in STATISTIC_GROUPS:
        want, got = target[group], simulated[group]
        if isinstance(want, Mapping):
            for key, value in want.items():
                have = got.get(key)
                out[f"{group}.{key}"] = math.inf if have is None or not value else have / value - 1.0
        else:
            out[group] = got / want - 1.0 if want and got == got else math.inf
    return out


def cell_terms(simulated: Mapping[str, Any], target: Mapping[str, Any],
               cells: Sequence[int] | None = None) -> dict[str, float]:
    """The per-cell terms over ``cells`` (default: all): the mean squared log ratio of each
    cell's simulated mean energy to the recorded one, and 1 - Spearman's rho between them."""
    sim, rec = simulated["per_cell_energy"], target["per_cell_energy"]
    use = list(range(len(rec))) if cells is None else list(cells)
    logs = []
    for c in use:
        have, want = sim[c] if c < len(sim) else None, rec[c]
        if want is None or not want > 0:
            continue
        logs.append(math.log(have / want) ** 2 if have is not None and have > 0 else _MISSING_CELL)
    rho = rank_correlation([sim[c] if c < len(sim) else None for c in use], [rec[c] for c in use])
    return {"cell_log_ratio": float(np.mean(logs)) if logs else _MISSING_CELL,
            "cell_rank": 1.0 - rho if rho is not None else 1.0}


def objective(simulated: Mapping[str, Any], target: Mapping[str, Any], cells: Sequence[int] | None = None) -> float:
    """The weighted sum of squared relative gaps, plus the per-cell terms when ``target`` has
    them (lower is closer to the study's robot). With ``cells``, only those cells count: the
    kinds' ratios and the per-cell terms are taken over them alone (cross-validation)."""
    if cells is not None and per_cell(target):
        kinds = target["cell_kinds"]
        simulated = {**simulated, "kind_ratios": kind_ratios_of(simulated["per_cell_energy"], kinds, cells)}
        target = {**target, "kind_ratios": kind_ratios_of(target["per_cell_energy"], kinds, cells)}
    total = 0.0
    for key, gap in residuals(simulated, target).items():
        square = gap * gap
        total += WEIGHTS[key.split(".")[0]] * (min(square, 100.0) if square == square else 100.0)
    if per_cell(target):
        for key, value in cell_terms(simulated, target, cells).items():
            total += WEIGHTS[key] * value
    return total


@functools.lru_cache(maxsize=4)
def _scene(path: str | None):
    if path is None:
        return None
    from services.common.scene import load_scene

    return load_scene(path)


def protocol(point: Mapping[str, float], seed: int, runs: int, iterations: int,
             scene: str | None = None) -> dict[str, list[RunRecord]]:
    """The protocol's run records with a point's profile, on the scene folder ``scene``
    (None: the built-in scene); in a worker, the scene read once per process."""
    import cv2

    cv2.setNumThreads(1)
    profile = profile_of(point)
    return simulate(profile["memory"], profile["camera"], seed=seed, runs=runs, iterations=iterations,
                    scene=_scene(scene))


def evaluate(point: Mapping[str, float], seed: int, runs: int, iterations: int,
             scene: str | None = None) -> dict[str, Any]:
    """One trial in a worker: the point's profile, its statistics over the protocol."""
    return fit_statistics(protocol(point, seed, runs, iterations, scene))


#: how many of the search's best trials are run again on other seeds, and on how many
FINALISTS, RECHECK_SEEDS = 4, 3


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
        scene: str | None = None, pool: ProcessPoolExecutor | None = None,
        progress: Callable[[int, float, float], None] | None = None,
        on_trial: Callable[[dict[str, Any]], None] | None = None) -> Fit:
    """Search :data:`SPACE` with ``trials`` trials, all on ``seed`` and the scene folder
    ``scene`` (None: the built-in scene); then run the best ``finalists`` again on
    ``rechecks`` other seeds and keep the one whose mean objective is lowest, so that the
    choice is not one seed's luck. Returns it and every trial's figures."""
    import optuna

    if pool is None:
        with ProcessPoolExecutor(max_workers=workers) as own:
            return fit(target, seed=seed, trials=trials, workers=workers, runs=runs, iterations=iterations,
                       finalists=finalists, rechecks=rechecks, scene=scene, pool=own, progress=progress,
                       on_trial=on_trial)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sampler = optuna.samplers.TPESampler(seed=seed, n_startup_trials=min(20, trials), multivariate=True)
    study = optuna.create_study(direction="minimize", sampler=sampler)
    distributions = {p.name: optuna.distributions.FloatDistribution(p.low, p.high, log=p.log) for p in SPACE}
    history: list[dict[str, Any]] = []
    done = 0
    while done < trials:
        batch = [study.ask(distributions) for _ in range(min(workers, trials - done))]
        futures = [pool.submit(evaluate, t.params, seed, runs, iterations, scene) for t in batch]
        for trial, future in zip(batch, futures):
            stats = future.result()
            value = objective(stats, target)
            study.tell(trial, value)
            history.append({"trial": trial.number, "params": trial.params, "value": value, "statistics": stats})
            if on_trial:
                on_trial(history[-1])
            done += 1
            if progress:
                progress(done, value, study.best_value)
    chosen = sorted(history, key=lambda h: (h["value"], h["trial"]))[:finalists]
    seeds = recheck_seeds(seed, rechecks)
    futures = [[pool.submit(evaluate, h["params"], s, runs, iterations, scene) for s in seeds] for h in chosen]
    rows = []
    for h, runs_of in zip(chosen, futures):
        values = [h["value"]] + [objective(f.result(), target) for f in runs_of]
        rows.append({"trial": h["trial"], "params": h["params"], "seeds": [seed, *seeds], "values": values,
                     "mean": float(np.mean(values))})
    best = min(rows, key=lambda r: (r["mean"], r["trial"]))
    statistics_of = next(h["statistics"] for h in history if h["trial"] == best["trial"])
    return Fit(dict(best["params"]), best["mean"], statistics_of, history, rows)


# ---------------------------------------------------------------------------------------------
# out of sample


def folds(kinds: Sequence[str], count: int = 4) -> list[list[int]]:
    """The cross-validation's held-out cells: fold k holds the k-th cell (by id) of each kind
    of :data:`FOLD_KINDS`, and the last cell of the k-th kind, so that with the study's five
    cells of each of four kinds every fold holds five cells, one of each kind at least, and
    every cell is held out once."""
    by_kind = {k: [c for c, kind in enumerate(kinds) if kind == k] for k in FOLD_KINDS}
    out: list[list[int]] = [[] for _ in range(count)]
    for k, kind in enumerate(FOLD_KINDS):
        cells = by_kind[kind]
        for f in range(count):
            if f < len(cells):
                out[f].append(cells[f])
        for i, c in enumerate(cells[count:]):
            out[(k + i) % count].append(c)
    return [sorted(f) for f in out]


def cross_validate(history: Sequence[Mapping[str, Any]], target: Mapping[str, Any]) -> dict[str, Any]:
    """Cross-validation over cells from the search's trials: for each fold, the trial whose
    objective over the other cells is lowest, and its per-cell means on the held-out cells
    against the recorded ones (per-fold rho, the pooled rho over every held-out cell, and the
    per-cell table). The trials' points were proposed by the all-cell objective: the held-out
    cells did not choose the trial, but they did guide the search."""
    kinds, recorded = target["cell_kinds"], target["per_cell_energy"]
    held = folds(kinds)
    out_folds, predicted = [], [None] * len(kinds)
    fold_of = [None] * len(kinds)
    for f, cells in enumerate(held):
        train = [c for c in range(len(kinds)) if c not in cells]
        best = min(history, key=lambda h: (objective(h["statistics"], target, train), h["trial"]))
        sim = best["statistics"]["per_cell_energy"]
        for c in cells:
            predicted[c], fold_of[c] = sim[c], f
        out_folds.append({
            "held_out": cells, "trial": best["trial"], "params": dict(best["params"]),
            "train_objective": objective(best["statistics"], target, train),
            "rho": rank_correlation([sim[c] for c in cells], [recorded[c] for c in cells]),
        })
    cells = [{"cell": c, "kind": kinds[c], "fold": fold_of[c], "simulated": predicted[c], "recorded": recorded[c]}
             for c in range(len(kinds))]
    return {"folds": out_folds, "cells": cells, "pooled_rho": rank_correlation(predicted, recorded),
            "trials": len(history)}


def table_i(runs: Mapping[str, Sequence[RunRecord]]) -> dict[str, dict[str, float]]:
    """Table I's figures of run records per instructor: the final reward's min, max,
    population std and mean, and the interactions over the runs."""
    out = {}
    for name, records in runs.items():
        finals = np.array([r.cumulative[-1] for r in records], dtype=np.float64)
        out[name] = {"min": float(finals.min()), "max": float(finals.max()), "std": float(finals.std()),
                     "avg": float(finals.mean()), "interactions": int(sum(r.interactions for r in records)),
                     "runs": len(records)}
    return out


def cell_means(runs: Mapping[str, Sequence[RunRecord]]) -> list[float | None]:
    """Each cell's mean energy over every run of every instructor (None: never perceived)."""
    means = per_cell_energy([r for records in runs.values() for r in records])
    return [None if math.isnan(v) else float(v) for v in means]
