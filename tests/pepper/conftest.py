"""Fixtures for the robot tests: the real screen service, and robot-sim in its own process."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import pytest
from robot_sim_process import RobotSimProcess
from servers import free_port, running_server

from services.screen.app import create_app


@pytest.fixture(scope="session")
def screen_url() -> Iterator[str]:
    with running_server(create_app()) as url:
        yield url


@pytest.fixture
def start_robot_sim(screen_url, tmp_path):
    """Start robot-sim processes (filming ``screen`` or the test screen); all killed afterwards."""
    started: list[RobotSimProcess] = []

    def start(screen: str | None = None) -> RobotSimProcess:
        log = tmp_path / f"robot-sim-{len(started)}.log"
        sim = RobotSimProcess(free_port(), screen or screen_url, log)
        started.append(sim)
        return sim.start()

    yield start
    for sim in started:
        with contextlib.suppress(Exception):
            sim.kill()


@pytest.fixture
def robot_sim(start_robot_sim) -> RobotSimProcess:
    """A fresh robot-sim process for one test, filming the test screen service."""
    return start_robot_sim()
