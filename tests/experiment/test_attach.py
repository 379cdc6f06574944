"""`trustlab attach ID`: an experiment posted with `--detach`, followed from another command, gives
the results folder of a foreground run; an unknown id is refused naming it; Ctrl-C detaches and
leaves the experiment running."""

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
SMALL = ("--runs", "1", "--iterations", "30", "--seed", "7", "--instructors", "reliable,random")


@pytest.fixture(scope="module")
def system(tmp_path_factory):
    """The four services on loopback ports, the agent stepping one session at a time (so that an
    experiment can be held queued behind another), and the environment that points the CLI at them."""
    with loopback_system(db=tmp_path_factory.mktemp("agent") / "agent.sqlite", max_concurrent=1) as urls:
        env = {k: v for k, v in os.environ.items() if not k.startswith("TRUSTLAB_")}
        yield urls, env | {URL_ENV[name]: url for name, url in urls.items()}


def cli(env: dict, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([*TRUSTLAB, *args], env=env, capture_output=True, text=True, timeout=300)


def detach(env: dict, *args: str) -> str:
    posted = cli(env, "experiment", "--detach", *args)
    assert posted.returncode == 0, posted.stdout + posted.stderr
    experiment_id = posted.stdout.split()[1]
    assert f"trustlab attach {experiment_id}" in posted.stdout
    return experiment_id


def attaching(env: dict, experiment_id: str, out) -> subprocess.Popen:
    """`trustlab attach` started, once it has found the experiment (it prints so)."""
    proc = subprocess.Popen([*TRUSTLAB, "attach", experiment_id, "--out", str(out)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + 120
    while not (out / "experiment.json").exists():
        assert proc.poll() is None and time.monotonic() < deadline, proc.communicate()[0]
        time.sleep(0.1)
    return proc


def summary(out) -> dict:
    s = json.loads((out / "summary.json").read_text())
    del s["source"]  # (it names the folder)
    return s


def test_attached_while_queued_and_running_it_writes_a_foreground_runs_results(system, tmp_path):
    urls, env = system
    agent = httpx.Client(base_url=urls["agent"], timeout=30)
    blocker = detach(env, "--runs", "1", "--iterations", "100000", "--instructors", "random")
    experiment_id = detach(env, *SMALL)  # queued behind the blocker: the agent steps one session at a time
    attached = tmp_path / "attached"
    proc = attaching(env, experiment_id, attached)
    try:
        assert agent.get(f"/experiments/{experiment_id}").json()["steps_done"] < 60
        assert cli(env, "cancel", blocker).returncode == 0
        output, _ = proc.communicate(timeout=300)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, output
    assert f"attached to experiment {experiment_id}" in output and "trusted:" in output
    info = agent.get(f"/experiments/{experiment_id}").json()
    assert info["status"] == "done"
    for s in info["sessions"]:  # every step of every run, as the agent has them, and each run's record
        lines = (attached / "runs" / s["instructor"] / "run_0.steps.jsonl").read_text().splitlines()
        assert [json.loads(line) for line in lines] == agent.get(f"/sessions/{s['id']}/steps").json()
        assert len(lines) == 30 and (attached / "runs" / s["instructor"] / "run_0.json").is_file()
    assert (attached / "report.md").is_file() and list((attached / "figures").glob("*.png"))

    foreground = tmp_path / "foreground"
    ran = cli(env, "experiment", *SMALL, "--out", str(foreground))
    assert ran.returncode == 0, ran.stdout + ran.stderr
    assert summary(attached) == summary(foreground)
    assert sorted(p.name for p in (attached / "figures").iterdir()) == \
        sorted(p.name for p in (foreground / "figures").iterdir())

    again = tmp_path / "again"  # an experiment that ended: written at once
    rewritten = cli(env, "attach", experiment_id, "--out", str(again))
    assert rewritten.returncode == 0, rewritten.stdout + rewritten.stderr
    assert summary(again) == summary(foreground)


def test_attach_to_an_unknown_id_is_refused_naming_it(system, tmp_path):
    _, env = system
    r = cli(env, "attach", "no-such-experiment", "--out", str(tmp_path / "out"))
    assert r.returncode != 0 and "no experiment 'no-such-experiment'" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "out" / "summary.json").exists()


def test_ctrl_c_detaches_and_the_experiment_goes_on(system, tmp_path):
    urls, env = system
    agent = httpx.Client(base_url=urls["agent"], timeout=30)
    experiment_id = detach(env, "--runs", "1", "--iterations", "100000", "--instructors", "random")
    try:
        proc = attaching(env, experiment_id, tmp_path / "out")
        try:
            time.sleep(1)
            proc.send_signal(signal.SIGINT)
            output, _ = proc.communicate(timeout=120)
        finally:
            if proc.poll() is None:
                proc.kill()
        assert proc.returncode == 130, output
        assert f"trustlab attach {experiment_id}" in output and f"trustlab cancel {experiment_id}" in output, output
        before = agent.get(f"/experiments/{experiment_id}").json()
        assert before["status"] == "running", before
        deadline = time.monotonic() + 60
        while agent.get(f"/experiments/{experiment_id}").json()["steps_done"] <= before["steps_done"]:
            assert time.monotonic() < deadline, "the experiment stopped stepping once detached"
            time.sleep(0.2)
        assert not (tmp_path / "out" / "summary.json").exists()
    finally:
        assert cli(env, "cancel", experiment_id).returncode == 0


@pytest.fixture(scope="module")
def processes(tmp_path_factory):
    """The four services as processes of their own, so that the agent can be SIGKILLed and restarted."""
    from faults.processes import System

    system = System(tmp_path_factory.mktemp("processes"), retry_for=60.0)
    try:
        yield system.start()
    finally:
        system.stop()


def test_attach_outlives_an_agent_killed_and_restarted_mid_experiment(processes, tmp_path):
    env = {k: v for k, v in os.environ.items() if not k.startswith("TRUSTLAB_")}
    env |= {URL_ENV[name]: url for name, url in processes.urls.items()}
    args = ("--runs", "1", "--iterations", "1500", "--seed", "7", "--instructors", "reliable,random")
    experiment_id = detach(env, *args)
    attached = tmp_path / "attached"
    proc = attaching(env, experiment_id, attached)
    try:
        with httpx.Client(base_url=processes.urls["agent"], timeout=30) as agent:
            deadline = time.monotonic() + 300
            while (info := agent.get(f"/experiments/{experiment_id}").json())["steps_done"] < 40:
                assert info["status"] == "running" and time.monotonic() < deadline, info
                time.sleep(0.02)
        processes.kill("agent")
        time.sleep(2)
        processes.restart("agent")
        output, _ = proc.communicate(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, output
    assert "the agent answers again" in output, output
    foreground = tmp_path / "foreground"
    ran = cli(env, "experiment", *args, "--out", str(foreground))
    assert ran.returncode == 0, ran.stdout + ran.stderr
    assert summary(attached) == summary(foreground)
