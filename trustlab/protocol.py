"""The study's protocol end to end: every instructor x runs x iterations, then the analysis.

The experiment runs from this process (trustlab/experiment.py) or split over worker
processes with an in-process system each (trustlab/workers.py); either writes the results
folder that `trustlab analyze` reads, and this adds summary.json, report.md and the figures.
"""

from __future__ import annotations

import asyncio

from rich.console import Console

from trustlab.analysis.folder import analyze
from trustlab.experiment import ExperimentError, ExperimentOptions, run_here
from trustlab.workers import run_in_workers


async def run_experiment(opts: ExperimentOptions, console: Console | None = None) -> dict:
    console = console or Console()
    out = opts.out_dir()
    workers = opts.processes()
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write-test"
        probe.write_text("ok")
        probe.unlink()
    except OSError as exc:
        raise ExperimentError(f"cannot write results to {out}: {exc}") from exc
    if workers > 1:
        await run_in_workers(opts, out, workers, console)
    else:
        await run_here(opts, out, console)
    return await asyncio.to_thread(analyze, out, out)
