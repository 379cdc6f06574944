"""The study's protocol end to end: every instructor x runs x iterations, then the analysis.

The experiment runs from this process (trustlab/experiment.py) or split over worker
processes with an in-process system each (trustlab/workers.py); either writes the results
folder that `trustlab analyze` reads, and this adds summary.json, report.md and the figures;
`trustlab attach` writes the same folder of an experiment posted earlier (``--detach``).

The figures are drawn by a pool of processes (trustlab/analysis/drawing.py: one spawned process
that imports matplotlib and forks its drawers) started while the protocol runs, so that its
matplotlib is imported by then: from this process, once the experiment is posted (the steps run
in the services, or on one core of this process); over worker processes at once, beside the
start of the workers' server, which leaves a core idle while it preloads. The
services an experiment started for itself are stopped while the analysis runs.
"""

from __future__ import annotations

import asyncio
import contextlib
from pathlib import Path

from rich.console import Console

from services.agent.schemas import ExperimentInfo
from trustlab.analysis.drawing import FigurePool
from trustlab.analysis.folder import analyze
from trustlab.experiment import ExperimentError, ExperimentOptions, attach, run_here
from trustlab.workers import run_in_workers


def writable(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write-test"
        probe.write_text("ok")
        probe.unlink()
    except OSError as exc:
        raise ExperimentError(f"cannot write results to {out}: {exc}") from exc


async def run_experiment(opts: ExperimentOptions, console: Console | None = None) -> dict:
    console = console or Console()
    out = opts.out_dir()
    workers = opts.processes()
    writable(out)
    with FigurePool() as pool, contextlib.ExitStack() as stopped:  # (the services stopped, then the pool)
        if workers > 1:
            pool.start()  # its imports on the core the workers' server leaves idle as it starts
            await run_in_workers(opts, out, workers, console)
        else:
            await run_here(opts, out, console, on_start=pool.start, defer=stopped.callback)
        pool.start()  # (started already, unless the experiment had nothing to run)
        return await asyncio.to_thread(analyze, out, out, pool=pool.executor)


async def attach_experiment(experiment_id: str, out: Path, console: Console | None = None,
                            agent_wait: float = 120.0) -> tuple[dict, ExperimentInfo]:
    """`trustlab attach`: an experiment posted earlier followed to its end, its runs written and
    analysed into ``out`` as a foreground run's; returns the summary and the experiment."""
    console = console or Console()
    writable(out)
    with FigurePool() as pool:
        info = await attach(experiment_id, out, console, agent_wait, on_start=pool.start)
        pool.start()
        return await asyncio.to_thread(analyze, out, out, pool=pool.executor), info
