"""Run a sweep with Ray Tune, resume it with Tune's restore, gather the table and the plot.

The sweep is one Tune experiment in ``OUT/tune/<name>-<key>`` (the key a hash of the sweep
file's search, so another file is another experiment). Tune keeps the experiment's state
there as trials finish; a sweep stopped for any reason (Ctrl-C, a crash, a killed process)
resumes where it was: rerun the same command and ``Tuner.restore`` runs only the trials that
had not finished, failed ones again. Ray runs locally by default (``ray.init()`` with this
machine's CPUs, no dashboard) or on an existing cluster (``address``: ``auto``,
``HOST:6379`` or ``ray://HOST:10001``), one CPU a trial.
"""

from __future__ import annotations

import json
import logging
import os
import socket
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from domain.errors import Unavailable

from .config import Sweep, SweepConfigError, Trial, resolve
from .table import plot_margin, write_tables
from .trial import DEFAULT_TRANSPORT, cell, run_trial, trial_row

#: the local instance's object store: trials pass only small dicts back
OBJECT_STORE_BYTES = 200 * 1024 * 1024
REACH_TIMEOUT = 3.0
#: seconds between Tune's saves of the experiment's state (its default: 10 or more): what a
#: killed sweep may lose of its finished trials (Ctrl-C saves it at once)
STATE_PERIOD_S = 5
#: Tune's console reporter off (the sweep prints its own progress), its per-trial logs JSON only
TUNE_ENV = {"RAY_AIR_NEW_OUTPUT": "0", "TUNE_DISABLE_AUTO_CALLBACK_LOGGERS": "1",
            "TUNE_GLOBAL_CHECKPOINT_S": str(STATE_PERIOD_S)}


class SweepError(Unavailable):
    """The sweep could not run (Ray missing or unreachable, an unwritable folder)."""


@dataclass
class SweepResult:
    out: Path
    rows: list[dict[str, Any]]
    ran: int  #: trials run by this call (the others were found finished)
    failed: dict[str, str] = field(default_factory=dict)  #: trial id -> why
    summaries: dict[str, dict[str, Any]] = field(default_factory=dict)  #: trial id -> the agent's summary
    interrupted: bool = False  #: stopped before every trial ran: rerun to go on
    tables: list[Path] = field(default_factory=list)
    plot: Path | None = None
    seconds: float = 0.0


def experiment_path(sweep: Sweep, out: Path) -> Path:
    return (out / "tune" / f"{sweep.name}-{sweep.key}").resolve()


def _tune():
    try:
        from ray import tune
    except ImportError as exc:
        raise SweepError("sweeps run on Ray Tune: pip install 'trustlab[sweep]'") from exc
    return tune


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
            ray.init(address=address, log_to_driver=False, logging_level="warning")
        else:
            ray.init(num_cpus=cpus or os.cpu_count(), include_dashboard=False, logging_level="warning",
                     object_store_memory=OBJECT_STORE_BYTES, log_to_driver=False)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        where = f"the Ray cluster at {address}" if address else "a local Ray instance"
        raise SweepError(f"cannot start or join {where}: {exc}") from exc
    return True


def _error(exc: BaseException) -> str:
    cause = getattr(exc, "cause", None) or exc
    return f"{type(cause).__name__}: {str(cause).strip().splitlines()[-1]}"


def _name(config: dict[str, Any] | None, swept: tuple[str, ...]) -> tuple[str, str]:
    """(trial id, the swept values) of a point, for the progress lines and the failures."""
    config = config or {}
    try:
        trial_id, params = (trial := resolve(config)).id, trial.params
    except SweepConfigError:  # an optuna point the agent would refuse
        trial_id, params = "invalid", config
    shown = {k: params.get(k) for k in swept} or {"seed": params.get("seed")}
    return trial_id, " ".join(f"{k}={cell(v)}" for k, v in shown.items())


class _Display:
    """The progress bar the running sweep prints to. Tune pickles its callbacks with the
    experiment, so the callback finds the display here rather than holding it."""

    current: _Display | None = None

    def __init__(self, progress: Progress, bar, sweep: Sweep):
        self.progress, self.bar, self.sweep = progress, bar, sweep
        self.ran = 0

    def finished(self, metrics: dict[str, Any]) -> None:
        self.ran += 1
        trial_id, what = _name(metrics["params"], self.sweep.swept)
        row = trial_row(Trial(metrics["params"]), metrics, self.sweep.reference, self.sweep.swept)
        margin = "-" if row["margin"] is None else f"{row['margin']:+.1f}"
        self.progress.console.print(f"  {trial_id[:8]} {what}: trusts {row['trusted']}, margin {margin} "
                                    f"({metrics['elapsed']:.1f} s)")
        self.progress.advance(self.bar)

    def failed(self, config, why: str) -> None:
        trial_id, what = _name(config, self.sweep.swept)
        self.progress.console.print(f"  [red]{trial_id[:8]} {what}: failed: {escape(why)}[/red]")
        self.progress.advance(self.bar)


def _callback(tune):
    class ProgressLines(tune.Callback):
        """Each trial's line on the sweep's progress display as Tune finishes it."""

        def on_trial_complete(self, iteration, trials, trial, **info):
            if _Display.current and "trial" in (trial.last_result or {}):
                _Display.current.finished(trial.last_result)

        def on_trial_error(self, iteration, trials, trial, **info):
            if _Display.current:  # the traceback's last line, from the trial's error file
                error = Path(trial.error_file) if trial.error_file else None
                lines = error.read_text(encoding="utf-8").strip().splitlines() if error and error.exists() else []
                _Display.current.failed(trial.config, lines[-1] if lines else "see the trial's error.txt")

    return ProgressLines()


