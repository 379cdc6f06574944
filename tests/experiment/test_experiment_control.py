"""`trustlab experiment` against services that are already up: Ctrl-C cancels what it posted,
`--detach` posts and returns, `trustlab sessions` and `trustlab cancel` look and act."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import httpx
import pytest
from servers import loopback_system

from services.common.serve import URL_ENV

TRUSTLAB = [sys.executable, "-m", "trustlab"]


@pytest.fixture(scope="module")
def system(tmp_path_factory):
    """The four services on loopback ports, and the environment that points the CLI at them."""
    with loopback_system(db=tmp_path_factory.mktemp("agent") / "agent.sqlite") as urls:
        env = {k: v for k, v in os.environ.items() if not k.startswith("TRUSTLAB_")}
        yield urls, env | {URL_ENV[name]: url for name, url in urls.items()}


def cli(env: dict, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*TRUSTLAB, *args], env=env, capture_output=True, text=True, timeout=300)


def posted(proc: subprocess.Popen, out, deadline: float) -> str:
    """The id of the experiment the running command posted (its results folder names it)."""
    while not (out / "experiment.json").exists():
        assert proc.poll() is None and time.monotonic() < deadline, "the experiment was not posted"
        time.sleep(0.1)
    return json.loads((out / "experiment.json").read_text())["id"]


def test_ctrl_c_cancels_the_posted_experiment_and_writes_its_steps(system, tmp_path):
    urls, env = system
    out = tmp_path / "out"
    proc = subprocess.Popen([*TRUSTLAB, "experiment", "--runs", "1", "--iterations", "5000",
                             "--instructors", "reliable,random", "--out", str(out)],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    agent = httpx.Client(base_url=urls["agent"], timeout=30)
    try:
        deadline = time.monotonic() + 120
        experiment_id = posted(proc, out, deadline)
        while agent.get(f"/experiments/{experiment_id}").json()["steps_done"] < 20:
            assert time.monotonic() < deadline, "the experiment did not step"
            time.sleep(0.1)
        proc.send_signal(signal.SIGINT)
        output, _ = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, output
    assert f"experiment {experiment_id} cancelled in the agent" in output and "interrupted" in output
    info = agent.get(f"/experiments/{experiment_id}").json()
    assert info["status"] == "cancelled" and info["counts"]["cancelled"] == 2, info
    assert agent.get("/healthz").json()["sessions_running"] == 0
    for s in info["sessions"]:  # what the agent kept is what was written
        lines = (out / "runs" / s["instructor"] / "run_0.steps.jsonl").read_text().splitlines()
        assert [json.loads(line) for line in lines] == agent.get(f"/sessions/{s['id']}/steps").json()
    assert info["steps_done"] >= 20


def test_an_experiment_cancelled_from_elsewhere_ends_the_command_with_its_steps_written(system, tmp_path):
    urls, env = system
    out = tmp_path / "out"
    proc = subprocess.Popen([*TRUSTLAB, "experiment", "--runs", "1", "--iterations", "5000", "--instructors", "random",
                             "--out", str(out)], env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 120
        experiment_id = posted(proc, out, deadline)
        cancelled = cli(env, "cancel", experiment_id)
        assert cancelled.returncode == 0, cancelled.stderr
        output, _ = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1 and f"experiment {experiment_id} was cancelled in the agent" in output, output
    steps = httpx.get(f"{urls['agent']}/sessions/{experiment_id}-0-0/steps").json()
    lines = (out / "runs" / "random" / "run_0.steps.jsonl").read_text().splitlines()
    assert [json.loads(line) for line in lines] == steps


def test_detach_posts_and_returns_then_sessions_and_cancel_act_on_it(system):
    urls, env = system
    posted = cli(env, "experiment", "--detach", "--runs", "1", "--iterations", "100000",
                 "--instructors", "reliable,random")
    assert posted.returncode == 0, posted.stdout + posted.stderr
    first = posted.stdout.splitlines()[0]
    assert first.startswith("experiment ") and f"posted to the agent at {urls['agent']}" in first
    experiment_id = first.split()[1]
    assert f"trustlab cancel {experiment_id}" in posted.stdout
    info = httpx.get(f"{urls['agent']}/experiments/{experiment_id}").json()
    assert len(info["sessions"]) == 2 and info["status"] == "running"

    listed = cli(env, "sessions", "--status", "running")
    assert listed.returncode == 0, listed.stderr
    assert {f"{experiment_id}-0-0", f"{experiment_id}-1-0"} <= {line.split()[0] for line in listed.stdout.splitlines()}

    one = cli(env, "cancel", f"{experiment_id}-1-0")
    assert one.returncode == 0 and f"session {experiment_id}-1-0: cancelled after" in one.stdout, one.stderr
    whole = cli(env, "cancel", experiment_id)
    assert whole.returncode == 0 and f"experiment {experiment_id}: cancelled (2 cancelled" in whole.stdout, whole.stderr
    cancelled = cli(env, "sessions", "--status", "cancelled").stdout
    assert f"{experiment_id}-0-0" in cancelled and f"{experiment_id}-1-0" in cancelled
    assert experiment_id not in cli(env, "sessions", "--status", "running").stdout

    unknown = cli(env, "cancel", "no-such-id")
    assert unknown.returncode == 1 and "no session or experiment 'no-such-id'" in unknown.stderr
    assert cli(env, "sessions", "--status", "stuck").returncode == 2


def test_detach_and_the_control_commands_need_a_running_agent(tmp_path):
    from servers import free_port

    env = {k: v for k, v in os.environ.items() if not k.startswith("TRUSTLAB_")}
    env |= {URL_ENV[name]: f"http://127.0.0.1:{free_port()}" for name in URL_ENV}
    for args in (("experiment", "--detach"), ("sessions",), ("cancel", "abc")):
        r = cli(env, *args)
        assert r.returncode == 1 and env[URL_ENV["agent"]] in r.stderr, (args, r.stderr)
        assert "Traceback" not in r.stderr
