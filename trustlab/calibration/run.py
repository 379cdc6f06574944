"""``trustlab calibrate``: fit, write the profile, rerun it for the report's figures."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path

from trustlab.analysis.against_study import find_study_data
from trustlab.analysis.study import load_study

from .fit import fit, profile_of, targets
from .profile import Profile
from .report import write_report
from .simulate import simulate


def calibrate(out: Path, *, data: Path | None = None, seed: int = 0, trials: int = 200, workers: int = 2,
              runs: int = 5, iterations: int = 500,
              progress: Callable[[int, float, float], None] | None = None) -> Profile:
    """Fit the study profile to the recordings at ``data`` (default: the shared folder's);
    writes ``out/profile.json``, ``out/trials.jsonl``, ``out/report.md`` and its figures."""
    from domain.records import DataNotFound

    found = data if data is not None else find_study_data()
    if found is None:
        raise DataNotFound("no recorded sessions found: pass --data ../shared/icdl2021/Data")
    recorded = load_study(found)
    target = targets(recorded)
    out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    with (out / "trials.jsonl").open("w") as log:  # each trial as it ends: a stopped search keeps them

        def keep(trial: dict) -> None:
            log.write(json.dumps(trial) + "\n")
            log.flush()

        result = fit(target, seed=seed, trials=trials, workers=workers, runs=runs, iterations=iterations,
                     progress=progress, on_trial=keep)
    parts = profile_of(result.best_point)
    profile = Profile(parts["camera"], parts["memory"], {
        "seed": seed, "trials": trials, "runs": runs, "iterations": iterations, "data": str(found),
        "objective": result.best_value, "point": result.best_point, "statistics": result.best_statistics,
        "targets": target, "finalists": result.finalists,
    })
    profile.save(out / "profile.json")
    simulated = simulate(profile.memory, profile.camera, seed=seed, runs=runs, iterations=iterations)
    write_report(out, profile, simulated, recorded, result.history, time.perf_counter() - started)
    return profile