@contextmanager
def _quiet_tune():
    """Tune's own log lines off: the progress display says which trials failed and why (the
    tracebacks are in each trial's error.txt), and the sweep's summary what is left to run."""
    logger = logging.getLogger("ray.tune")
    level = logger.level
    logger.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        logger.setLevel(level)


def _finished(results) -> dict[str, dict[str, Any]]:
    """Trial id -> what the trial reported, for every trial that finished (a repeated point once)."""
    return {} if results is None else {
        r.metrics["trial"]: r.metrics for r in results if r.error is None and "trial" in r.metrics}


def _missing(results, sweep: Sweep) -> int:
    """How many trials neither finished nor failed: the sweep was stopped before them."""
    finished = _finished(results)
    errors = 0 if results is None else len(results.errors)
    if sweep.trials:  # a grid or a random search: its trials are known
        return max(0, sum(t.id not in finished for t in sweep.trials) - errors)
    return max(0, sweep.count - errors - sum(r.error is None and "trial" in r.metrics for r in results or ()))


def _complete(results, sweep: Sweep) -> bool:
    return results is not None and not results.errors and _missing(results, sweep) == 0


def _fit(tune, sweep: Sweep, path: Path, restore: bool, parallel: int | None, transport: str,
         done: int, console: Console):
    trainable = tune.with_parameters(run_trial, reference=sweep.reference, transport=transport)
    if restore:
        tuner = tune.Tuner.restore(str(path), trainable, restart_errored=True)
    else:
        if sweep.search == "optuna":
            from ray.tune.search.optuna import OptunaSearch

            search = OptunaSearch(metric="margin", mode="max", seed=sweep.sampler_seed)
        else:
            from ray.tune.search import BasicVariantGenerator

            # its own cap: Tune's max_concurrent_trials caps only Searchers such as OptunaSearch
            search = BasicVariantGenerator(random_state=sweep.sampler_seed, max_concurrent=parallel or 0)
        from ray.tune.logger import JsonLoggerCallback

        tuner = tune.Tuner(
            trainable, param_space=sweep.space,
            tune_config=tune.TuneConfig(search_alg=search, num_samples=sweep.samples, reuse_actors=True,
                                        max_concurrent_trials=parallel),
            run_config=tune.RunConfig(name=path.name, storage_path=str(path.parent), verbose=0,
                                      callbacks=[_callback(tune), JsonLoggerCallback()]))
    columns = (TextColumn("[bold]trials"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
               TimeRemainingColumn())
    with Progress(*columns, console=console) as progress:
        bar = progress.add_task("trials", total=len(sweep.trials) or sweep.count, completed=done)
        _Display.current = _Display(progress, bar, sweep)
        try:
            return tuner.fit(), _Display.current.ran
        finally:
            _Display.current = None


def _rows(results, sweep: Sweep) -> list[dict[str, Any]]:
    """One row per distinct finished trial (from the parameters it reported): a grid's and a
    random search's in the sweep's order, optuna's in the order Tune made them."""
    order = {t.id: k for k, t in enumerate(sweep.trials)}
    finished = sorted(_finished(results).values(), key=lambda m: (order.get(m["trial"], len(order)), m["trial_id"]))
    return [trial_row(Trial(m["params"]), m, sweep.reference, sweep.swept) for m in finished]


def run_sweep(sweep: Sweep, out: Path, *, address: str | None = None, parallel: int | None = None,
              cpus: int | None = None, console: Console | None = None,
              transport: str = DEFAULT_TRANSPORT) -> SweepResult:
    console = console or Console()
    started = time.perf_counter()
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / "sweep.json").write_text(json.dumps(
            {"name": sweep.name, "search": sweep.search, "reference": sweep.reference, "swept": sweep.swept,
             "config": sweep.source, "trials": [{"id": t.id, "params": t.params} for t in sweep.trials]},
            indent=1), encoding="utf-8")
    except OSError as exc:
        raise SweepError(f"cannot write the sweep's results to {out}: {exc}") from exc
    for name, value in TUNE_ENV.items():
        os.environ.setdefault(name, value)
    tune = _tune()
    path = experiment_path(sweep, out)
    previous = None
    if tune.Tuner.can_restore(path):  # its results so far, read without starting Ray
        with _quiet_tune():
            previous = tune.Tuner.restore(str(path), run_trial).get_results()
    done = len(_finished(previous))
    total = len(sweep.trials) or sweep.count
    console.print(f"sweep {sweep.name}: {total} trials ({sweep.search}), {done} already finished, "
                  f"{total - done} to run -> {out}")
    results, ran = previous, 0
    if not _complete(previous, sweep):
        import ray

        started_ray = _connect(ray, address, cpus)
        try:
            with _quiet_tune():
                results, ran = _fit(tune, sweep, path, previous is not None, parallel, transport, done, console)
        finally:
            if started_ray:
                ray.shutdown()
    failed = {}
    for r in results:
        if r.error is not None:
            trial_id, _ = _name(r.config, ())
            failed[trial_id] = _error(r.error)
    rows = _rows(results, sweep)
    result = SweepResult(out=out, rows=rows, ran=ran, failed=failed,
                         summaries={k: m["summary"] for k, m in _finished(results).items()},
                         interrupted=_missing(results, sweep) > 0)
    if rows:
        result.tables = write_tables(rows, out)
        result.plot = plot_margin(rows, sweep.swept, sweep.reference, out / "margin.png")
    result.seconds = time.perf_counter() - started
    return result
