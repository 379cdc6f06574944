"""`trustlab experiment --workers N`: the in-process experiment split over N processes gives
the very records of one process; progress, refusals, Ctrl-C and a failing worker."""

from __future__ import annotations

import asyncio
import contextlib
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rich.console import Console

from trustlab.experiment import ExperimentError, ExperimentOptions, default_workers
from trustlab.protocol import run_experiment

PROTOCOL = {"runs": 2, "iterations": 40, "seed": 9, "transport": "inprocess"}  # 3 instructors x 2 runs


def cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "trustlab", "experiment", "--transport", "inprocess", *args]


def descendants(pid: int) -> set[int]:
    """The processes ``pid`` started, and those they started, ... (from /proc): the workers are
    forked from a server the command started, where they can be."""
    parents = {}
    for entry in Path("/proc").iterdir():
        try:
            status = (entry / "status").read_text() if entry.name.isdigit() else ""
        except OSError:
            continue
        if status:
            parents[int(entry.name)] = int(status.split("\nPPid:\t", 1)[1].split("\n", 1)[0])
    found, grown = set(), True
    while grown:
        more = {p for p, parent in parents.items() if (parent == pid or parent in found) and p not in found}
        found |= more
        grown = bool(more)
    return found


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except OSError:
        return False
    return state != "Z"


