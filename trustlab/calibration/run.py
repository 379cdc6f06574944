"""``trustlab calibrate``: fit, write the profile, then judge it out of sample for the report.

On the study's scene (a scene folder whose cells have the study's shape and kinds, as
``trustlab scene import-study`` writes it) the objective holds each cell's mean energy, and
the report cross-validates over cells. Then the calibrated profile runs the full protocol
on the calibrated scene and on the other one (the built-in scene, or the study's scene read
from the recordings' ``Assets/`` when it is at hand), and its per-cell means on the study's
scene are set beside Pepper's later sessions (``../shared/tcds2022/Data``, runs 5-9).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from domain.records import RunRecord
from trustlab.analysis.against_study import find_study_data, has_study_shape, rank_correlation
from trustlab.analysis.study import load_study

from . import DEFAULT_TRIALS
from .fit import cell_means, cross_validate, fit, kind_ratios_of, profile_of, protocol, table_i, targets
from .profile import Profile
from .report import write_report

#: the runs of Pepper's later sessions (the successor study's instructor folders; runs 0-4
#: are the first study's files)
LATER_RUNS = range(5, 10)
#: the names the built-in scene, and the study's scene imported under OUT, go by in the report
BUILT_IN, IMPORTED = "built-in", "OUT/study-scene"


def report_seed(seed: int) -> int:
    """The seed the report's full protocols run on: not the search's, nor its rechecks'."""
    return seed + 1


def scene_is_studys(scene_dir: Path | None, recorded: dict[str, list[RunRecord]]) -> bool:
    """Whether the scene folder shows the study's cells: the recordings have the study's shape
    and give per-cell kinds, and the scene's grid, stored cells and every cell's kind are theirs."""
    if scene_dir is None or not has_study_shape(recorded):
        return False
    from services.common.scene import category, load_scene

    scene = load_scene(scene_dir)
    first = next(r for recs in recorded.values() for r in recs)
    if first.cell_kinds is None or scene.n_cells != first.rows * first.cols:
        return False
    return ([category(c) for c in scene.cells] == list(first.cell_kinds)
            and scene.stored_cells() == list(first.stored_cells))


def find_later_sessions(data: Path) -> Path | None:
    """The successor study's Data folder beside the study's (``shared/tcds2022/Data``), if any."""
    from trustlab.analysis.scaffolding import INSTRUCTOR_FOLDERS

    for root in (data.parent.parent, data.parent):
        candidate = root / "tcds2022" / "Data"
        if all((candidate / folder).is_dir() for folder in INSTRUCTOR_FOLDERS):
            return candidate
    return None


def load_later_sessions(folder: Path) -> dict[str, list[RunRecord]]:
    """Runs 5-9 of Pepper with each online instructor in the successor study."""
    from trustlab.analysis.scaffolding import INSTRUCTOR_FOLDERS
    from trustlab.analysis.study import load_instructor_runs

    return {name: [r for r in load_instructor_runs(folder / sub, name, source="tcds2022") if r.run in LATER_RUNS]
            for sub, name in INSTRUCTOR_FOLDERS.items()}


def study_scene_dir(data: Path, out: Path) -> Path | None:
    """The study's scene as a folder under ``out`` from the recordings' ``Assets/`` (beside their
    Data folder), or None where the images are not at hand."""
    from services.common.scene import SceneError

    target = out / "study-scene"
    if (target / "layout.json").is_file():
        return target
    try:
        from trustlab.study_scene import import_study

        import_study(data.parent, target)
    except SceneError:
        return None
    return target


def later_sessions(later: Path | None, recorded: dict[str, list[RunRecord]],
                   simulated: list[float | None] | None, kinds: list[str]) -> dict[str, Any]:
    """(b): the calibrated profile's per-cell means on the study's scene against Pepper's later sessions."""
    if later is None:
        return {"available": False, "why": "the successor study's recordings (../shared/tcds2022/Data) are not here"}
    runs = load_later_sessions(later)
    means = cell_means(runs)
    first = cell_means(recorded)
    out: dict[str, Any] = {
        "available": True, "path": str(later), "runs": {n: [r.run for r in rs] for n, rs in runs.items()},
        "per_cell_energy": means, "kind_ratios": kind_ratios_of(means, kinds),
        "rho_first_study": rank_correlation(first, means),
    }
    if simulated is None:
        out["rho"] = None
        out["why"] = "no run on the study's scene (its images are not at hand)"
    else:
        out["rho"] = rank_correlation(simulated, means)
    return out


