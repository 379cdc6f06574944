"""The figures of a results folder drawn in a pool of processes, while this one does the rest.

Drawing is most of an analysis' time, and each kind of figure (``figures.KINDS``) is drawn
on its own: :class:`FigurePool` starts a few processes (spawned, or forked from the server that
forked an experiment's workers: trustlab/spawning.py) that import matplotlib and draw a first
text ahead (:func:`trustlab.analysis.figures.warm_up`),
so that a caller can start it while the protocol still runs, and :func:`submit_all` hands
them the kinds, the longest first. This module imports no matplotlib: a process that only
hands the figures out never pays for it.
"""

from __future__ import annotations

import atexit
import multiprocessing
import os
from collections.abc import Mapping, Sequence
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from multiprocessing.context import BaseContext
from pathlib import Path

from domain.records import RunRecord
from trustlab.spawning import Surroundings, end_at_once, sigint_ignored, spawning

#: the kinds of figure (``trustlab.analysis.figures.KINDS``), the longest to draw first (measured on
#: the study's protocol): the order a pool takes them in
LONGEST_FIRST = ("energy", "q", "final_states", "cumulative", "td_error", "td_error_before", "mean_cumulative")
#: most processes of a pool: beyond three, the energy maps alone (a third of the drawing) set the time
MOST_PROCESSES = 3


def submit_all(pool: Executor, runs: Mapping[str, Sequence[RunRecord]], out_dir: str | Path, *,
               scene_png: str | Path | None = None, td_before: bool = True) -> dict[str, Future]:
    """Hand every kind of figure to ``pool``, the longest first; :func:`finished` waits for them."""
    kinds = [k for k in LONGEST_FIRST if td_before or k != "td_error_before"]
    return {kind: pool.submit(_draw, kind, runs, Path(out_dir), scene_png) for kind in kinds}


def finished(drawing: Mapping[str, Future]) -> dict:
    """The paths of :func:`submit_all`'s figures by kind (``render_all``'s answer), once all are drawn."""
    return {kind: future.result() for kind, future in drawing.items()}


def _draw(kind: str, runs: Mapping[str, Sequence[RunRecord]], out_dir: Path, scene_png: str | Path | None):
    from trustlab.analysis.figures import draw

    return draw(kind, runs, out_dir, scene_png)


def _warm_up(surroundings: Surroundings) -> None:
    surroundings.enter()
    from trustlab.analysis.figures import warm_up

    warm_up()
    # a spawned process' end without the teardown of matplotlib and the rest, which the pool's
    # close waits for (a forked one ends so anyway); the pool reads a process' end, not its status
    atexit.register(end_at_once)


def _started() -> int:
    return os.getpid()


class FigurePool:
    """Processes to draw the figures in, started by :meth:`start` (at most once; again is a no-op)
    and stopped on leaving the ``with`` block. Before it is started, :attr:`executor` is None
    (and the caller draws in its own process). ``context``: where the processes come from
    (default: spawned; an experiment's workers' :func:`~trustlab.spawning.warm_context` forks
    them from the server that forked the workers, which has its imports done)."""

    def __init__(self, processes: int | None = None, context: BaseContext | None = None) -> None:
        self.processes = processes or max(1, min(os.cpu_count() or 1, MOST_PROCESSES))
        self.context = context or multiprocessing.get_context("spawn")
        self.executor: ProcessPoolExecutor | None = None

    def start(self) -> None:
        """Start the processes now; each imports matplotlib and draws a first text."""
        if self.executor is not None:
            return
        # Ctrl-C is the caller's to handle, and must not break the pool halfway through a figure
        with sigint_ignored(), spawning():
            self.executor = ProcessPoolExecutor(self.processes, mp_context=self.context, initializer=_warm_up,
                                                initargs=(Surroundings.here(),))
            for _ in range(self.processes):  # a process is started per task submitted, up to the pool's size
                self.executor.submit(_started)

    def close(self) -> None:
        if self.executor is not None:
            self.executor.shutdown(wait=True, cancel_futures=True)
            self.executor = None

    def __enter__(self) -> FigurePool:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
