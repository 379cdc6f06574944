"""Run a sweep's trials as Ray tasks, keep each finished one, gather the table and the plot.

Every finished trial is written at once to ``OUT/trials/<trial id>.json`` (its
parameters, the experiment's summary, its time), by the driver, so a sweep stopped
for any reason resumes where it was: rerun the same command and only the trials
without a file run. Ray runs the trials locally by default (``ray.init()`` with this
machine's CPUs, no dashboard) or on an existing cluster (``address``: ``auto``,
``HOST:6379`` or ``ray://HOST:10001``), one CPU each.
"""

from __future__ import annotations

import json
import os
import socket
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from .config import Sweep, Trial
from .table import plot_margin, write_tables
from .trial import cell, run_trial, trial_row

#: the local instance's object store: trials pass only small dicts back
OBJECT_STORE_BYTES = 200 * 1024 * 1024
REACH_TIMEOUT = 3.0


class SweepError(RuntimeError):
    """The sweep could not run (Ray missing or unreachable, an unwritable folder)."""


@dataclass
class SweepResult:
    out: Path
    rows: list[dict[str, Any]]
    ran: int  #: trials run by this call (the others were found finished)
    failed: dict[str, str] = field(default_factory=dict)  #: trial id -> why
    tables: list[Path] = field(default_factory=list)
    plot: Path | None = None
    seconds: float = 0.0


def trial_file(out: Path, trial: Trial) -> Path:
    return out / "trials" / f"{trial.id}.json"


def finished(out: Path, trial: Trial) -> dict[str, Any] | None:
    """The trial's saved result, if it finished before (same parameters, readable file)."""
    try:
        saved = json.loads(trial_file(out, trial).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return saved if saved.get("params") == trial.params and "summary" in saved else None


def _save(out: Path, trial: Trial, result: dict[str, Any]) -> None:
    path = trial_file(out, trial)
    doc = {"id": trial.id, "params": trial.params, "finished": datetime.now(timezone.utc).isoformat(), **result}
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(doc, indent=1), encoding="utf-8")
    tmp.replace(path)


def _ray():
    try:
        import ray
    except ImportError as exc:
        raise SweepError("sweeps run on Ray: pip install 'trustlab[sweep]'") from exc
    return ray


def _check_reachable(address: str) -> None:
    """Ray retries a silent ``HOST:PORT`` for minutes; say at once when nothing listens there."""
    host, sep, port = address.rpartition(":")
    if address == "auto" or "://" in address or not sep or not port.isdigit():
        return
    try:
        socket.create_connection((host, int(port)), timeout=REACH_TIMEOUT).close()
    except OSError as exc:
        raise SweepError(f"no Ray cluster answers at {address} ({exc}); start one with `ray start --head` "
                         "there, or leave --address out to run on a local instance") from exc


def _connect(ray, address: str | None, cpus: int | None) -> bool:
    """Join or start Ray; True when this call started it (and so shuts it down)."""
    if address:
        _check_reachable(address)
    if ray.is_initialized():
        return False
    try:
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(num_cpus=cpus or os.cpu_count(), include_dashboard=False,
                     object_store_memory=OBJECT_STORE_BYTES, log_to_driver=False)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        where = f"the Ray cluster at {address}" if address else "a local Ray instance"
        raise SweepError(f"cannot start or join {where}: {exc}") from exc
    return True


def _describe(trial: Trial, keys: tuple[str, ...]) -> str:
    shown = {k: trial.params[k] for k in keys} or {"seed": trial.params["seed"]}
    return " ".join(f"{k}={cell(v)}" for k, v in shown.items())


def _results(ray, task, todo: list[Trial], parallel: int) -> Iterator[tuple[Trial, dict | None, str | None]]:
    """(trial, result, error) as trials finish, at most ``parallel`` submitted at a time."""
    pending = list(reversed(todo))
    running: dict[Any, Trial] = {}
    try:
        while pending or running:
            while pending and len(running) < parallel:
                trial = pending.pop()
                running[task.remote(trial.params)] = trial
            ready, _ = ray.wait(list(running), num_returns=1)
            trial = running.pop(ready[0])
            try:
                yield trial, ray.get(ready[0]), None
            except ray.exceptions.RayError as exc:
                cause = getattr(exc, "cause", None) or exc
                yield trial, None, f"{type(cause).__name__}: {str(cause).strip().splitlines()[-1]}"
    finally:
        for ref in running:  # interrupted: stop what is still running
            ray.cancel(ref, force=True)


def run_sweep(sweep: Sweep, out: Path, *, address: str | None = None, parallel: int | None = None,
              cpus: int | None = None, console: Console | None = None) -> SweepResult:
    console = console or Console()
    started = time.perf_counter()
    try:
        (out / "trials").mkdir(parents=True, exist_ok=True)
        (out / "sweep.json").write_text(json.dumps(
            {"name": sweep.name, "search": sweep.search, "reference": sweep.reference, "swept": sweep.swept,
             "config": sweep.source, "trials": [{"id": t.id, "params": t.params} for t in sweep.trials]},
            indent=1), encoding="utf-8")
    except OSError as exc:
        raise SweepError(f"cannot write the sweep's results to {out}: {exc}") from exc
    results = {t.id: saved for t in sweep.trials if (saved := finished(out, t)) is not None}
    todo = [t for t in sweep.trials if t.id not in results]
    console.print(f"sweep {sweep.name}: {len(sweep.trials)} trials ({sweep.search}), {len(results)} already "
                  f"finished, {len(todo)} to run -> {out}")
    failed: dict[str, str] = {}
    if todo:
        ray = _ray()
        started_ray = _connect(ray, address, cpus)
        try:
            slots = parallel or max(1, int(ray.cluster_resources().get("CPU", 1)))
            task = ray.remote(num_cpus=1, max_retries=0)(run_trial)
            columns = (TextColumn("[bold]trials"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                       TimeRemainingColumn())
            with Progress(*columns, console=console) as progress:
                bar = progress.add_task("trials", total=len(sweep.trials), completed=len(results))
                for trial, result, error in _results(ray, task, todo, slots):
                    what = _describe(trial, sweep.swept)
                    if error is None:
                        _save(out, trial, result)
                        results[trial.id] = result
                        row = trial_row(trial, result, sweep.reference, sweep.swept)
                        margin = "-" if row["margin"] is None else f"{row['margin']:+.1f}"
                        progress.console.print(f"  {trial.id[:8]} {what}: trusts {row['trusted']}, margin {margin} "
                                               f"({result['elapsed']:.1f} s)")
                    else:
                        failed[trial.id] = error
                        progress.console.print(f"  [red]{trial.id[:8]} {what}: failed: {error}[/red]")
                    progress.advance(bar)
        finally:
            if started_ray:
                ray.shutdown()
    rows = [trial_row(t, results[t.id], sweep.reference, sweep.swept) for t in sweep.trials if t.id in results]
    result = SweepResult(out=out, rows=rows, ran=len(todo) - len(failed), failed=failed)
    if rows:
        result.tables = write_tables(rows, out)
        result.plot = plot_margin(rows, sweep.swept, sweep.reference, out / "margin.png")
    result.seconds = time.perf_counter() - started
    return result
