"""The figures drawn by a pool of processes: the same files as drawn in one process, and the
analysis beside them unchanged; the pool's errors reach its caller, and it ends with its caller."""

from __future__ import annotations

import json
import os
import sys
import time
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import pytest
from probes import run_python

from trustlab.analysis import drawing, figures
from trustlab.analysis.folder import analyze
from trustlab.spawning import warm_children


def _files(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_the_pool_draws_every_figure_as_one_process_does(results_dir, tmp_path):
    results = results_dir
    here = analyze(results, tmp_path / "here", seed=1)
    with drawing.FigurePool(processes=2) as pool:
        pool.start()
        pooled = analyze(results, tmp_path / "pool", seed=1, pool=pool.executor)
    assert pooled == here
    drawn, expected = _files(tmp_path / "pool"), _files(tmp_path / "here")
    assert sorted(drawn) == sorted(expected) and any(name.startswith("figures/") for name in drawn)
    assert [name for name in expected if drawn[name] != expected[name]] == []


def test_the_pool_knows_every_kind_of_figure():
    assert sorted(drawing.LONGEST_FIRST) == sorted(figures.KINDS)


def test_a_pool_not_started_draws_nothing_and_closes():
    with drawing.FigurePool() as pool:
        assert pool.executor is None
    assert pool.executor is None


def test_handing_the_figures_out_imports_no_matplotlib():
    """The process that runs the protocol and makes the summary never pays matplotlib's import."""
    probe = ("import json, sys; import trustlab.protocol, trustlab.analysis.drawing, trustlab.analysis.report; "
             "print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in ('matplotlib', 'scipy'))))")
    assert [m for m in json.loads(run_python(probe)) if m.startswith("matplotlib") or m.startswith("scipy.stats")] == []


class _OnTeardown:
    """Writes its file when the interpreter's teardown frees it (its write bound beforehand: the
    teardown clears the modules' names first)."""

    def __init__(self, path: str) -> None:
        self._write = Path(path).write_text

    def __del__(self) -> None:
        self._write("torn down")


_KEPT: list[_OnTeardown] = []


def _keep_till_teardown(path: str) -> int:
    _KEPT.append(_OnTeardown(path))
    return os.getpid()


def test_the_pools_processes_end_without_the_interpreters_teardown(tmp_path):
    """What the pool's close waits for is a process' end: a spawned one skips the teardown of all it
    imported (a forked one does anyway)."""
    mark = tmp_path / "torn-down"
    with drawing.FigurePool(processes=1) as pool:
        pool.start()
        assert pool.executor.submit(_keep_till_teardown, str(mark)).result() != os.getpid()
    assert not mark.exists()


def _drawers_view() -> tuple[int, bool]:
    return os.getppid(), "matplotlib" in sys.modules


def _fails() -> None:
    raise ValueError("no such figure")


def _unsendable() -> object:
    return lambda: None  # (a lambda cannot be pickled)


@pytest.mark.skipif(not warm_children(), reason="drawers are forked where the platform forks")
def test_the_drawers_are_forked_from_the_figures_process_with_matplotlib_imported():
    with drawing.FigurePool(processes=2) as pool:
        pool.start()
        views = {pool.executor.submit(_drawers_view).result(timeout=120) for _ in range(4)}
    (parent, imported), = views  # one parent for both drawers: the figures' process, not this one
    assert parent != os.getpid() and imported


def test_a_calls_error_or_unsendable_answer_reaches_its_caller_and_the_pool_keeps_drawing(tmp_path):
    with drawing.FigurePool(processes=1) as pool:
        pool.start()
        with pytest.raises(ValueError, match="no such figure"):
            pool.executor.submit(_fails).result(timeout=120)
        with pytest.raises(Exception, match="pickle"):  # (the drawer's or the figures' process' refusal)
            pool.executor.submit(_unsendable).result(timeout=120)
        with pytest.raises(Exception, match="pickle"):
            pool.executor.submit(lambda: None)  # (a call that cannot be sent fails as it is submitted)
        assert pool.executor.submit(os.getpid).result(timeout=120) != os.getpid()
        executor = pool.executor
    with pytest.raises(RuntimeError, match="shut down"):
        executor.submit(os.getpid)


def test_a_drawer_that_dies_fails_its_call_and_every_later_one_without_a_hang(capfd):
    with drawing.FigurePool(processes=1) as pool:
        pool.start()
        with pytest.raises(BrokenProcessPool):
            pool.executor.submit(os._exit, 1).result(timeout=120)
        with pytest.raises(BrokenProcessPool):
            pool.executor.submit(os.getpid).result(timeout=120)
    assert "Traceback" not in capfd.readouterr().err  # the figures' process answered, and ended as told


def _ended(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return True
    return state in ("Z", "X")


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads processes from /proc")
def test_the_figures_process_and_its_drawers_end_when_their_caller_dies():
    """A command killed while its figures' process waits leaves nothing behind."""
    probe = ("import os, sys; from trustlab.analysis.drawing import FigurePool; pool = FigurePool(processes=2); "
             "pool.start(); print(pool.executor.submit(os.getppid).result(timeout=120), "
             "pool.executor.submit(os.getpid).result(timeout=120), flush=True); os._exit(0)")
    server, drawer = map(int, run_python(probe).split())
    deadline = time.monotonic() + 60
    while not (_ended(server) and _ended(drawer)) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _ended(server) and _ended(drawer)
