"""Services bind 127.0.0.1 unless told otherwise: `trustlab serve`, the launcher (`trustlab up`),
robot-sim. What a process listens on is read from the kernel (/proc/net/tcp), not guessed."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time

import pytest
import typer
from servers import free_port

from services.common.serve import DEFAULT_HOST
from trustlab.cli import app as cli
from trustlab.launcher import Launcher


def listening(port: int) -> set[str]:
    """The IPv4 addresses with a socket listening on ``port``."""
    found = set()
    with open("/proc/net/tcp") as table:
        next(table)
        for line in table:
            local, state = line.split()[1], line.split()[3]
            address, hex_port = local.split(":")
            if state == "0A" and int(hex_port, 16) == port:  # 0A: LISTEN
                found.add(socket.inet_ntoa(bytes.fromhex(address)[::-1]))
    return found


@contextlib.contextmanager
def running(args: list[str], port: int):
    proc = subprocess.Popen([sys.executable, "-m", "trustlab", *args], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 60
        while not listening(port):
            assert proc.poll() is None and time.monotonic() < deadline, f"{args} did not start"
            time.sleep(0.05)
        yield
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


def test_serve_binds_loopback_by_default():
    port = free_port()
    with running(["serve", "screen", "--port", str(port)], port):
        assert listening(port) == {"127.0.0.1"}


def test_binding_elsewhere_is_explicit():
    port = free_port()
    with running(["serve", "screen", "--host", "0.0.0.0", "--port", str(port)], port):
        assert listening(port) == {"0.0.0.0"}


def test_the_launcher_binds_loopback_by_default():
    port = free_port()
    with Launcher(ports={"screen": port}, log=None) as launcher:
        launcher.start(["screen"])
        assert listening(port) == {"127.0.0.1"}


def test_robot_sim_listens_on_loopback_by_default():
    pytest.importorskip("qi", reason="robot-sim needs the 'qi' package")
    port = free_port()
    with running(["robot-sim", "--port", str(port)], port):
        assert listening(port) == {"127.0.0.1"}


def test_every_command_that_listens_defaults_to_loopback():
    commands = {c.name: c for c in typer.main.get_command(cli).commands.values()}
    for name in ("serve", "up", "robot-sim"):
        host = next(p for p in commands[name].params if p.name == "host")
        assert host.default == DEFAULT_HOST == "127.0.0.1", name
