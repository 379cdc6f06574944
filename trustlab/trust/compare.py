"""`trustlab trust compare`: every trust model on every scenario (paired seeds, on the core), in
worker processes here or as tasks of an existing Ray cluster, with progress; then the offline
track over the studies' recordings; then ``summary.json``, ``metrics.json``, ``report.md`` and the
figures (``trustlab.trust.report``)."""

from __future__ import annotations

import json
import multiprocessing
import os
import time
from collections import defaultdict
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from domain.errors import Invalid, Unavailable
from domain.trust import MODELS, parse_spec
from trustlab.spawning import spawning
from trustlab.trust.live import ORACLE, LiveJob, run_live
from trustlab.trust.metrics import WINDOW, live_metrics, true_rates
from trustlab.trust.offline import DATASETS, SHARED, feed, load_dataset, offline_metrics
from trustlab.trust.scenarios import DEFAULT_SCENARIOS, Scenario, load_scenario

DEFAULT_MODELS = tuple(MODELS)


class CompareError(Unavailable):
    """The comparison could not run (Ray unreachable, an unwritable folder, a run that failed)."""


@dataclass
class CompareOptions:
    scenarios: tuple[str, ...] = DEFAULT_SCENARIOS
    models: tuple[str, ...] = DEFAULT_MODELS
    runs: int = 10
    iterations: int = 500
    seed: int = 1
    out: Path = Path("results/trust")
    address: str | None = None
    workers: int | None = None  #: local processes (default: the machine's cores)
    window: int = WINDOW
    shared: Path = SHARED  #: where the studies' recordings are (``icdl2021/Data``, ``tcds2022/Data``)
    offline: bool = True
    specs: dict[str, tuple[str, dict[str, Any]]] = field(default_factory=dict)

    def check(self) -> list[Scenario]:
        if self.runs < 1 or self.iterations < 2:
            raise Invalid("--runs must be at least 1 and --iterations at least 2")
        if not self.models:
            raise Invalid("--models names no model")
        self.specs = {spec: parse_spec(spec) for spec in self.models}  # Invalid naming a bad model or parameter
        scenarios = [load_scenario(s) for s in self.scenarios]
        names = [s.name for s in scenarios]
        if len(set(names)) < len(names):
            raise Invalid(f"--scenarios names a scenario twice: {', '.join(names)}")
        return scenarios


def jobs(opts: CompareOptions, scenarios: list[Scenario]) -> list[LiveJob]:
    out = []
    for si, scenario in enumerate(scenarios):
        entries, schedule = tuple(scenario.entries(opts.iterations)), tuple(scenario.schedule(opts.iterations))
        for spec in (*opts.models, ORACLE):
            name, params = opts.specs.get(spec, (ORACLE, {}))
            for run in range(opts.runs):
                out.append(LiveJob(scenario.name, si, spec, name, params, run, opts.seed, opts.iterations,
                                   entries, schedule))
    return out


def _local(job_list: list[LiveJob], workers: int) -> Iterator[dict[str, Any]]:
    if workers <= 1:
        yield from map(run_live, job_list)
        return
    ctx = multiprocessing.get_context("spawn")
    with spawning():  # (a Pool starts its processes as it is made)
        pool = ctx.Pool(workers)
    with pool:
        yield from pool.imap_unordered(run_live, job_list, chunksize=1)


def _ray(job_list: list[LiveJob], address: str) -> Iterator[dict[str, Any]]:
    try:
        import ray
    except ImportError as exc:
        raise CompareError("--address runs on Ray: pip install 'trustlab[sweep]'") from exc
    from trustlab.sweep.runner import _check_reachable

    try:
        _check_reachable(address)
    except Unavailable as exc:
        raise CompareError(exc.message) from None
    started = not ray.is_initialized()
    if started:
        root = str(Path(__file__).resolve().parents[2])
        try:
            ray.init(address=address, log_to_driver=False, logging_level="warning",
                     runtime_env={"env_vars": {"PYTHONPATH": root}})
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise CompareError(f"cannot join the Ray cluster at {address}: {exc}") from exc
    try:
        task = ray.remote(num_cpus=1)(run_live)
        pending = [task.remote(job) for job in job_list]
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            yield ray.get(done[0])
    finally:
        if started:
            ray.shutdown()


