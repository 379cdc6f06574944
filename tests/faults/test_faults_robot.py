"""The robot's connection dropped: robot-sim (a simulated Pepper over NAOqi) SIGKILLed mid-session.

Restarted on its port, the agent's NAOqi client reconnects with a fresh qi session and the
session goes on to its last step, every step once. Never restarted, the session fails
with the robot's address in its error, its steps kept.
"""

from __future__ import annotations

import pytest
from agent.test_session_http import check_records
from robot_sim_process import RobotSimProcess
from servers import free_port

from .processes import wait_for, wait_steps

pytest.importorskip("qi", reason="robot-sim needs the 'qi' package (pip install -e '.[dev]')")

ITERATIONS = 60


@pytest.fixture()
def robot(system, tmp_path):
    sim = RobotSimProcess(free_port(), system.urls["screen"], tmp_path / "robot-sim.log").start()
    try:
        yield sim
    finally:
        sim.kill()


def start_session(http, robot: RobotSimProcess) -> str:
    body = {"instructor": "reliable", "iterations": ITERATIONS, "seed": 5, "robot": robot.url}
    r = http.post("/sessions", json=body)
    assert r.status_code == 201, r.text
    return r.json()["id"]


def test_robot_killed_and_restarted_the_session_reconnects_and_continues(patient, robot):
    session_id = start_session(patient, robot)
    wait_steps(patient, session_id, 15)
    robot.kill()
    try:
        paused = wait_for(patient, session_id, ("paused", "failed", "done"))
    finally:
        robot.start()
    assert paused["status"] == "paused", paused
    info = wait_for(patient, session_id, ("done", "failed"))
    assert info["status"] == "done", info
    check_records(patient.get(f"/sessions/{session_id}/steps").json(), ITERATIONS)


def test_robot_gone_for_good_fails_the_session_clearly(hasty, robot):
    http, _ = hasty
    session_id = start_session(http, robot)
    wait_steps(http, session_id, 15)
    robot.kill()
    failed = wait_for(http, session_id, ("failed", "done"))
    assert failed["status"] == "failed", failed
    assert robot.url in failed["error"] and "Robot" in failed["error"], failed["error"]
    steps = http.get(f"/sessions/{session_id}/steps").json()
    assert len(steps) == failed["steps_done"] >= 15
    check_records(steps, failed["steps_done"])
