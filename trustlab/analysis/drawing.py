"""The figures of a results folder drawn in a pool of processes, while this one does the rest.

Drawing is most of an analysis' time, and each kind of figure (``figures.KINDS``) is drawn
on its own: :class:`FigurePool` spawns one process that imports matplotlib and draws a first
text (:func:`trustlab.analysis.figures.warm_up`), then forks its drawers from itself (where the
platform forks: elsewhere they are spawned, and import it each), so that matplotlib is imported
once, by a process a caller can start as its own work begins, on a core that is idle then.
:func:`submit_all` hands the drawers the kinds, the longest first, through that process
(:class:`FigureServer`, an ``Executor``). This module imports no matplotlib: a process that
only hands the figures out never pays for it.
"""

from __future__ import annotations

import atexit
import contextlib
import functools
import itertools
import multiprocessing
import os
import pickle
import threading
from collections.abc import Mapping, Sequence
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from multiprocessing.connection import Connection
from pathlib import Path

from domain.records import RunRecord
from trustlab.spawning import Surroundings, end_at_once, sigint_ignored, spawning, warm_children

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
    (and the caller draws in its own process)."""

    def __init__(self, processes: int | None = None) -> None:
        self.processes = processes or max(1, min(os.cpu_count() or 1, MOST_PROCESSES))
        self.executor: FigureServer | None = None

    def start(self) -> None:
        """Start the figures' process now; it imports matplotlib and starts its drawers."""
        if self.executor is None:
            self.executor = FigureServer(self.processes)

    def close(self) -> None:
        if self.executor is not None:
            self.executor.shutdown(wait=True, cancel_futures=True)
            self.executor = None

    def __enter__(self) -> FigurePool:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class FigureServer(Executor):
    """The caller's end of the figures' process: each call submitted is run by one of its drawers,
    its answer (or its exception) that call's future's."""

    def __init__(self, processes: int) -> None:
        spawn = multiprocessing.get_context("spawn")
        self._conn, theirs = spawn.Pipe()
        # Ctrl-C is the caller's to handle, and must not break the pool halfway through a figure
        with sigint_ignored(), spawning():
            self._process = spawn.Process(target=_serve, args=(theirs, processes, Surroundings.here()),
                                          name="trustlab-figures")
            self._process.start()
        theirs.close()
        self._futures: dict[int, Future] = {}
        self._ids = itertools.count()
        self._lock = threading.Lock()
        self._closed = False
        self._reader = threading.Thread(target=self._read, name="trustlab-figures-answers", daemon=True)
        self._reader.start()

    def submit(self, fn, /, *args, **kwargs) -> Future:
        future: Future = Future()
        with self._lock:
            if self._closed:
                raise RuntimeError("cannot draw after the figures' process was shut down")
            call_id = next(self._ids)
            self._futures[call_id] = future
            try:
                self._conn.send((call_id, fn, args, kwargs))
            except OSError:  # the process has gone: the reader fails the futures it leaves
                pass
            except Exception:  # a call that cannot be sent (pickled): the caller's own error
                del self._futures[call_id]
                raise
        return future

    def _read(self) -> None:
        while True:
            try:
                call_id, ok, value = self._conn.recv()
            except (EOFError, OSError):
                break
            with self._lock:
                future = self._futures.pop(call_id)
            if not future.set_running_or_notify_cancel():
                continue  # (cancelled by a shutdown)
            if ok:
                future.set_result(value)
            else:
                future.set_exception(value)
        with self._lock:
            left, self._futures = list(self._futures.values()), {}
        self._process.join(timeout=5)  # (its exit code, for the message)
        ended = BrokenProcessPool(f"the figures' process ended (exit code {self._process.exitcode}) "
                                  "before it drew every figure")
        for future in left:
            if future.set_running_or_notify_cancel():
                future.set_exception(ended)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """The process told to end (after the figures it is drawing; those not begun are not drawn
        if ``cancel_futures``)."""
        with self._lock:
            if not self._closed:
                self._closed = True
                with contextlib.suppress(OSError):
                    self._conn.send(("end", cancel_futures))
            if cancel_futures:
                for future in self._futures.values():
                    future.cancel()
        if wait:
            self._process.join()
            self._reader.join()
            self._conn.close()


def _serve(conn: Connection, processes: int, surroundings: Surroundings) -> None:
    """The figures' process: matplotlib imported, its drawers started from it, then the calls it
    is sent run by them until it is told to end or its caller has gone."""
    _warm_up(surroundings)
    forks = warm_children()  # (where there is a forkserver, this process can fork too)
    drawers = ProcessPoolExecutor(processes, mp_context=multiprocessing.get_context("fork" if forks else "spawn"),
                                  initializer=None if forks else _warm_up, initargs=() if forks else (surroundings,))
    for _ in range(processes):  # forked now, while nothing else runs here (a pool forks its processes at once)
        drawers.submit(_started)
    sending = threading.Lock()

    def answer(call_id: int, future: Future) -> None:
        if future.cancelled():
            return
        error = future.exception()
        with sending, contextlib.suppress(OSError):
            try:
                conn.send((call_id, error is None, future.result() if error is None else error))
            except (pickle.PicklingError, TypeError, AttributeError) as exc:  # an answer that cannot be sent
                conn.send((call_id, False, RuntimeError(f"a figure's answer could not be sent back: {exc!r}")))

    cancel = True
    while True:
        try:
            message = conn.recv()
        except (EOFError, OSError):  # the caller has gone
            break
        if message[0] == "end":
            cancel = message[1]
            break
        call_id, fn, args, kwargs = message
        try:
            drawing = drawers.submit(fn, *args, **kwargs)
        except BrokenProcessPool as exc:  # a drawer died: every call from then on is answered so
            drawing = Future()
            drawing.set_exception(exc)
        drawing.add_done_callback(functools.partial(answer, call_id))
    drawers.shutdown(wait=True, cancel_futures=cancel)
    conn.close()
    end_at_once()
