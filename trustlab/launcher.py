"""Start the four services as separate uvicorn processes, wait for health, stop them all.

What `trustlab up` runs, and what `trustlab experiment` uses when nothing answers.
Each service runs `python -m trustlab serve NAME ...` (the same arguments compose
gives the image, see `service_args`) in its own process group, so a Ctrl-C in the
terminal reaches only the launcher, which then stops them in order. Output is streamed
with a `[name]` prefix. Stopping sends SIGTERM to every group, then SIGKILL to what has
not exited, so nothing is left behind.

Ports are DESIGN's, unless a service's ``TRUSTLAB_<NAME>_URL`` names another: the
variable that tells clients where a service is also tells the launcher where to start it.
"""

from __future__ import annotations

import collections
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from urllib.parse import urlsplit

import httpx

from domain.errors import Unavailable
from services.common.serve import DEFAULT_HOST, SERVICES, URL_ENV

#: start order (all start at once; the agent, which needs the others, is waited for last)
ORDER = ("memory", "screen", "instructors", "agent")
LOG_LEVEL = "warning"  #: uvicorn's level for launched services: errors, not one line per request
TAIL = 20  #: lines of a service's output kept to explain a failed start
#: seconds between two looks at the services while they start: a look at one still starting is a
#: refused connection (uvicorn listens once the app's start-up is done), next to nothing
POLL = 0.01


class LaunchError(Unavailable):
    """The services could not be started (a port taken, a service that exited while starting)."""


class LaunchCancelled(LaunchError):
    """Starting was stopped by a signal before every service answered."""


def service_args(name: str, host: str, port: int, log_level: str = LOG_LEVEL) -> list[str]:
    """The `trustlab` arguments that run one service: what the launcher and compose run."""
    return ["serve", name, "--host", host, "--port", str(port), "--log-level", log_level]


def configured_ports(environ: Mapping[str, str] | None = None) -> dict[str, int]:
    """Each service's port: the one its ``TRUSTLAB_<NAME>_URL`` names, else DESIGN's."""
    environ = os.environ if environ is None else environ
    ports = {}
    for name in ORDER:
        var, url = URL_ENV[name], environ.get(URL_ENV[name])
        if not url:
            ports[name] = SERVICES[name][1]
            continue
        parts = urlsplit(url)
        try:
            port = parts.port
        except ValueError:
            port = -1
        if parts.scheme not in ("http", "https") or not parts.hostname or port == -1:
            raise LaunchError(f"{var}={url!r} is not a URL like http://127.0.0.1:{SERVICES[name][1]}")
        ports[name] = port or SERVICES[name][1]
    return ports


def port_free(host: str, port: int) -> bool:
    """Whether a server could bind ``host:port`` now (probed as uvicorn binds: SO_REUSEADDR)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError:
            return False
    return True


def healthy(url: str, timeout: float = 1.0, client: httpx.Client | None = None) -> bool:
    """Whether ``url`` answers ``GET /healthz`` with 200 (``client``: one to reuse, else a new one)."""
    try:
        if client is None:
            return httpx.get(f"{url}/healthz", timeout=timeout).status_code == 200
        return client.get(f"{url}/healthz", timeout=timeout).status_code == 200
    except httpx.HTTPError:
        return False


def answering(urls: Mapping[str, str], timeout: float = 1.0) -> dict[str, bool]:
    """:func:`healthy` for each of ``urls`` (by name), over one client."""
    with httpx.Client() as client:
        return {name: healthy(url, timeout, client) for name, url in urls.items()}


def listening(url: str) -> bool:
    """Whether something accepts a TCP connection at ``url``'s host and port (no request sent)."""
    parts = urlsplit(url)
    try:
        with socket.create_connection((parts.hostname, parts.port or 80), timeout=0.5):
            return True
    except OSError:
        return False


def service_urls(host: str = DEFAULT_HOST, ports: dict[str, int] | None = None) -> dict[str, str]:
    ports = ports or {}
    return {name: f"http://{_connect_host(host)}:{ports.get(name, SERVICES[name][1])}" for name in ORDER}


def _connect_host(host: str) -> str:
    if host in ("0.0.0.0", ""):
        return "127.0.0.1"
    if host == "::":
        return "[::1]"
    return f"[{host}]" if ":" in host else host


