"""Fit a simulated robot's camera to a robot's recorded per-cell energies, perception alone.

What a robot pays to recall a cell depends on how it sees the cell, not on how it learns:
the recordings' per-cell energies (``st_energy / state_visits``) are a property of the robot,
its camera and the scene. So the fit films each cell of the scene with the candidate camera
(``runs`` rooms of :meth:`CameraModel.for_run`, ``looks`` films each), recalls it with the
study's memory and compares the per-cell means with the recorded ones: no learner, no
instructor, a trial in about a second. The search is Optuna's TPE sampler, seeded; its space
holds only physical parameters of the camera (:data:`SPACE`: distance, exposure, focus blur,
sensor noise).

The successor study's Nao (``../shared/tcds2022/Data``) is fitted on its ``base`` runs and
judged on the runs held back (``trust_update_tom``, ``trust_transfer_nao``): per-cell rank
correlation and per-kind energy over its stored cells.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from clients.pepper.profiles import camera_model
from domain.records import DataNotFound
from domain.step import draw_rng
from services.common.scene import Scene, category
from services.memory.bank import MemoryBank
from services.memory.preprocess import to_bipolar
from services.memory.settings import memory_settings
from trustlab.analysis.against_study import KINDS, per_cell_energy, rank_correlation

from .fit import Param

#: what a robot's camera fit searches: where it stands and how its camera exposes and blurs
SPACE: tuple[Param, ...] = (
    Param("screen_fraction", 0.30, 0.65, help="the picture's height in the image (fraction): the robot's distance"),
    Param("exposure", 0.8, 2.6, help="the camera's exposure (a luminance of 1/exposure saturates)"),
    Param("blur", 0.2, 1.6, help="focus blur, sigma in pixels of the robot's own image"),
    Param("noise_sigma", 0.0, 16.0, help="sensor noise per pixel (output levels)"),
)
#: the successor study's Nao: fitted on these conditions, judged on the others
FIT_CONDITIONS = ("caregiver-base",)
HELD_BACK_CONDITIONS = ("caregiver-tom", "trust-transfer")
#: how the per-kind gaps, the per-cell log ratios and the rank disagreement weigh in the objective
WEIGHTS = {"kind_ratios": 3.0, "log_ratio": 1.0, "rank": 1.0}


def camera_fields(point: Mapping[str, float]) -> dict[str, Any]:
    """The camera fields of a point of :data:`SPACE`."""
    blur = round(float(point["blur"]), 3)
    return {"screen_fraction": round(float(point["screen_fraction"]), 4),
            "exposure": round(float(point["exposure"]), 3), "blur_sigma": [blur, blur],
            "noise_sigma": round(float(point["noise_sigma"]), 2)}


def cell_energies(scene: Scene, fields: Mapping[str, Any], *, robot: str, runs: int = 2, looks: int = 3,
                  seed: int = 0, window: int | None = None) -> np.ndarray:
    """Each cell's mean energy when ``robot`` with these camera fields films it (``runs`` rooms,
    ``looks`` films a cell in each) and the study's memory recalls it; seeded by ``seed``."""
    extra = {"energy_window": window} if window is not None else {}
    bank = MemoryBank.from_settings(scene, memory_settings("study", **extra))
    camera = camera_model(dict(fields), robot, "study")
    totals = np.zeros(len(scene.cells))
    for run in range(runs):
        room = camera.for_run(draw_rng(seed + run, 0, "lighting"))
        rng = np.random.default_rng([seed, run])
        for cell in scene.cells:
            for _ in range(looks):
                vector = to_bipolar(room.film(scene.images[cell.id], rng), bank.prep)
                totals[cell.id] += bank.recall(vector, seed=int(rng.integers(1 << 31))).energy
    return totals / (runs * looks)