def run_compare(opts: CompareOptions, console: Console | None = None) -> dict[str, Any]:
    """Run the comparison and write its results in ``opts.out``; returns the summary."""
    from trustlab.trust.report import write_results

    console = console or Console()
    scenarios = opts.check()
    try:
        opts.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CompareError(f"cannot write the comparison to {opts.out}: {exc}") from exc
    job_list = jobs(opts, scenarios)
    workers = opts.workers or min(os.cpu_count() or 1, len(job_list))
    where = f"the Ray cluster at {opts.address}" if opts.address else f"{workers} worker process(es)"
    console.print(f"trust compare: {len(opts.models)} models x {len(scenarios)} scenarios x {opts.runs} runs x "
                  f"{opts.iterations} steps (and the oracle's runs: {len(job_list)} runs) on {where} -> {opts.out}")
    started = time.perf_counter()
    traces: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    columns = (TextColumn("[bold]live runs"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[rate]}"),
               TimeElapsedColumn(), TimeRemainingColumn())
    stream = _ray(job_list, opts.address) if opts.address else _local(job_list, workers)
    with Progress(*columns, console=console) as progress:
        bar = progress.add_task("live", total=len(job_list), rate="")
        steps = 0
        for trace in stream:
            traces[(trace["scenario"], trace["model"])].append(trace)
            steps += opts.iterations
            progress.update(bar, advance=1,
                            rate=f"{steps / max(time.perf_counter() - started, 1e-9):,.0f} steps/s")
    live_seconds = time.perf_counter() - started
    live = {}
    for scenario in scenarios:
        phases = _phases(scenario, opts.iterations)
        everyone = [t for spec in (*opts.models, ORACLE) for t in traces[(scenario.name, spec)]]
        rates = true_rates(everyone, len(scenario.labels), phases)
        oracle = sorted(traces[(scenario.name, ORACLE)], key=lambda t: t["run"])
        live[scenario.name] = {
            "scenario": scenario, "phases": phases, "rates": rates, "oracle": oracle,
            "traces": {spec: sorted(traces[(scenario.name, spec)], key=lambda t: t["run"]) for spec in opts.models},
            "metrics": {spec: live_metrics(sorted(traces[(scenario.name, spec)], key=lambda t: t["run"]), oracle,
                                           lambda s, sc=scenario: sc.best_at(s, opts.iterations),
                                           scenario.switch_at(opts.iterations), opts.iterations, rates, phases,
                                           window=opts.window, seed=opts.seed)
                        for spec in opts.models},
        }
    offline, skipped = {}, {}
    if opts.offline:
        for di, dataset in enumerate(DATASETS):
            data = load_dataset(dataset, opts.shared)
            if data is None:
                skipped[dataset] = f"{opts.shared / DATASETS[dataset]} is absent"
                console.print(f"[yellow]offline {dataset}: skipped, {skipped[dataset]}[/yellow]")
                continue
            runs = {spec: [feed(*opts.specs[spec], data, opts.seed, di, r) for r in range(opts.runs)]
                    for spec in opts.models}
            offline[dataset] = {"labels": list(data), "runs": runs,
                                "metrics": {spec: offline_metrics(runs[spec], 0, window=opts.window, seed=opts.seed)
                                            for spec in opts.models}}
    seconds = time.perf_counter() - started
    summary = write_results(opts, live, offline, skipped, {"live_seconds": live_seconds, "seconds": seconds,
                                                           "live_steps": len(job_list) * opts.iterations,
                                                           "workers": None if opts.address else workers})
    console.print(f"done in {seconds:.1f} s ({len(job_list) * opts.iterations / live_seconds:,.0f} live steps/s): "
                  f"{opts.out / 'report.md'}")
    return summary


def _phases(scenario: Scenario, iterations: int) -> list[tuple[int, int]]:
    """Step ranges [lo, hi) of constant best instructor (for the true rates)."""
    at = scenario.switch_at(iterations)
    return [(0, iterations + 1)] if at is None else [(0, at), (at, iterations + 1)]


def write_summary(path: Path, summary: dict[str, Any]) -> None:
    path.write_text(json.dumps(summary, indent=1), encoding="utf-8")