def assert_gone(pids: set[int], timeout: float = 10) -> None:
    deadline = time.monotonic() + timeout
    while any(alive(p) for p in pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not [p for p in pids if alive(p)], "worker processes outlived the experiment"


#: a run no worker finishes before the test interrupts it, however long the other takes to start
LONG = 200_000


def holding(pid: int, name: str) -> bool:
    """Whether process ``pid`` has a file of this name open."""
    with contextlib.suppress(OSError):
        return any(os.readlink(fd).endswith("/" + name) for fd in Path(f"/proc/{pid}/fd").iterdir())
    return False


def wait_for(path: Path, proc: subprocess.Popen, timeout: float = 180) -> None:
    deadline = time.monotonic() + timeout
    while not path.exists():
        assert proc.poll() is None, proc.communicate()[0]
        assert time.monotonic() < deadline, f"no {path} after {timeout} s"
        time.sleep(0.2)


def steps_of(path: Path) -> list[int]:
    return [json.loads(line)["step"] for line in path.read_text().splitlines()]


async def test_two_workers_give_the_records_of_one_process(tmp_path):
    one, two = tmp_path / "one", tmp_path / "two"
    await run_experiment(ExperimentOptions(**PROTOCOL, out=one, workers=1), Console(quiet=True))
    shown = io.StringIO()
    await run_experiment(ExperimentOptions(**PROTOCOL, out=two, workers=2), Console(file=shown, width=150))
    files = sorted(p.relative_to(one) for p in one.glob("runs/*/*.steps.jsonl"))
    assert len(files) == 6 and files == sorted(p.relative_to(two) for p in two.glob("runs/*/*.steps.jsonl"))
    for f in files:
        assert (two / f).read_bytes() == (one / f).read_bytes(), f
        assert steps_of(two / f) == list(range(1, 41))
    assert sorted(p.name for p in two.glob("runs/*/*.json")) == sorted(p.name for p in one.glob("runs/*/*.json"))
    s1, s2 = (json.loads((d / "summary.json").read_text()) for d in (one, two))
    assert s2["trusted"] == s1["trusted"] and s2["instructors"] == s1["instructors"]
    assert (two / "report.md").exists() and (two / "scene.png").read_bytes() == (one / "scene.png").read_bytes()
    assert {p.name for p in two.glob("agent-*.sqlite")} == {"agent-0.sqlite", "agent-1.sqlite"}
    assert len(json.loads((two / "experiment.json").read_text())["ids"]) == 2
    # the parent's progress bars, fed by the workers, reach the end: every run and all of them
    text = shown.getvalue()
    assert "in 2 worker processes" in text
    assert "240/240" in text and text.count("40/40") == 6, text


def test_workers_are_for_the_inprocess_transport_only(tmp_path):
    r = subprocess.run([sys.executable, "-m", "trustlab", "experiment", "--workers", "2", "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stdout + r.stderr
    assert "--workers is for --transport inprocess" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "experiment.json").exists()
    r = subprocess.run(cli("--workers", "0"), capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--workers" in r.stderr
    with pytest.raises(ExperimentError, match="--workers is for --transport inprocess"):
        ExperimentOptions(workers=3).processes()
    with pytest.raises(ExperimentError, match="--workers is for the simulated robot"):
        ExperimentOptions(transport="inprocess", robot="tcp://127.0.0.1:9559", workers=2).processes()
    assert ExperimentOptions(transport="inprocess", robot="tcp://127.0.0.1:9559", workers=None).processes() == 1
    # the default: as many as useful, never more processes than runs
    assert ExperimentOptions(workers=None).processes() == 1
    assert ExperimentOptions(transport="inprocess", workers=None).processes() == default_workers(15)
    assert ExperimentOptions(transport="inprocess", workers=8, runs=1, instructors=("reliable",)).processes() == 1
    # the core runs in this process too, with the simulated robot only
    assert ExperimentOptions(transport="core", workers=None).processes() == default_workers(15)
    with pytest.raises(ExperimentError, match="core runs the simulated robot only"):
        ExperimentOptions(transport="core", robot="tcp://127.0.0.1:9559").processes()
    with pytest.raises(ExperimentError, match="transport must be one of http, inprocess, core"):
        ExperimentOptions(transport="carrier-pigeon").processes()


def test_the_default_workers_share_the_runs_out_evenly_where_they_start_warm():
    assert default_workers(15, cores=2, warm=True) == 3  # 5 runs each, not 8 and 7
    assert default_workers(15, cores=4, warm=True) == 5
    assert default_workers(15, cores=8, warm=True) == 15
    assert default_workers(15, cores=16, warm=True) == 16  # then as many as there are runs (processes())
    assert default_workers(7, cores=2, warm=True) == 2  # no even share within two a core: a core each
    assert default_workers(6, cores=2, warm=True) == default_workers(6, cores=2, warm=False) == 2
    assert default_workers(15, cores=2, warm=False) == 2  # spawned workers cost a second each: a core each
    assert default_workers(15, cores=1, warm=True) == 1


def test_ctrl_c_stops_every_worker_and_keeps_their_steps(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.Popen(cli("--workers", "2", "--runs", "1", "--iterations", str(LONG),
                                "--instructors", "reliable,random", "--out", str(out)),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    wait_for(out / "experiment.json", proc)  # both workers have posted their shard
    time.sleep(3)  # let them learn for a while
    workers = descendants(proc.pid)
    assert len(workers) >= 2
    proc.send_signal(signal.SIGINT)  # to the parent alone: it tells the workers
    output, _ = proc.communicate(timeout=120)
    assert proc.returncode == 130, output
    assert "interrupted" in output and str(out) in output
    for name in ("reliable", "random"):
        steps = steps_of(out / "runs" / name / "run_0.steps.jsonl")
        assert steps and steps == list(range(1, len(steps) + 1)) and len(steps) < LONG
    assert (out / "agent-0.sqlite").exists() and (out / "agent-1.sqlite").exists()  # resumable
    assert not (out / "summary.json").exists()
    assert_gone(workers)


def test_a_failing_worker_is_named_with_its_runs(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.Popen(cli("--workers", "2", "--runs", "1", "--iterations", str(LONG),
                                "--instructors", "reliable,random", "--out", str(out)),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    wait_for(out / "experiment.json", proc)
    time.sleep(1)
    workers = descendants(proc.pid)
    victim = [p for p in workers if holding(p, "agent-0.sqlite")]  # worker 0: its shard is the reliable run
    assert len(victim) == 1
    os.kill(victim[0], signal.SIGKILL)
    output, _ = proc.communicate(timeout=120)
    assert proc.returncode == 1, output
    assert "1 run(s) failed" in output
    assert "reliable run 1: worker 0: its process exited with code -9" in output
    # the other worker stopped too (a failed run ends the experiment), its steps written
    steps = steps_of(out / "runs" / "random" / "run_0.steps.jsonl")
    assert steps == list(range(1, len(steps) + 1)) and len(steps) < LONG
    assert_gone(workers)


def test_a_failed_run_in_a_worker_is_reported_with_its_error(tmp_path):
    opts = ExperimentOptions(runs=1, iterations=30, instructors=("reliable", "mixed"), transport="inprocess",
                             instructor_params={"reliability": 5}, workers=2, out=tmp_path)
    with pytest.raises(ExperimentError) as failed:
        asyncio.run(run_experiment(opts, Console(quiet=True)))
    # the first failure stops the other worker, which may stop before its own run fails
    head, *runs = str(failed.value).splitlines()
    assert head.startswith(f"{len(runs)} run(s) failed") and runs, head
    why = {"reliable run 1": "instructor 'reliable' takes no parameter 'reliability'",
           "mixed run 1": "reliability must be within [0, 1]"}
    for line in runs:
        name, error = line.strip().split(": ", 1)
        assert error.startswith("ServiceError: instructors answered 422") and why[name] in error, line
    for name in ("reliable", "mixed"):
        assert (tmp_path / "runs" / name / "run_0.steps.jsonl").exists()
