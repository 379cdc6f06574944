"""The system as real processes for fault injection: start, SIGKILL and restart each part.

Every service is ``python -m trustlab serve NAME --port P`` in its own process group
(through :class:`trustlab.launcher.Launcher`, what ``trustlab up`` runs), and robot-sim
is ``python -m trustlab robot-sim`` (:class:`robot_sim_process.RobotSimProcess`). A killed
part is restarted on the same port.
"""

from __future__ import annotations

import contextlib
import os
import signal
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
from servers import free_port

from trustlab.launcher import Launcher

READY = 60.0


class System:
    """memory, screen, instructors and an agent on loopback ports of their own, as processes."""

    def __init__(self, root: Path, *, retry_for: float) -> None:
        self.root = root
        self.output: list[str] = []  # every process's output, prefixed with its name
        self.launcher = Launcher(ports={name: free_port() for name in ("memory", "screen", "instructors", "agent")},
                                 env=self.agent_env(root / "agent.sqlite", retry_for), log=self.output.append)

    @staticmethod
    def agent_env(db: Path, retry_for: float) -> dict[str, str]:
        return {"TRUSTLAB_AGENT_DB": str(db), "TRUSTLAB_AGENT_RETRY_FOR": str(retry_for)}

    @property
    def urls(self) -> dict[str, str]:
        return self.launcher.urls

    def start(self) -> System:
        self.launcher.start(timeout=READY)
        return self

    def another_agent(self, name: str, *, retry_for: float, db: Path | None = None) -> Launcher:
        """A second agent on the same services, with its own database, port and retry limit."""
        launcher = Launcher(ports={**self.launcher.ports, "agent": free_port()},
                            env=self.agent_env(db or self.root / f"{name}.sqlite", retry_for),
                            log=self.output.append)
        launcher.start(["agent"], timeout=READY)
        return launcher

    def kill(self, name: str, launcher: Launcher | None = None) -> None:
        """SIGKILL: the service vanishes mid-request, nothing closed (a crash, an OOM kill)."""
        proc = (launcher or self.launcher).processes.pop(name)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()

    def restart(self, name: str, launcher: Launcher | None = None) -> None:
        (launcher or self.launcher).start([name], timeout=READY)

    @contextlib.contextmanager
    def down(self, name: str) -> Iterator[None]:
        """``name`` killed for the block, restarted on its port at the end (even if the block fails)."""
        self.kill(name)
        try:
            yield
        finally:
            self.restart(name)

    def stop(self) -> None:
        self.launcher.stop()


def wait_for(http: httpx.Client, session_id: str, statuses: tuple[str, ...], timeout: float = 120) -> dict:
    """Poll the session until its status is one of ``statuses`` (bounded)."""
    deadline = time.monotonic() + timeout
    info: dict = {}
    while time.monotonic() < deadline:
        info = http.get(f"/sessions/{session_id}").json()
        if info["status"] in statuses:
            return info
        time.sleep(0.05)
    raise AssertionError(f"session {session_id} never reached {statuses}: {info}")


def wait_steps(http: httpx.Client, session_id: str, steps: int, timeout: float = 120) -> dict:
    deadline = time.monotonic() + timeout
    info: dict = {}
    while time.monotonic() < deadline:
        info = http.get(f"/sessions/{session_id}").json()
        if info["steps_done"] >= steps or info["status"] in ("done", "failed"):
            return info
        time.sleep(0.02)
    raise AssertionError(f"session {session_id} did not reach step {steps}: {info}")


def without_frames(steps: list[dict]) -> list[dict]:
    """The records minus the screen's frame counter (a restarted screen counts afresh)."""
    return [{k: v for k, v in s.items() if k != "frame"} for s in steps]
