"""The study's protocol end to end (reduced), in-process and through the CLI over loopback HTTP."""

from __future__ import annotations

import contextlib
import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest
from rich.console import Console
from servers import free_port

from domain.records import load_results
from services.common.scene import category, default_scene
from trustlab.experiment import ExperimentOptions
from trustlab.protocol import run_experiment


def services_on_free_ports() -> tuple[dict[str, int], dict[str, str]]:
    """Free ports for the four services, and the environment that points the CLI at them."""
    ports = {name: free_port() for name in ("memory", "instructors", "screen", "agent")}
    return ports, os.environ | {f"TRUSTLAB_{n.upper()}_URL": f"http://127.0.0.1:{p}" for n, p in ports.items()}


def assert_nothing_listens(ports: dict[str, int]) -> None:
    for port in ports.values():
        with socket.socket() as s:
            assert s.connect_ex(("127.0.0.1", port)) != 0, f"something still listens on {port}"


@pytest.mark.parametrize("seed", [1, 2, 3])
async def test_the_robot_trusts_the_reliable_instructor_across_seeds(seed, tmp_path):
    # under the clean perception a short protocol already separates the instructors; under the
    # study's, as on its robot, 5 runs of 500 steps are needed (bench/bench_study.py checks it)
    opts = ExperimentOptions(runs=3, iterations=150, seed=seed, transport="inprocess", out=tmp_path,
                             perception="clean")
    summary = await run_experiment(opts, Console(quiet=True))
    ins = summary["instructors"]
    assert summary["trusted"] == "reliable", {n: v["avg"] for n, v in ins.items()}
    for other in ("less-reliable", "random"):
        assert ins["reliable"]["avg"] > ins[other]["avg"]
        assert ins["reliable"]["interactions"] < ins[other]["interactions"]
    # the results folder is complete and reads back
    runs = load_results(tmp_path)
    assert {n: len(r) for n, r in runs.items()} == {"reliable": 3, "less-reliable": 3, "random": 3}
    kinds = [category(c) for c in default_scene().cells]
    assert all(r.cell_kinds == kinds for recs in runs.values() for r in recs)
    assert all(v is not None for v in summary["against_study"]["simulated"]["kind_ratios"].values())
    assert json.loads((tmp_path / "summary.json").read_text())["trusted"] == "reliable"
    assert (tmp_path / "report.md").read_text().count("figures/") >= 5
    assert (tmp_path / "scene.png").stat().st_size > 1000
    for name in ("reliable", "less-reliable", "random"):
        lines = (tmp_path / "runs" / name / "run_0.steps.jsonl").read_text().splitlines()
        assert [json.loads(line)["step"] for line in lines] == list(range(1, 151))


def test_cli_starts_the_services_and_stops_them(tmp_path):
    """`trustlab experiment` with nothing answering: it starts the four services, runs, stops them."""
    ports, env = services_on_free_ports()
    out = tmp_path / "out"
    result = subprocess.run(
        [sys.executable, "-m", "trustlab", "experiment", "--runs", "1", "--iterations", "40",
         "--instructors", "reliable,random", "--seed", "5", "--out", str(out)],
        env=env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "starting memory, screen, instructors and agent" in result.stdout
    assert "trusted:" in result.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["instructors"]) == {"reliable", "random"}
    assert summary["instructors"]["reliable"]["interactions"] > 0
    assert_nothing_listens(ports)
    # in-process, the same seed gives the very same records as over loopback HTTP
    inproc = tmp_path / "inproc"
    r = subprocess.run([sys.executable, "-m", "trustlab", "experiment", "--runs", "1", "--iterations", "40",
                        "--instructors", "reliable,random", "--seed", "5", "--out", str(inproc),
                        "--transport", "inprocess"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr

    # and on the services' core modules (no ASGI, no sockets), over two worker processes
    core = tmp_path / "core"
    r = subprocess.run([sys.executable, "-m", "trustlab", "experiment", "--runs", "1", "--iterations", "40",
                        "--instructors", "reliable,random", "--seed", "5", "--out", str(core),
                        "--transport", "core", "--workers", "2"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr

    def records(folder, name="random"):
        steps = (folder / "runs" / name / "run_0.steps.jsonl").read_text().splitlines()
        return [json.loads(line) for line in steps]

    for name in ("reliable", "random"):
        assert len(records(out, name)) == 40
        # each session looks at a fresh monitor of its own, so even the frame numbers agree
        assert records(out, name) == records(inproc, name) == records(core, name)
    assert json.loads((core / "summary.json").read_text())["instructors"] == summary["instructors"]
    # the run files say what each cell shows whatever the transport (the per-kind energy ratios)
    for folder in (out, core):
        run = json.loads((folder / "runs" / "random" / "run_0.json").read_text())
        assert run["cell_kinds"][0] == "stored" and "heavy-noise" in run["cell_kinds"]


def test_cli_refuses_bad_options(tmp_path):
    r = subprocess.run([sys.executable, "-m", "trustlab", "experiment", "--transport", "carrier-pigeon"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode != 0 and "transport" in r.stderr
    blocked = tmp_path / "file"
    blocked.write_text("")
    r = subprocess.run([sys.executable, "-m", "trustlab", "experiment", "--transport", "inprocess",
                        "--out", str(blocked / "sub")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 1 and "cannot write results" in r.stderr


def test_cli_names_a_malformed_service_url(tmp_path):
    env = os.environ | {"TRUSTLAB_MEMORY_URL": "localhost:9000"}
    r = subprocess.run([sys.executable, "-m", "trustlab", "experiment", "--out", str(tmp_path)],
                       env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 1 and "TRUSTLAB_MEMORY_URL='localhost:9000'" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr


def test_analyze_cli_on_the_study_data(tmp_path):
    data = Path(os.environ.get("TRUSTLAB_STUDY_DATA", Path(__file__).parents[3] / "shared" / "icdl2021")) / "Data"
    if not data.is_dir():
        pytest.skip(f"the study's recordings are absent ({data})")
    r = subprocess.run([sys.executable, "-m", "trustlab", "analyze", str(data), "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "trusted: reliable" in r.stdout
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["instructors"]["reliable"]["interactions"] == 982


def test_ctrl_c_stops_cleanly_and_keeps_what_is_done(tmp_path):
    import signal
    import time

    ports, env = services_on_free_ports()
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "trustlab", "experiment", "--runs", "1", "--iterations", "5000",
         "--instructors", "reliable", "--out", str(out)],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    steps_file = out / "runs" / "reliable" / "run_0.steps.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (out / "experiment.json").exists():
        time.sleep(0.2)
    time.sleep(3)  # let it learn for a while
    proc.send_signal(signal.SIGINT)
    output, _ = proc.communicate(timeout=120)
    assert proc.returncode == 130, output
    assert "interrupted" in output and str(out) in output
    steps = [json.loads(line)["step"] for line in steps_file.read_text().splitlines()]
    assert steps and steps == list(range(1, len(steps) + 1))
    import sqlite3

    with contextlib.closing(sqlite3.connect(out / "agent.sqlite")) as db:  # the sessions themselves, cancelled
        assert [row for row in db.execute("SELECT status, steps_done FROM sessions")] == [("cancelled", len(steps))]
    assert_nothing_listens(ports)