def kind_ratios(cells: Sequence[float], kinds: Sequence[str]) -> dict[str, float | None]:
    """Each kind's mean energy over the stored cells' mean (None where a kind has no cell)."""
    cells, kinds = np.asarray(cells, dtype=np.float64), np.asarray(kinds)
    stored = np.nanmean(cells[kinds == "stored"])
    return {k: float(np.nanmean(cells[kinds == k]) / stored) if (kinds == k).any() else None for k in KINDS}


def score(simulated: np.ndarray, target: np.ndarray, kinds: Sequence[str]) -> dict[str, float]:
    """The objective (lower is closer) and its parts: squared relative gaps of the kind ratios,
    mean squared log ratio of the cells' means, 1 - rank correlation."""
    want, got = kind_ratios(target, kinds), kind_ratios(simulated, kinds)
    gaps = sum((got[k] / want[k] - 1.0) ** 2 for k in KINDS if want[k] and got[k] is not None)
    known = np.isfinite(target) & (target > 0) & (simulated > 0)
    log_ratio = float(np.mean(np.log(simulated[known] / target[known]) ** 2))
    rho = rank_correlation(simulated.tolist(), target.tolist())
    rank = 1.0 - (rho if rho is not None else -1.0)
    value = WEIGHTS["kind_ratios"] * gaps + WEIGHTS["log_ratio"] * log_ratio + WEIGHTS["rank"] * rank
    return {"objective": value, "kind_gaps": gaps, "log_ratio": log_ratio, "rho": rho}


def recorded_nao_cells(data: Path) -> dict[str, np.ndarray]:
    """The Nao's per-cell mean energies of each condition of the successor study's ``Data``."""
    from trustlab.analysis.scaffolding import find_scaffolding_dir, load_scaffolding

    found = find_scaffolding_dir(data)
    if found is None:
        raise DataNotFound(f"{data}: not the successor study's Data folder (no base, trust_update_tom or "
                           "trust_transfer_nao); pass --data ../shared/tcds2022/Data")
    conditions, _ = load_scaffolding(found)
    missing = [c for c in (*FIT_CONDITIONS, *HELD_BACK_CONDITIONS) if c not in conditions]
    if missing:
        raise DataNotFound(f"{found}: no runs of {', '.join(missing)}")
    return {name: per_cell_energy([run.learner for run in runs]) for name, runs in conditions.items()}


@dataclass
class RobotFit:
    point: dict[str, float]
    camera: dict[str, Any]
    fitted: dict[str, float]  #: the score on the fitted conditions
    history: list[dict[str, Any]]


def fit_camera(scene: Scene, target: np.ndarray, *, robot: str, seed: int = 0, trials: int = 80,
               progress: Callable[[int, float, float], None] | None = None) -> RobotFit:
    """Search :data:`SPACE` for the camera whose per-cell energies come closest to ``target``."""
    import optuna

    kinds = [category(c) for c in scene.cells]
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    sampler = optuna.samplers.TPESampler(seed=seed, n_startup_trials=min(20, trials), multivariate=True)
    study = optuna.create_study(direction="minimize", sampler=sampler)
    distributions = {p.name: optuna.distributions.FloatDistribution(p.low, p.high, log=p.log) for p in SPACE}
    history: list[dict[str, Any]] = []
    for done in range(1, trials + 1):
        trial = study.ask(distributions)
        scored = score(cell_energies(scene, camera_fields(trial.params), robot=robot, seed=seed), target, kinds)
        study.tell(trial, scored["objective"])
        history.append({"trial": trial.number, "params": trial.params, **scored})
        if progress:
            progress(done, scored["objective"], study.best_value)
    best = min(history, key=lambda h: h["objective"])
    return RobotFit(dict(best["params"]), camera_fields(best["params"]),
                    {k: best[k] for k in ("objective", "kind_gaps", "log_ratio", "rho")}, history)


