"""Start the four services as separate uvicorn processes, wait for health, stop them all.

What `trustlab up` runs, and what `trustlab experiment` uses when nothing answers.
Each service runs `python -m trustlab serve NAME` in its own process group; its
output is streamed with a `[name]` prefix. Stopping sends SIGTERM to every group,
then SIGKILL to what has not exited, so nothing is left behind.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import httpx

from services.common.serve import DEFAULT_HOST, SERVICES, URL_ENV

ORDER = ("memory", "screen", "instructors", "agent")


class LaunchError(RuntimeError):
    pass


def port_in_use(host: str, port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.settimeout(0.2)
        return s.connect_ex((host, port)) == 0


def healthy(url: str, timeout: float = 1.0) -> bool:
    try:
        return httpx.get(f"{url}/healthz", timeout=timeout).status_code == 200
    except httpx.HTTPError:
        return False


def service_urls(host: str = DEFAULT_HOST, ports: dict[str, int] | None = None) -> dict[str, str]:
    ports = ports or {}
    return {name: f"http://{_connect_host(host)}:{ports.get(name, SERVICES[name][1])}" for name in ORDER}


def _connect_host(host: str) -> str:
    return "127.0.0.1" if host in ("0.0.0.0", "") else host


@dataclass
class Launcher:
    host: str = DEFAULT_HOST
    ports: dict[str, int] = field(default_factory=dict)
    env: dict[str, str] = field(default_factory=dict)
    log: Callable[[str], None] | None = print  #: where prefixed service output goes (None: dropped)
    processes: dict[str, subprocess.Popen] = field(default_factory=dict)

    @property
    def urls(self) -> dict[str, str]:
        return service_urls(self.host, self.ports)

    def environment(self) -> dict[str, str]:
        env = os.environ.copy()
        env.update({URL_ENV[name]: url for name, url in self.urls.items()})
        env.update(self.env)
        env.setdefault("PYTHONUNBUFFERED", "1")
        return env

    def start(self, names: Iterable[str] = ORDER, timeout: float = 120.0) -> dict[str, str]:
        names = list(names)
        urls = self.urls
        for name in names:
            port = int(urls[name].rsplit(":", 1)[1])
            if port_in_use(_connect_host(self.host), port):
                raise LaunchError(
                    f"port {port} (the {name} service) is already taken on {self.host}: stop what runs "
                    f"there, or choose another port")
        env = self.environment()
        try:
            for name in names:
                port = urls[name].rsplit(":", 1)[1]
                cmd = [sys.executable, "-m", "trustlab", "serve", name, "--host", self.host, "--port", port,
                       "--log-level", "warning"]
                proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                        text=True, start_new_session=True)
                self.processes[name] = proc
                threading.Thread(target=self._pump, args=(name, proc), daemon=True).start()
            self.wait_healthy(names, timeout)
        except BaseException:
            self.stop()
            raise
        return {name: urls[name] for name in names}

    def wait_healthy(self, names: Iterable[str], timeout: float) -> None:
        deadline = time.monotonic() + timeout
        pending = list(names)
        while pending:
            for name in list(pending):
                proc = self.processes[name]
                if proc.poll() is not None:
                    raise LaunchError(f"the {name} service exited with code {proc.returncode} while starting "
                                      "(its output is above)")
                if healthy(self.urls[name]):
                    pending.remove(name)
            if pending and time.monotonic() > deadline:
                raise LaunchError(f"no healthy answer from {', '.join(pending)} within {timeout:.0f}s")
            time.sleep(0.1)

    def _pump(self, name: str, proc: subprocess.Popen) -> None:
        width = max(len(n) for n in ORDER)
        for line in proc.stdout:
            if self.log is not None:
                self.log(f"[{name:<{width}}] {line.rstrip()}")

    def stop(self, grace: float = 10.0) -> None:
        for proc in self.processes.values():
            if proc.poll() is None:
                try:
                    os.killpg(proc.pid, signal.SIGTERM)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + grace
        for proc in self.processes.values():
            try:
                proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                proc.wait()
        self.processes.clear()

    def __enter__(self) -> "Launcher":
        return self

    def __exit__(self, *exc) -> None:
        self.stop()
