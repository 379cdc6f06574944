"""An in-process experiment split over worker processes (a core each, or a few more where that
shares the runs out evenly: :func:`trustlab.experiment.default_workers`).

Worker w of N runs an in-process system of its own (its agent's database ``agent-w.sqlite``),
posts the experiment with shard [w, N] (the runs at the positions k = w, w + N, ... of the
(instructor, run) order, seeded as in the whole experiment: the same records as one process),
sends snapshots of its shard to the parent over a queue and writes its runs' files as a
one-process experiment does. The parent draws the progress bars, stops every worker on
Ctrl-C or when a run fails (each writes the steps it has first) and reports what failed.
"""

from __future__ import annotations

import asyncio
import json
import multiprocessing
import queue
import time
from dataclasses import dataclass
from multiprocessing.connection import wait
from multiprocessing.process import BaseProcess
from multiprocessing.queues import Queue
from multiprocessing.synchronize import Event
from pathlib import Path

from rich.console import Console

from services.agent.schemas import ExperimentInfo, shard_positions
from trustlab.experiment import ExperimentOptions, RunsProgress, collect, connected, failure, runs_failed
from trustlab.spawning import Surroundings, end_at_once, sigint_ignored, spawning, warm_context

#: seconds the workers have, once told to stop, to write their files before they are terminated
STOP_GRACE = 60.0


@dataclass
class Report:
    """What a worker tells the parent: its shard as last seen, and whether it has ended."""

    worker: int
    info: ExperimentInfo | None = None  #: the shard's sessions, in the (instructor, run) order
    written: int | None = None  #: set once its files are written: the runs that finished
    error: str | None = None  #: the worker itself failed

    @property
    def ended(self) -> bool:
        return self.written is not None or self.error is not None


async def run_in_workers(opts: ExperimentOptions, out: Path, workers: int, console: Console) -> None:
    """Run the experiment in ``workers`` processes; every run's files in ``out``."""
    ctx = warm_context()
    reports, stop = ctx.Queue(), ctx.Event()
    here = Surroundings.here()
    procs = [ctx.Process(target=work, args=(opts, out, w, workers, reports, stop, here), name=f"trustlab-worker-{w}")
             for w in range(workers)]
    with sigint_ignored(), spawning():  # the parent alone answers Ctrl-C, and tells the workers
        for p in procs:
            p.start()
    console.print(f"experiment: {opts.total_runs} runs x {opts.iterations} steps in {workers} worker "
                  f"processes -> {out}")
    watch = Watch(opts, procs, reports, stop)
    with RunsProgress(opts, console) as progress:
        try:
            await watch.until_ended(progress, out)
        finally:  # Ctrl-C (cancelled) included: every worker writes its steps, then ends
            stop.set()
            await watch.until_ended(progress, out, deadline=time.monotonic() + STOP_GRACE)
    reports.close()
    failures = watch.failures()
    if failures:
        raise runs_failed(failures, watch.written(), out)


