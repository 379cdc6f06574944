"""Fixtures for the robot tests: the real screen service, and robot-sim in its own process."""

from __future__ import annotations

import contextlib
import signal
import subprocess
import sys
import time
from collections.abc import Iterator

import pytest

from services.common.testing import free_port, running_server
from services.screen.app import create_app

READY_TIMEOUT = 30.0


@pytest.fixture(scope="session")
def screen_url() -> Iterator[str]:
    with running_server(create_app()) as url:
        yield url


class RobotSimProcess:
    """``python -m clients.pepper.robot_sim`` on ``port``; ``url`` is its NAOqi address."""

    def __init__(self, port: int, screen_url: str, log_path) -> None:
        self.port = port
        self.url = f"tcp://127.0.0.1:{port}"
        self.screen_url = screen_url
        self.log_path = log_path
        self.proc: subprocess.Popen | None = None

    def start(self) -> RobotSimProcess:
        """Start it and return once it says it serves (its output goes to ``log_path``)."""
        self.log_path.write_bytes(b"")
        with open(self.log_path, "ab") as log:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "clients.pepper.robot_sim", "--port", str(self.port),
                 "--screen", self.screen_url, "--seed", "0"],
                stdout=log, stderr=subprocess.STDOUT,
            )
        deadline = time.monotonic() + READY_TIMEOUT
        while "robot-sim:" not in self.log_path.read_text(errors="replace"):
            if self.proc.poll() is not None or time.monotonic() > deadline:
                self.kill()
                raise RuntimeError(f"robot-sim did not start; its output:\n{self.log_path.read_text()}")
            time.sleep(0.02)
        return self

    def kill(self) -> None:
        """SIGKILL: the robot vanishes without closing anything (a crash, a pulled cable)."""
        if self.proc and self.proc.poll() is None:
            self.proc.kill()
        self.wait()

    def stop(self, sig: int = signal.SIGTERM, timeout: float = 10.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        return self.wait(timeout)

    def wait(self, timeout: float = 10.0) -> int:
        return self.proc.wait(timeout)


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
