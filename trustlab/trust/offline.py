"""The offline track: the studies' recorded instructor sessions fed to each trust model.

A recorded run gives each interaction's outcome in order: the robot asked after a negative
reward, and the advice helped when the next step's reward was +1. For each offline run the
three instructors' recordings (one run of each, drawn from the seed) are interleaved in a seeded
order and fed to the model one outcome at a time: before each, the model names whom it would ask
(its choice, with that position's generator) and its trust in the instructor whose outcome comes
is the forecast; then it observes the outcome. Positions count outcomes fed.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from domain.records import RunRecord
from domain.trust import make_model
from trustlab.trust.metrics import WINDOW, calibration, identified_at, median_ci, share_ci

#: dataset -> its Data folder, under the shared folder beside the checkout
DATASETS = {"icdl2021": Path("icdl2021") / "Data", "tcds2022": Path("tcds2022") / "Data"}
SHARED = Path(__file__).resolve().parents[2].parent / "shared"
ORDER = ("reliable", "less-reliable", "random")


def outcomes(record: RunRecord) -> np.ndarray:
    """The run's interactions' outcomes, in order: True where the advice's step was rewarded +1."""
    cumulative = np.asarray(record.cumulative, dtype=np.int64)
    rewards = np.diff(np.concatenate([[0], cumulative]))
    asked = np.flatnonzero(rewards[:-1] < 0)
    return rewards[asked + 1] > 0


def load_dataset(name: str, shared: Path = SHARED) -> dict[str, list[np.ndarray]] | None:
    """Instructor -> each recorded run's outcomes; None where the dataset's folder is absent."""
    folder = shared / DATASETS[name]
    if not folder.is_dir():
        return None
    if name == "icdl2021":
        from trustlab.analysis.study import load_study

        runs = load_study(folder)
    else:
        from trustlab.analysis.scaffolding import load_scaffolding

        _, runs = load_scaffolding(folder)
    return {instructor: [outcomes(r) for r in runs[instructor]] for instructor in ORDER if instructor in runs}


def feed(model_name: str, params: dict[str, Any], data: dict[str, list[np.ndarray]], seed: int, dataset_index: int,
         run: int) -> dict[str, Any]:
    """One offline run: the choices before each outcome, the forecasts, the instructor trusted at the end."""
    labels = list(data)
    rng = np.random.default_rng([seed, dataset_index, run])
    picked = [data[label][int(rng.integers(len(data[label])))] for label in labels]
    order = rng.permutation(np.repeat(np.arange(len(labels)), [len(p) for p in picked]))
    model = make_model(model_name, len(labels), params)
    position = [0] * len(labels)
    choices, forecasts, helped = [], [], []
    for j, i in enumerate(order):
        choices.append(model.choose(np.random.default_rng([seed, dataset_index, run, j]), j + 1))
        forecasts.append(model.trust()[i].mean)
        outcome = bool(picked[i][position[i]])
        position[i] += 1
        helped.append(outcome)
        model.observe(int(i), outcome)
    return {"run": run, "choices": np.array(choices), "forecasts": np.array(forecasts),
            "helped": np.array(helped, dtype=float), "trusted": model.trusted(), "labels": labels,
            "rates": [float(np.mean(p)) for p in picked]}


def offline_metrics(runs: list[dict[str, Any]], best: int, *, window: int = WINDOW, seed: int = 0) -> dict[str, Any]:
    ident = []
    for r in runs:
        steps = np.arange(1, r["choices"].size + 1)
        ident.append(identified_at(steps, r["choices"], lambda _s: best, window=window))
    return {"runs": len(runs),
            "identified_share": share_ci([float(r["trusted"] == best) for r in runs], seed),
            "steps_to_identify": median_ci(ident, len(runs), seed + 1),
            "calibration": calibration(np.concatenate([r["forecasts"] for r in runs]),
                                       np.concatenate([r["helped"] for r in runs]))}