class Watch:
    """The parent's view of its workers, from their reports."""

    def __init__(self, opts: ExperimentOptions, procs: list[BaseProcess], reports: Queue, stop: Event) -> None:
        self.opts, self.procs, self.reports, self.stop = opts, procs, reports, stop
        self.last: dict[int, Report] = {}  #: by worker
        self.ids: dict[int, str] = {}  #: each worker's experiment, in its own agent

    async def until_ended(self, progress: RunsProgress, out: Path, deadline: float | None = None) -> None:
        """Take the reports until every worker has exited (terminated past the deadline)."""
        while True:
            exited = [p.exitcode is not None for p in self.procs]  # before draining: their last words are in
            self.drain(progress, out)
            progress.refresh()
            if all(exited):
                break
            if any(gone and not self.ended(w) for w, gone in enumerate(exited)):
                self.stop.set()  # a worker died without a word (killed): the others stop too
            if deadline is not None and time.monotonic() > deadline:
                for p in self.procs:
                    p.terminate()
                deadline = None
            await asyncio.to_thread(wait, [p.sentinel for p in self.procs if p.exitcode is None],
                                    self.opts.poll)  # (woken at once by a worker's exit)
        for p in self.procs:
            p.join()

    def drain(self, progress: RunsProgress, out: Path) -> None:
        while True:
            try:
                report: Report = self.reports.get_nowait()
            except queue.Empty:
                return
            if report.info is not None:
                for k, s in zip(shard_positions(self.opts.total_runs, report.worker, len(self.procs)),
                                report.info.sessions, strict=True):
                    progress.show(k, s)
                if report.worker not in self.ids:
                    self.ids[report.worker] = report.info.id
                    if len(self.ids) == len(self.procs):  # every worker has posted its shard
                        self.note(out)
            self.last[report.worker] = report
            if report.error or (report.info is not None and report.info.status == "failed"):
                self.stop.set()  # as in one process: a failed run ends the experiment

    def note(self, out: Path) -> None:
        ids = [self.ids[w] for w in range(len(self.procs))]
        (out / "experiment.json").write_text(json.dumps(
            {"ids": ids, "workers": len(self.procs), **self.opts.request().model_dump()}, indent=2))

    def ended(self, worker: int) -> bool:
        return worker in self.last and self.last[worker].ended

    def failures(self) -> list[str]:
        """The failed runs and why: a failed session's error, or else every run of a failed worker."""
        failed = []
        for w, p in enumerate(self.procs):
            report = self.last.get(w)
            if report is not None and report.written is not None:
                failed += [failure(s) for s in report.info.sessions if s.status == "failed"]
                continue
            why = report.error if report is not None and report.error else f"its process exited with code {p.exitcode}"
            failed += [f"{self.opts.run_label(k)}: worker {w}: {why}"
                       for k in shard_positions(self.opts.total_runs, w, len(self.procs))]
        return failed

    def written(self) -> int:
        return sum(r.written or 0 for r in self.last.values())


def work(opts: ExperimentOptions, out: Path, worker: int, workers: int, reports: Queue, stop: Event,
         surroundings: Surroundings) -> None:
    """A worker process: its shard of the experiment, in a system of its own."""
    import cv2

    surroundings.enter()
    cv2.setNumThreads(1)  # one worker, one core
    try:
        asyncio.run(_work(opts, out, worker, workers, reports, stop))
    except BaseException as exc:  # noqa: BLE001 - told to the parent, which names the runs
        reports.put(Report(worker, error=f"{type(exc).__name__}: {exc}"))
        raise SystemExit(1) from None
    _exit_at_once(reports)


def _exit_at_once(reports: Queue) -> None:
    """End a worker whose runs are written and whose store is closed without the interpreter's
    teardown, which frees its kernels, caches and modules one by one while the parent waits to
    begin its analysis (docs/performance.md, "24-25 December")."""
    reports.close()
    reports.join_thread()  # the last reports into the pipe first
    end_at_once()


async def _work(opts: ExperimentOptions, out: Path, worker: int, workers: int, reports: Queue, stop: Event) -> None:
    parent = multiprocessing.parent_process()
    async with connected(opts, out, Console(quiet=True), db=f"agent-{worker}.sqlite") as (agent, screen):
        info = await agent.create_experiment(opts.request(shard=(worker, workers)))
        while info.status == "running" and not stop.is_set() and parent.is_alive():
            reports.put(Report(worker, info))
            await asyncio.sleep(opts.poll)
            info = await agent.experiment(info.id)
        info = await agent.experiment(info.id)
        if info.status == "running":  # told to stop (Ctrl-C, or a run failed elsewhere)
            info = await agent.cancel_experiment(info.id)
        written = await collect(agent, screen, info, out, scene=worker == 0)
        reports.put(Report(worker, info, written=written))
