"""The agent SIGKILLed mid-experiment and restarted two seconds later: `trustlab experiment` waits for it.

The agent, its own `trustlab serve agent` process, resumes the experiment's sessions from its
database by itself; the command following it over HTTP says on its progress display that it
waits (bounded), carries on with the same experiment, and writes the summary an undisturbed
run with the same seed writes.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time

import httpx

from services.common.serve import URL_ENV

ARGS = ["experiment", "--runs", "1", "--iterations", "400", "--instructors", "reliable,random", "--seed", "7"]


def experiment(system, out, *extra: str, terminal: bool = False) -> subprocess.Popen:
    """``terminal``: draw the progress display as on a terminal (rich's TTY_COMPATIBLE), wide."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("TRUSTLAB_")}
    env |= {URL_ENV[name]: url for name, url in system.urls.items()}
    if terminal:
        env |= {"TTY_COMPATIBLE": "1", "COLUMNS": "200"}
    return subprocess.Popen([sys.executable, "-m", "trustlab", *ARGS, "--out", str(out), *extra], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def finished(proc: subprocess.Popen) -> str:
    """Its output, without a terminal's escape sequences."""
    output, _ = proc.communicate(timeout=600)
    assert proc.returncode == 0, output
    return re.sub(r"\x1b\[[0-9;?]*[A-Za-z]", "", output)


def test_the_experiment_command_outlives_an_agent_restart(system, tmp_path):
    undisturbed = finished(experiment(system, tmp_path / "undisturbed"))
    assert "using the running services" in undisturbed

    out = tmp_path / "restarted"
    proc = experiment(system, out, terminal=True)
    try:
        deadline = time.monotonic() + 300
        while not (out / "experiment.json").exists():
            assert proc.poll() is None and time.monotonic() < deadline, proc.stdout.read()
            time.sleep(0.05)
        experiment_id = json.loads((out / "experiment.json").read_text())["id"]
        with httpx.Client(base_url=system.urls["agent"], timeout=30) as agent:
            while (info := agent.get(f"/experiments/{experiment_id}").json())["steps_done"] < 40:
                assert time.monotonic() < deadline, info
                time.sleep(0.02)
        system.kill("agent")
        time.sleep(2)
        system.restart("agent")
        output = finished(proc)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert info["status"] == "running" and info["steps_done"] < info["steps_total"], info  # killed mid-way
    assert f"agent at {system.urls['agent']} unreachable" in output and "waiting up to 120 s" in output, output
    assert f"following experiment {experiment_id}" in output, output
    assert "all runs: agent unreachable, waiting (" in output and " s of 120 s)" in output  # on its progress bars
    with httpx.Client(base_url=system.urls["agent"], timeout=30) as agent:
        assert agent.get("/healthz").json()["sessions_resumed"] >= 1  # the agent resumed them itself
        assert agent.get(f"/experiments/{experiment_id}").json()["status"] == "done"
    summary, reference = (json.loads((folder / "summary.json").read_text()) for folder in (out, tmp_path / "undisturbed"))
    assert summary.pop("source")["path"] == str(out) and reference.pop("source")["path"] != str(out)
    assert summary == reference
    for name in ("reliable", "random"):
        steps = [json.loads(line)["step"] for line in
                 (out / "runs" / name / "run_0.steps.jsonl").read_text().splitlines()]
        assert steps == list(range(1, 401))


def test_an_agent_that_stays_away_ends_the_wait_with_a_message(system, tmp_path):
    out = tmp_path / "abandoned"
    proc = experiment(system, out, "--agent-wait", "3")
    try:
        deadline = time.monotonic() + 300
        while not (out / "experiment.json").exists():
            assert proc.poll() is None and time.monotonic() < deadline
            time.sleep(0.05)
        with system.down("agent"):
            output, _ = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1, output
    experiment_id = json.loads((out / "experiment.json").read_text())["id"]
    assert f"did not answer for 3 s; experiment {experiment_id} goes on there if it comes back" in output, output
    assert "Traceback" not in output
    with httpx.Client(base_url=system.urls["agent"], timeout=30) as agent:  # restarted: it carried on
        agent.post(f"/experiments/{experiment_id}/cancel")
