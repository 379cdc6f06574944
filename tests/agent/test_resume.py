"""The agent killed mid-session (SIGKILL) and restarted: the session resumes, nothing lost or repeated."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import httpx

from servers import free_port

from .test_session_http import check_records, wait_done


def start_agent(port: int, db, services) -> subprocess.Popen:
    env = os.environ | {"TRUSTLAB_AGENT_DB": str(db), "TRUSTLAB_MEMORY_URL": services["memory"],
                        "TRUSTLAB_SCREEN_URL": services["screen"],
                        "TRUSTLAB_INSTRUCTORS_URL": services["instructors"]}
    proc = subprocess.Popen([sys.executable, "-m", "trustlab", "serve", "agent", "--port", str(port),
                             "--log-level", "warning"], env=env, start_new_session=True)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            if httpx.get(f"http://127.0.0.1:{port}/healthz", timeout=1).status_code == 200:
                return proc
        except httpx.HTTPError:
            time.sleep(0.1)
    proc.kill()
    raise AssertionError("the agent did not start")


def test_killed_agent_resumes_from_its_last_recorded_step(services, tmp_path):
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    body = {"instructor": "less-reliable", "iterations": 300, "seed": 11}
    agent = start_agent(port, tmp_path / "a.sqlite", services)
    try:
        with httpx.Client(base_url=url, timeout=30) as http:
            killed = http.post("/sessions", json=body).json()["id"]
            while http.get(f"/sessions/{killed}").json()["steps_done"] < 80:
                time.sleep(0.05)
        os.killpg(agent.pid, signal.SIGKILL)
        agent.wait()
        agent = start_agent(port, tmp_path / "a.sqlite", services)  # resumes what it finds running
        with httpx.Client(base_url=url, timeout=30) as http:
            info = wait_done(http, killed)
            assert info["status"] == "done" and info["steps_done"] == 300
            resumed = http.get(f"/sessions/{killed}/steps").json()
            check_records(resumed, 300)
            # and it is the very session an uninterrupted run of the same seed gives
            whole = http.post("/sessions", json=body).json()["id"]
            wait_done(http, whole)
            uninterrupted = http.get(f"/sessions/{whole}/steps").json()
    finally:
        os.killpg(agent.pid, signal.SIGKILL)
        agent.wait()
    strip = lambda steps: [{k: v for k, v in s.items() if k != "frame"} for s in steps]  # noqa: E731
    assert strip(resumed) == strip(uninterrupted)