def calibrate(out: Path, *, data: Path | None = None, scene: Path | None = None, seed: int = 0,
              trials: int = DEFAULT_TRIALS, workers: int = 2, runs: int = 5, iterations: int = 500,
              progress: Callable[[int, float, float], None] | None = None) -> Profile:
    """Fit the study profile to the recordings at ``data`` (default: the shared folder's) on the
    scene folder ``scene`` (default: the built-in scene); writes ``out/profile.json``,
    ``out/trials.jsonl``, ``out/report.md`` and its figures."""
    from domain.records import DataNotFound

    found = data if data is not None else find_study_data()
    if found is None:
        raise DataNotFound("no recorded sessions found: pass --data ../shared/icdl2021/Data")
    found = Path(found)
    recorded = load_study(found)
    on_study = scene_is_studys(scene, recorded)
    target = targets(recorded, per_cell=on_study)
    kinds = list(next(r for recs in recorded.values() for r in recs).cell_kinds)
    out.mkdir(parents=True, exist_ok=True)
    scene_path = None if scene is None else str(Path(scene).resolve())
    started = time.perf_counter()
    with ProcessPoolExecutor(max_workers=workers) as pool:
        with (out / "trials.jsonl").open("w") as log:  # each trial as it ends: a stopped search keeps them

            def keep(trial: dict) -> None:
                log.write(json.dumps(trial) + "\n")
                log.flush()

            result = fit(target, seed=seed, trials=trials, workers=workers, runs=runs, iterations=iterations,
                         scene=scene_path, pool=pool, progress=progress, on_trial=keep)
        searched = time.perf_counter() - started
        # (c) the full protocol with the calibrated profile, on the calibrated scene and the other
        scenes: dict[str, str | None] = {scene_path or BUILT_IN: scene_path}
        study_dir = scene_path if on_study else None
        if scene_path is not None:
            scenes[BUILT_IN] = None
        if study_dir is None:
            made = study_scene_dir(found, out)
            if made is not None:
                study_dir = str(made.resolve())
                scenes[IMPORTED] = study_dir
        check = report_seed(seed)
        futures = {name: pool.submit(protocol, result.best_point, check, runs, iterations, path)
                   for name, path in scenes.items()}
        protocols = {name: f.result() for name, f in futures.items()}
    study_name = next((name for name, path in scenes.items() if path is not None and path == study_dir), None)
    study_means = cell_means(protocols[study_name]) if study_name is not None else None
    later = find_later_sessions(found)
    summary: dict[str, Any] = {  # out of sample
        "per_cell": on_study,
        "cross_validation": cross_validate(result.history, target) if on_study else None,
        "later_sessions": later_sessions(later, recorded, study_means, kinds),
        "protocol": {
            "seed": check, "runs": runs, "iterations": iterations,
            "scenes": {name: {"study_scene": name == study_name, "table_i": table_i(records),
                              "kind_ratios": kind_ratios_of(cell_means(records), kinds),
                              "rho": (rank_correlation(cell_means(records), cell_means(recorded))
                                      if name == study_name else None)}
                       for name, records in protocols.items()},
        },
    }
    parts = profile_of(result.best_point)
    profile = Profile(parts["camera"], parts["memory"], {
        "seed": seed, "trials": trials, "runs": runs, "iterations": iterations, "data": str(found),
        "scene": scene_path or BUILT_IN, "objective": result.best_value, "point": result.best_point,
        "statistics": result.best_statistics, "targets": target, "finalists": result.finalists,
        **summary,
    })
    profile.save(out / "profile.json")  # no timings in it: one seed, one file
    calibrated_runs = protocols[scene_path or BUILT_IN]
    write_report(out, profile, calibrated_runs, recorded, result.history,
                 {"search": searched, "total": time.perf_counter() - started, "trials": trials})
    return profile
