"""The agent killed (SIGKILL) and restarted: an unfinished session resumes, nothing lost or repeated;
a cancelled experiment stays cancelled, its steps kept."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import httpx
from servers import free_port

from .test_session_http import check_records, wait_done


def start_agent(port: int, db, services, **settings: str) -> subprocess.Popen:
    """``settings``: more of the agent's variables, e.g. ``TRUSTLAB_AGENT_MAX_CONCURRENT="2"``."""
    env = os.environ | {"TRUSTLAB_AGENT_DB": str(db), "TRUSTLAB_MEMORY_URL": services["memory"],
                        "TRUSTLAB_SCREEN_URL": services["screen"],
                        "TRUSTLAB_INSTRUCTORS_URL": services["instructors"]} | settings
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


def test_a_cancelled_experiment_stays_cancelled_across_a_restart(services, tmp_path):
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    db = tmp_path / "a.sqlite"
    agent = start_agent(port, db, services, TRUSTLAB_AGENT_MAX_CONCURRENT="2")
    try:
        with httpx.Client(base_url=url, timeout=60) as http:
            posted = http.post("/experiments", json={"runs": 2, "iterations": 100_000, "seed": 4}).json()
            assert posted["counts"]["running"] == 2 and posted["counts"]["queued"] == 4, posted["counts"]
            stepping = [s["id"] for s in posted["sessions"] if s["status"] == "running"]
            deadline = time.monotonic() + 120
            while min(http.get(f"/sessions/{s}").json()["steps_done"] for s in stepping) < 5:
                assert time.monotonic() < deadline, "the sessions did not step"
                time.sleep(0.05)
            cancelled = http.post(f"/experiments/{posted['id']}/cancel").json()
            assert cancelled["status"] == "cancelled" and cancelled["counts"]["cancelled"] == 6, cancelled
            kept = {s["id"]: http.get(f"/sessions/{s['id']}/steps").json() for s in cancelled["sessions"]}
            for s in cancelled["sessions"]:
                check_records(kept[s["id"]], s["steps_done"])
            assert sum(len(steps) > 0 for steps in kept.values()) == 2
        os.killpg(agent.pid, signal.SIGKILL)
        agent.wait()
        agent = start_agent(port, db, services, TRUSTLAB_AGENT_MAX_CONCURRENT="2")
        with httpx.Client(base_url=url, timeout=60) as http:
            health = http.get("/healthz").json()
            assert (health["sessions_resumed"], health["sessions_running"], health["sessions_queued"]) == (0, 0, 0)
            after = http.get(f"/experiments/{posted['id']}").json()
            assert after["status"] == "cancelled" and after["counts"]["cancelled"] == 6
            assert {s["id"]: http.get(f"/sessions/{s['id']}/steps").json() for s in after["sessions"]} == kept
            assert http.get("/sessions", params={"status": "running"}).json() == []
    finally:
        os.killpg(agent.pid, signal.SIGKILL)
        agent.wait()
