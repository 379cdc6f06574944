"""Simulated runs against the study's robot: the statistics its recorded sessions show,
computed the same way from any run records, and the paper's Table I beside a summary's.

:func:`statistics` is the one definition of each figure; it reads run records only, so
the same call gives the recorded targets (from the study's ``Data/`` folder, see
:func:`recorded_statistics`) and a simulated experiment's values, and a calibration can
use :func:`gaps` between the two as its objective. The figures (all scale-free):

- ``kind_ratios``: each kind's mean energy over the stored cells' mean, from per-cell
  means (a cell's mean energy per perception in a run, averaged over the runs that
  perceived it); a kind's mean is the mean over its cells. Needs the records' cell kinds.
- ``negative_share``: per instructor, the share of steps with a negative reward.
- ``plus_after_asking``: per instructor, the share of +1 rewards on the step after a
  negative one (a negative reward is when the robot asks for advice).
- ``per_cell_energy``: the per-cell means themselves, for the rank correlation with the
  recorded ones when a scene has the study's shape (20 cells, 5 stored patterns).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from domain.metrics import instructor_order
from domain.records import DataNotFound, RunRecord
from trustlab.analysis.published import TABLE_I
from trustlab.analysis.study import STUDY_COLS, STUDY_ROWS, STUDY_STORED_CELLS, find_data_dir, load_study

#: the degraded kinds compared, in the order the study's robot paid for them
KINDS = ("light-noise", "occluded", "heavy-noise")
#: where the study's recordings are looked for when none is named: the shared folder
#: beside the working directory and beside the repository
_STUDY_DATA = ("icdl2021", "Data")


def rewards(record: RunRecord) -> np.ndarray:
    """The reward of each step, from the cumulative trace."""
    return np.diff(record.cumulative, prepend=0.0)


def per_cell_energy(records: Sequence[RunRecord]) -> np.ndarray:
    """Each cell's mean energy per perception, averaged over the runs that perceived it
    (NaN for a cell no run perceived)."""
    per_run = np.array([
        np.where(r.visits > 0, r.energy_total / np.maximum(r.visits, 1), np.nan) for r in records
    ])  # fmt: skip
    seen = ~np.isnan(per_run)
    totals = np.where(seen, per_run, 0.0).sum(axis=0)
    counts = seen.sum(axis=0)
    return np.where(counts > 0, totals / np.maximum(counts, 1), np.nan)


def kind_ratios(records: Sequence[RunRecord]) -> dict[str, float | None]:
    """Each kind's mean energy over the stored cells' (None where it cannot be said: no
    cell kinds recorded, no cell of the kind perceived, or stored cells that cost nothing)."""
    kinds = {tuple(r.cell_kinds) if r.cell_kinds is not None else None for r in records}
    if len(kinds) != 1 or None in kinds:
        return {kind: None for kind in KINDS}
    cell_kinds = np.array(kinds.pop())
    means = per_cell_energy(records)
    stored = _mean(means[cell_kinds == "stored"])
    out: dict[str, float | None] = {}
    for kind in KINDS:
        mean = _mean(means[cell_kinds == kind])
        out[kind] = None if mean is None or not stored else mean / stored
    return out


def negative_share(records: Sequence[RunRecord]) -> float:
    """The share of negative rewards over all steps of ``records``."""
    r = np.concatenate([rewards(rec) for rec in records])
    return float((r < 0).mean())


def plus_after_asking(records: Sequence[RunRecord]) -> float | None:
    """The share of +1 rewards on the steps that follow a negative reward (None if none does)."""
    asked = after = 0
    for rec in records:
        r = rewards(rec)
        ask = r[:-1] < 0
        asked += int(ask.sum())
        after += int((ask & (r[1:] > 0)).sum())
    return after / asked if asked else None


def statistics(runs: Mapping[str, Sequence[RunRecord]]) -> dict[str, Any]:
    """The figures above for run records per instructor (JSON-ready: None for NaN)."""
    names = instructor_order(list(runs))
    everything = [r for n in names for r in runs[n]]
    return {
        "kind_ratios": kind_ratios(everything),
        "negative_share": {n: negative_share(runs[n]) for n in names},
        "plus_after_asking": {n: plus_after_asking(runs[n]) for n in names},
        "per_cell_energy": [None if math.isnan(v) else float(v) for v in per_cell_energy(everything)],
        "runs": {n: len(runs[n]) for n in names},
    }


def has_study_shape(runs: Mapping[str, Sequence[RunRecord]]) -> bool:
    """Whether the runs' scene has the study's shape: a 4x5 grid with 5 stored cells."""
    return all(
        r.rows * r.cols == STUDY_ROWS * STUDY_COLS and len(r.stored_cells) == len(STUDY_STORED_CELLS)
        for recs in runs.values()
        for r in recs
    )


def rank_correlation(a: Sequence[float | None], b: Sequence[float | None]) -> float | None:
    """Spearman's rank correlation over the cells known in both (None with fewer than 3, or
    where it is not defined: a NaN, or a side that is constant).

    scipy.stats.spearmanr's figure, computed as it does (Pearson's correlation of the
    average ranks, ``np.corrcoef``), without importing scipy.stats (most of an analysis'
    time besides the figures: docs/performance.md)."""
    pairs = [(x, y) for x, y in zip(a, b) if x is not None and y is not None]
    if len(pairs) < 3:
        return None
    values = np.array(pairs, dtype=np.float64)
    if np.isnan(values).any() or (values == values[0]).all(axis=0).any():
        return None
    ranked = np.column_stack([_average_ranks(values[:, 0]), _average_ranks(values[:, 1])])
    rho = float(np.corrcoef(ranked, rowvar=False)[1, 0])
    return None if math.isnan(rho) else rho


def _average_ranks(x: np.ndarray) -> np.ndarray:
    """Ranks from 1, ties given the mean of their ranks (scipy.stats.rankdata's ``average``)."""
    order = np.argsort(x, kind="mergesort")
    sorted_x = x[order]
    first = np.r_[True, sorted_x[1:] != sorted_x[:-1]]  # where each run of equal values starts
    dense = np.empty(x.size, dtype=np.intp)
    dense[order] = np.cumsum(first)
    bounds = np.r_[np.nonzero(first)[0], x.size]
    return 0.5 * (bounds[dense] + bounds[dense - 1] + 1)


def gaps(simulated: Mapping[str, Any], recorded: Mapping[str, Any]) -> dict[str, float]:
    """Relative difference ``simulated / recorded - 1`` of every figure both hold, keyed
    ``kind_ratios.heavy-noise``, ``negative_share.reliable``, ...: a calibration's residuals."""
    out = {}
    for group in ("kind_ratios", "negative_share", "plus_after_asking"):
        for key, target in recorded[group].items():
            value = simulated[group].get(key)
            if value is not None and target:
                out[f"{group}.{key}"] = value / target - 1.0
    return out


def find_study_data(start: str | Path | None = None) -> Path | None:
    """The study's ``Data/`` folder in the shared folder beside ``start`` (default: the
    working directory) or beside this repository, else None."""
    roots = [Path(start) if start is not None else Path.cwd(), Path(__file__).resolve().parents[2]]
    for root in roots:
        for base in (root, *root.parents[:2]):
            found = find_data_dir(base.joinpath("shared", *_STUDY_DATA))
            if found is not None:
                return found
    return None


def recorded_statistics(data_dir: str | Path | None = None) -> dict[str, Any] | None:
    """:func:`statistics` of the study's recorded sessions (at ``data_dir``, or found by
    :func:`find_study_data`), or None where they are not at hand."""
    found = find_data_dir(data_dir) if data_dir is not None else find_study_data()
    if found is None:
        if data_dir is not None:
            raise DataNotFound(f"{data_dir}: not the study's Data/ folder")
        return None
    return _recorded(str(found.resolve()))


@functools.lru_cache(maxsize=4)
def _recorded(path: str) -> dict[str, Any]:
    return {**statistics(load_study(path)), "path": path}


def against_study(
    runs: Mapping[str, Sequence[RunRecord]],
    summary: Mapping[str, Any],
    recorded: Mapping[str, Any] | None,
) -> dict[str, Any]:
    """The comparison a report shows: Table I beside the paper's, the statistics beside
    the recorded ones (when at hand), and the per-cell rank correlation when the scene
    has the study's shape."""
    simulated = statistics(runs)
    ins = summary["instructors"]
    table_i = {
        n: {
            "simulated": ({k: ins[n][k] for k in ("min", "max", "std", "avg", "interactions")}
                          | {"runs": ins[n]["runs"]}),
            "paper": dict(TABLE_I[n]) | {"runs": 5},
        }
        for n in instructor_order(list(ins))
        if n in TABLE_I
    }
    shaped = has_study_shape(runs)
    rho = None
    if shaped and recorded is not None:
        rho = rank_correlation(simulated["per_cell_energy"], recorded["per_cell_energy"])
    return {
        "table_i": table_i,
        "simulated": simulated,
        "recorded": dict(recorded) if recorded is not None else None,
        "gaps": gaps(simulated, recorded) if recorded is not None else {},
        "study_shape": shaped,
        "rank_correlation": rho,
    }


def _mean(values: np.ndarray) -> float | None:
    values = values[~np.isnan(values)]
    return float(values.mean()) if values.size else None
