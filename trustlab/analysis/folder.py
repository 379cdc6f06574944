"""The analysis of a folder of recorded sessions: ``analyze(path, out_dir)`` reads either a
results folder of this project (``runs/<instructor>/run_<k>.json``, see :mod:`domain.records`),
the study's ``Data/`` folder of pickles, or its successor's (robot-robot scaffolding, see
:mod:`trustlab.analysis.scaffolding`), and writes ``summary.json``, ``report.md`` and ``figures/*.png``.
"""

from __future__ import annotations

import json
from concurrent.futures import Executor
from pathlib import Path
from typing import Any

from domain.metrics import summarize
from domain.records import (
    DataNotFound,
    RunRecord,
    is_results_dir,
    load_results,
)
from trustlab.analysis.against_study import against_study, recorded_statistics
from trustlab.analysis.comparison import compare_with_paper, compare_with_policy_logs
from trustlab.analysis.study import find_data_dir, load_policy_logs, load_study


def load_runs(path: str | Path) -> tuple[dict[str, list[RunRecord]], dict[str, Any]]:
    """The runs at ``path`` and a description of where they came from."""
    path = Path(path)
    if not path.exists():
        raise DataNotFound(f"{path}: no such folder")
    if is_results_dir(path):
        return load_results(path), {"kind": "results", "path": str(path), "description": "recorded TrustLab runs"}
    data_dir = find_data_dir(path)
    if data_dir is None:
        raise DataNotFound(
            f"{path}: neither a results folder (runs/<instructor>/run_<k>.json), nor the study's Data/ "
            "folder (random_instructor/, less_reliable_instructor/, reliable_instructor/), nor its "
            "successor's (trust_update_tom/, base/, trust_transfer_nao/)"
        )
    return load_study(data_dir), {
        "kind": "study",
        "path": str(data_dir),
        "description": "the ICDL 2021 study's recordings on a real Pepper",
    }


def analyze(
    path: str | Path, out_dir: str | Path, *, seed: int = 0, study_data: str | Path | None = None,
    pool: Executor | None = None,
) -> dict[str, Any]:
    """Summarize the runs at ``path``; write summary.json, report.md and figures/ into ``out_dir``.

    ``seed`` seeds the bootstrap intervals. On the study's data the summary also holds
    ``study_comparison``: agreement with the paper's tables and the study's policy logs. On
    a results folder it holds ``against_study``: Table I beside the paper's and the
    statistics of :mod:`trustlab.analysis.against_study` beside those of the study's
    recordings (``study_data``, else found in the shared folder; left out when absent). On
    its successor's (or a ``trustlab scaffold`` folder), the summary is that of
    :func:`trustlab.analysis.scaffolding.summarize_conditions`.

    ``pool`` (a :class:`~trustlab.analysis.drawing.FigurePool`'s executor) draws a results
    folder's figures while this process makes the summary; without one they are drawn here.
    """
    from trustlab.analysis.drawing import finished, submit_all
    from trustlab.analysis.report import write_report
    from trustlab.analysis.scaffolding import analyze_scaffolding, find_scaffolding_dir

    if (Path(path) / "scaffold.json").is_file():  # a `trustlab scaffold` folder: its conditions' summary
        from trustlab.scaffold import analyze_scaffold

        return analyze_scaffold(path, out_dir)
    scaffolding_dir = find_scaffolding_dir(path) if not is_results_dir(path) else None
    if scaffolding_dir is not None:
        return analyze_scaffolding(scaffolding_dir, out_dir, seed=seed)
    runs, source = load_runs(path)
    out_dir = Path(out_dir)
    scene_png = Path(path) / "scene.png" if source["kind"] == "results" else None
    td_before = source["kind"] == "results"
    drawing = None
    if pool is not None:  # the figures first: the pool draws them while this process makes the summary
        drawing = submit_all(pool, runs, out_dir / "figures", scene_png=scene_png, td_before=td_before)
    summary = summarize(runs, seed=seed)
    summary["source"] = source
    if source["kind"] == "study":
        comparison = {"paper": compare_with_paper(summary)}
        logs_dir = Path(source["path"]).parent / "Logs"
        if logs_dir.is_dir():
            comparison["policy_logs"] = compare_with_policy_logs(summary, load_policy_logs(logs_dir))
        summary["study_comparison"] = comparison
    else:
        summary["against_study"] = against_study(runs, summary, recorded_statistics(study_data))
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2), encoding="utf-8")
    if drawing is not None:
        figures = finished(drawing)
    else:  # matplotlib only here: the CLI and the experiment import this package without drawing
        from trustlab.analysis.figures import render_all

        figures = render_all(runs, out_dir / "figures", scene_png=scene_png, td_before=td_before)
    write_report(summary, figures, out_dir)
    return summary

