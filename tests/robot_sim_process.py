"""`trustlab robot-sim` as a real process for the tests that drive the NAOqi client over qi."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

READY_TIMEOUT = 60.0


class RobotSimProcess:
    """``trustlab robot-sim --seed 0`` on ``port`` in its own process group, filming
    ``screen_url``'s main monitor; ``url`` is its NAOqi address, its output goes to ``log_path``."""

    def __init__(self, port: int, screen_url: str, log_path: Path) -> None:
        self.port, self.screen_url, self.log_path = port, screen_url, log_path
        self.url = f"tcp://127.0.0.1:{port}"
        self.proc: subprocess.Popen | None = None

    def start(self) -> RobotSimProcess:
        """Start it and return once it says it serves (qi's own warnings may come first)."""
        self.log_path.write_bytes(b"")
        with open(self.log_path, "ab") as log:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "trustlab", "robot-sim", "--port", str(self.port),
                 "--screen", self.screen_url, "--seed", "0"],
                stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
            )
        deadline = time.monotonic() + READY_TIMEOUT
        while "robot-sim:" not in self.log_path.read_text(errors="replace"):
            if self.proc.poll() is not None or time.monotonic() > deadline:
                self.kill()
                raise RuntimeError(f"robot-sim did not start; its output:\n"
                                   f"{self.log_path.read_text(errors='replace')}")
            time.sleep(0.02)
        return self

    def kill(self) -> None:
        """SIGKILL to its group: the robot vanishes without closing anything (a crash, a pulled cable)."""
        if self.proc is not None and self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)
        if self.proc is not None:
            self.wait()

    def stop(self, sig: int = signal.SIGTERM, timeout: float = 10.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        return self.wait(timeout)

    def wait(self, timeout: float = 10.0) -> int:
        return self.proc.wait(timeout)