@dataclass
class Launcher:
    host: str = DEFAULT_HOST
    #: ports by service name; those not given come from `configured_ports` (env, else DESIGN)
    ports: dict[str, int] = field(default_factory=dict)
    env: dict[str, str] = field(default_factory=dict)
    log: Callable[[str], None] | None = print  #: where prefixed service output goes (None: dropped)
    processes: dict[str, subprocess.Popen] = field(default_factory=dict)

    def __post_init__(self) -> None:
        unknown = set(self.ports) - set(ORDER)
        if unknown:
            raise LaunchError(f"unknown service(s) {', '.join(sorted(unknown))}; choose from {', '.join(ORDER)}")
        if set(self.ports) != set(ORDER):
            self.ports = {**configured_ports(), **self.ports}
        self._tails: dict[str, collections.deque[str]] = {}
        self._pumps: dict[str, threading.Thread] = {}

    @property
    def urls(self) -> dict[str, str]:
        return service_urls(self.host, self.ports)

    def environment(self) -> dict[str, str]:
        env = os.environ.copy()
        env.update({URL_ENV[name]: url for name, url in self.urls.items()})
        env.update(self.env)
        env.setdefault("PYTHONUNBUFFERED", "1")
        return env

    def command(self, name: str) -> list[str]:
        return [sys.executable, "-m", "trustlab", *service_args(name, self.host, self.ports[name])]

    def check_ports(self, names: Iterable[str]) -> None:
        """Raise one LaunchError naming every port that is taken, and by what if it is ours."""
        taken = {}
        for name in names:
            port, url = self.ports[name], self.urls[name]
            if port_free(self.host, port):
                continue
            taken[name] = (f"port {port} ({name}) on {self.host}: " + (
                f"a TrustLab service already answers at {url} (is `trustlab up` running elsewhere?)"
                if healthy(url) else f"another program listens there (`ss -ltnp 'sport = :{port}'` shows which)"))
        if taken:
            lines = "\n".join(f"  {line}" for line in taken.values())
            raise LaunchError(f"port(s) already taken:\n{lines}\nStop what runs there, or move a service to "
                              f"another port with its URL variable, e.g. {URL_ENV[next(iter(taken))]}"
                              "=http://127.0.0.1:PORT")

    def start(self, names: Iterable[str] = ORDER, timeout: float = 120.0,
              cancel: threading.Event | None = None) -> dict[str, str]:
        """Start the services, return their URLs once every one answers ``/healthz``.

        Whatever goes wrong (a taken port, a service that dies, ``cancel`` set) stops
        what was started before the error propagates.
        """
        names = [n for n in ORDER if n in set(names)]
        self.check_ports(names)
        env = self.environment()
        try:
            for name in names:
                proc = subprocess.Popen(self.command(name), env=env, stdin=subprocess.DEVNULL,
                                        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                        start_new_session=True)
                self.processes[name] = proc
                self._tails[name] = collections.deque(maxlen=TAIL)
                self._pumps[name] = threading.Thread(target=self._pump, args=(name, proc), daemon=True)
                self._pumps[name].start()
            self.wait_healthy(names, timeout, cancel)
        except BaseException:
            self.stop()
            raise
        return {name: self.urls[name] for name in names}

    def wait_healthy(self, names: Iterable[str], timeout: float, cancel: threading.Event | None = None) -> None:
        """Until every one of ``names`` answers ``/healthz``: each is looked at every ``POLL``
        seconds, asked (over one client) only once its port accepts connections."""
        deadline = time.monotonic() + timeout
        pending = list(names)
        with httpx.Client() as client:
            while pending:
                if cancel is not None and cancel.is_set():
                    raise LaunchCancelled("stopped while starting")
                for name in list(pending):
                    proc = self.processes[name]
                    if proc.poll() is not None:
                        raise LaunchError(f"the {name} service exited with code {proc.returncode} while starting; "
                                          f"its last output:\n{self.tail(name)}")
                    if listening(self.urls[name]) and healthy(self.urls[name], client=client):
                        pending.remove(name)
                if pending and time.monotonic() > deadline:
                    raise LaunchError(f"no healthy answer from {', '.join(pending)} within {timeout:.0f}s")
                if pending:
                    time.sleep(POLL)

    def tail(self, name: str) -> str:
        """The last lines a service printed (complete once it has exited: its pump drains the pipe)."""
        if name in self._pumps:
            self._pumps[name].join(timeout=1)
        return "\n".join(f"  {line}" for line in self._tails.get(name, ())) or "  (none)"

    def dead(self) -> list[str]:
        return [name for name, proc in self.processes.items() if proc.poll() is not None]

    def exited(self, name: str) -> str | None:
        """What to tell of service ``name`` if the process this launcher started has exited
        (its exit code and last output), else None."""
        proc = self.processes.get(name)
        if proc is None or proc.poll() is None:
            return None
        return (f"the {name} this command started exited (exit code {proc.returncode}); "
                f"its last output:\n{self.tail(name)}")

    def _pump(self, name: str, proc: subprocess.Popen) -> None:
        width = max(len(n) for n in ORDER)
        for line in proc.stdout:
            line = line.rstrip()
            self._tails[name].append(line)
            if self.log is not None:
                self.log(f"[{name:<{width}}] {line}")

    def stop(self, grace: float = 10.0) -> None:
        """SIGTERM to every service's process group, SIGKILL to what is left after ``grace``."""
        for proc in self.processes.values():
            if proc.poll() is None:
                _signal_group(proc, signal.SIGTERM)
        deadline = time.monotonic() + grace
        for proc in self.processes.values():
            try:
                proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                _signal_group(proc, signal.SIGKILL)
                proc.wait()
        for pump in self._pumps.values():
            pump.join(timeout=2)
        self.processes.clear()
        self._pumps.clear()

    def __enter__(self) -> Launcher:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def _signal_group(proc: subprocess.Popen, sig: signal.Signals) -> None:
    try:
        os.killpg(proc.pid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def run_until_signal(launcher: Launcher, on_ready: Callable[[dict[str, str]], None]) -> str | None:
    """What `trustlab up` does: start, announce, run until SIGINT/SIGTERM or a service dies.

    Signals only set a flag (never an exception in the middle of starting or stopping),
    so the services are always stopped, and a second Ctrl-C cannot cut the stop short.
    Returns None when stopped by a signal, else a message naming the services that died.
    Must be called from the main thread (signal handlers).
    """
    stop = threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        try:
            urls = launcher.start(cancel=stop)
        except LaunchCancelled:
            return None
        on_ready(urls)
        while not stop.wait(0.5):
            dead = launcher.dead()
            if dead:
                codes = ", ".join(f"{n} (exit code {launcher.processes[n].returncode})" for n in dead)
                return f"service(s) {codes} stopped; the others were stopped too"
        return None
    finally:
        launcher.stop()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
