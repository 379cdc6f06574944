"""`trustlab experiment` that started the services itself: its agent exiting mid-experiment is
reported at once with the agent's last output, not waited for as an agent it did not start."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from servers import free_port

from services.common.serve import URL_ENV
from trustlab.launcher import ORDER

TRUSTLAB = [sys.executable, "-m", "trustlab"]


def serving_agent(port: int) -> int | None:
    """The PID of the `trustlab serve agent` process on ``port``, if one runs."""
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                argv = (d / "cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if b"serve" in argv and b"agent" in argv and str(port).encode() in argv:
                return int(d.name)
    return None


def test_its_own_agent_killed_is_reported_at_once_with_its_last_output(tmp_path):
    ports = {name: free_port() for name in ORDER}
    env = {k: v for k, v in os.environ.items() if not k.startswith("TRUSTLAB_")}
    env |= {URL_ENV[name]: f"http://127.0.0.1:{port}" for name, port in ports.items()}
    out = tmp_path / "out"
    # the wait for an agent that stops answering: long, so only the exit's report ends the command
    proc = subprocess.Popen([*TRUSTLAB, "experiment", "--runs", "1", "--iterations", "5000", "--instructors",
                             "reliable", "--transport", "http", "--agent-wait", "3600", "--out", str(out)],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 240
        while not (out / "experiment.json").exists():
            assert proc.poll() is None and time.monotonic() < deadline, "the experiment was not posted"
            time.sleep(0.1)
        experiment_id = json.loads((out / "experiment.json").read_text())["id"]
        agent = serving_agent(ports["agent"])
        assert agent is not None, "no agent process of the command's"
        os.kill(agent, signal.SIGKILL)
        output, _ = proc.communicate(timeout=240)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 1, output
    assert "the agent this command started exited (exit code -9); its last output:" in output, output
    assert f"experiment {experiment_id} stopped with it" in output
    assert "waiting up to" not in output  # not waited for