def judge(scene: Scene, fields: Mapping[str, Any], recorded: Mapping[str, np.ndarray], *, robot: str,
          seed: int, runs: int = 5, looks: int = 4) -> dict[str, Any]:
    """The camera against each recorded condition and the held-back ones pooled: per-cell rank
    correlation and kind ratios, on seeds apart from the search's."""
    kinds = [category(c) for c in scene.cells]
    simulated = cell_energies(scene, fields, robot=robot, runs=runs, looks=looks, seed=seed + 1000)
    held = np.nanmean([recorded[c] for c in HELD_BACK_CONDITIONS], axis=0)
    rows = {**{name: recorded[name] for name in recorded}, "held back, pooled": held}
    return {
        "simulated": {"cells": simulated.tolist(), "kind_ratios": kind_ratios(simulated, kinds)},
        "conditions": {name: {"cells": cells.tolist(), "kind_ratios": kind_ratios(cells, kinds),
                              "rho": rank_correlation(simulated.tolist(), cells.tolist()),
                              "held_back": name not in FIT_CONDITIONS}
                       for name, cells in rows.items()},
    }


def calibrate_robot(out: Path, *, robot: str, data: Path, scene: Scene, seed: int = 0, trials: int = 80,
                    progress: Callable[[int, float, float], None] | None = None) -> dict[str, Any]:
    """Fit ``robot``'s camera to the Nao's recorded ``base`` runs; judge it on the runs held back.
    Writes ``out/profile.json`` (camera fields, loadable by ``--camera``) and ``out/report.md``."""
    started = time.perf_counter()
    recorded = recorded_nao_cells(data)
    target = np.nanmean([recorded[c] for c in FIT_CONDITIONS], axis=0)
    result = fit_camera(scene, target, robot=robot, seed=seed, trials=trials, progress=progress)
    judged = judge(scene, result.camera, recorded, robot=robot, seed=seed)
    out.mkdir(parents=True, exist_ok=True)
    profile = {"camera": result.camera, "memory": {"perception": "study"},
               "calibration": {"robot": robot, "seed": seed, "trials": trials, "data": str(data),
                               "fitted_on": list(FIT_CONDITIONS), "point": result.point, "fitted": result.fitted,
                               "judged": judged, "seconds": time.perf_counter() - started}}
    (out / "profile.json").write_text(json.dumps(profile, indent=2) + "\n")
    with (out / "trials.jsonl").open("w") as log:
        for h in result.history:
            log.write(json.dumps(h) + "\n")
    (out / "report.md").write_text(report(profile))
    return profile


def report(profile: Mapping[str, Any]) -> str:
    """The robot calibration's report: the fitted camera, each condition's per-cell rank
    correlation and kind ratios beside the simulated ones."""
    cal = profile["calibration"]
    judged = cal["judged"]
    lines = [f"# Calibration of {cal['robot']}'s camera", "",
             f"Fitted on {', '.join(cal['fitted_on'])} ({cal['trials']} trials, seed {cal['seed']}, "
             f"{cal['seconds']:.0f} s), perception alone: each cell filmed and recalled by the study's memory.", "",
             "| camera field | value |", "| --- | --- |"]
    lines += [f"| {k} | {v} |" for k, v in profile["camera"].items()]
    lines += ["", "Per-cell rank correlation (Spearman) of the simulated robot's mean energies with each "
              "recorded condition's, and each kind's energy over the stored cells':", "",
              "| | held back | rho | " + " | ".join(KINDS) + " |",
              "| --- | --- | --- | " + " | ".join("---" for _ in KINDS) + " |"]
    sim = judged["simulated"]["kind_ratios"]
    lines.append("| simulated | | | " + " | ".join(_num(sim[k]) for k in KINDS) + " |")
    for name, row in judged["conditions"].items():
        lines.append(f"| {name} | {'yes' if row['held_back'] else 'no'} | {_num(row['rho'])} | "
                     + " | ".join(_num(row["kind_ratios"][k]) for k in KINDS) + " |")
    return "\n".join(lines) + "\n"


def _num(value: float | None) -> str:
    return "-" if value is None or (isinstance(value, float) and math.isnan(value)) else f"{value:.2f}"

