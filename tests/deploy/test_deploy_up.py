"""`trustlab up` as a user runs it: four processes, an experiment through them, nothing left.

Each test gives the services free ports through their URL variables (the launcher
starts them there, the CLI finds them there), so DESIGN's 8001-8004 stay untouched.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx
import pytest
from servers import free_port

from services.common.serve import URL_ENV
from trustlab.launcher import ORDER, LaunchCancelled, Launcher, LaunchError, configured_ports, port_free

TRUSTLAB = [sys.executable, "-m", "trustlab"]
READY = "Ctrl-C stops them all."


def free_ports() -> dict[str, int]:
    ports: set[int] = set()
    while len(ports) < len(ORDER):
        ports.add(free_port())
    return dict(zip(ORDER, sorted(ports)))


def environment(ports: dict[str, int], data: Path | None = None) -> dict[str, str]:
    """The services at ``ports``; ``data``: the user's data folder (XDG_DATA_HOME), where the
    agent keeps its database by default."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("TRUSTLAB_")}
    env.update({URL_ENV[name]: f"http://127.0.0.1:{port}" for name, port in ports.items()})
    if data is not None:
        env["XDG_DATA_HOME"] = str(data)
    return env


def _stat(pid: int) -> list[str] | None:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (FileNotFoundError, ProcessLookupError):
        return None


def children(pid: int) -> list[int]:
    return [int(d.name) for d in Path("/proc").iterdir()
            if d.name.isdigit() and (st := _stat(int(d.name))) and int(st[1]) == pid]


def running(pid: int) -> bool:
    st = _stat(pid)
    return st is not None and st[0] != "Z"


def serving(ports: dict[str, int]) -> list[int]:
    """PIDs of any `trustlab serve` process on one of ``ports``."""
    wanted = {str(p) for p in ports.values()}
    found = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            argv = (d / "cmdline").read_bytes().decode(errors="replace").split("\0")
        except OSError:
            continue
        port = argv[argv.index("--port") + 1] if "--port" in argv[:-1] else None
        if "serve" in argv and port in wanted and running(int(d.name)):
            found.append(int(d.name))
    return found


def assert_nothing_left(ports: dict[str, int], pids: list[int]) -> None:
    assert [p for p in pids if running(p)] == []
    assert serving(ports) == []
    assert all(port_free("127.0.0.1", p) for p in ports.values())


def wait_for(condition, what: str, timeout: float = 120.0) -> None:
    """A deadline against hanging, not a timed assertion."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"gave up waiting for {what}")
        time.sleep(0.1)


@contextlib.contextmanager
def trustlab_up(tmp_path: Path, ports: dict[str, int]):
    """`trustlab up` in a subprocess; yields (process, its log path) once it is ready."""
    log_path = tmp_path / "up.log"
    with open(log_path, "w") as log:
        proc = subprocess.Popen([*TRUSTLAB, "up"], cwd=tmp_path, env=environment(ports, tmp_path / "data"),
                                stdout=log, stderr=subprocess.STDOUT)
    try:
        wait_for(lambda: READY in log_path.read_text() or proc.poll() is not None, "trustlab up to be ready")
        assert proc.poll() is None, log_path.read_text()
        yield proc, log_path
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        for pid in serving(ports):  # only if the test failed half-way: leave nothing behind regardless
            os.killpg(pid, signal.SIGKILL)


def test_up_serves_an_experiment_over_http_and_ctrl_c_leaves_nothing(tmp_path):
    ports = free_ports()
    with trustlab_up(tmp_path, ports) as (up, log):
        out = log.read_text()
        for port in ports.values():
            assert f"http://127.0.0.1:{port}/docs" in out
        assert f"kiosk page   http://127.0.0.1:{ports['screen']}/" in out

        pids = children(up.pid)
        assert len(pids) == 4  # separate processes, one per service
        argvs = [Path(f"/proc/{p}/cmdline").read_bytes().split(b"\0") for p in pids]
        assert sorted(a[a.index(b"serve") + 1].decode() for a in argvs) == sorted(ORDER)
        for port in ports.values():
            assert httpx.get(f"http://127.0.0.1:{port}/healthz").status_code == 200
        kiosk = httpx.get(f"http://127.0.0.1:{ports['screen']}/")
        assert kiosk.status_code == 200 and kiosk.headers["content-type"].startswith("text/html")
        # the command `up` prints to try: a reliable suggestion is a clean cell of the built-in scene
        suggest = httpx.get(f"http://127.0.0.1:{ports['instructors']}/instructors/reliable/suggest?state=3")
        assert f"curl '{suggest.request.url}'" in out
        assert suggest.json()["next_state"] in {0, 1, 9, 11, 13}

        results = tmp_path / "results"
        exp = subprocess.run([*TRUSTLAB, "experiment", "--runs", "1", "--iterations", "30",
                              "--instructors", "reliable,random", "--out", str(results)],
                             cwd=tmp_path, env=environment(ports), capture_output=True, text=True, timeout=600)
        assert exp.returncode == 0, exp.stdout + exp.stderr
        assert "using the running services" in exp.stdout  # up's services, not its own

        summary = json.loads((results / "summary.json").read_text())
        assert summary["trusted"] in ("reliable", "random")
        assert set(summary["instructors"]) == {"reliable", "random"}
        for s in summary["instructors"].values():
            assert len(s["final_rewards"]) == len(s["correct"]) == len(s["wrong"]) == 1
            assert s["avg"] == s["final_rewards"][0]
            assert -30 <= s["final_rewards"][0] <= 30
        best = max(summary["instructors"].values(), key=lambda s: s["avg"])["avg"]
        assert summary["instructors"][summary["trusted"]]["avg"] == best
        sessions = httpx.get(f"http://127.0.0.1:{ports['agent']}/sessions").json()
        assert sorted((s["instructor"], s["status"], s["steps_done"]) for s in sessions) == [
            ("random", "done", 30), ("reliable", "done", 30)]
        database = tmp_path / "data" / "trustlab" / "agent.sqlite"  # the agent's records, in the user's data folder
        assert database.exists() and list(tmp_path.glob("*.sqlite")) == []
        assert f"agent data   {database}   (no unfinished sessions to resume)" in out

        up.send_signal(signal.SIGINT)
        assert up.wait(timeout=60) == 0
        assert log.read_text().rstrip().endswith("stopped.")
    assert_nothing_left(ports, pids)


def test_up_says_how_many_unfinished_sessions_it_resumes(tmp_path):
    ports = free_ports()
    agent = f"http://127.0.0.1:{ports['agent']}"
    with trustlab_up(tmp_path, ports) as (up, _):
        for seed in (1, 2):
            httpx.post(f"{agent}/sessions", json={"iterations": 100_000, "seed": seed}).raise_for_status()
        up.send_signal(signal.SIGINT)
        assert up.wait(timeout=60) == 0
    with trustlab_up(tmp_path, ports) as (up, log):
        assert "(resuming 2 unfinished session(s): `trustlab sessions` lists them" in log.read_text()
        for s in httpx.get(f"{agent}/sessions").json():
            httpx.post(f"{agent}/sessions/{s['id']}/cancel").raise_for_status()
        up.send_signal(signal.SIGINT)
        assert up.wait(timeout=60) == 0
    with trustlab_up(tmp_path, ports) as (up, log):
        assert "(no unfinished sessions to resume)" in log.read_text()
        up.send_signal(signal.SIGINT)
        assert up.wait(timeout=60) == 0


def test_sigterm_stops_every_service(tmp_path):
    ports = free_ports()
    with trustlab_up(tmp_path, ports) as (up, log):
        pids = children(up.pid)
        assert len(pids) == 4
        up.send_signal(signal.SIGTERM)
        assert up.wait(timeout=60) == 0
    assert_nothing_left(ports, pids)


def test_a_service_that_dies_takes_the_others_down_with_a_message(tmp_path):
    ports = free_ports()
    with trustlab_up(tmp_path, ports) as (up, log):
        pids = children(up.pid)
        memory = next(p for p in pids if b"memory" in Path(f"/proc/{p}/cmdline").read_bytes().split(b"\0"))
        os.kill(memory, signal.SIGKILL)
        assert up.wait(timeout=60) == 1
        assert "memory (exit code -9) stopped" in log.read_text()
    assert_nothing_left(ports, pids)


def test_a_taken_port_is_named_and_nothing_starts(tmp_path):
    ports = free_ports()
    with socket.socket() as squatter:
        squatter.bind(("127.0.0.1", ports["screen"]))
        squatter.listen()
        up = subprocess.run([*TRUSTLAB, "up"], cwd=tmp_path, env=environment(ports, tmp_path), capture_output=True,
                            text=True, timeout=120)
    assert up.returncode == 1
    assert f"port {ports['screen']} (screen) on 127.0.0.1: another program listens there" in up.stderr
    assert URL_ENV["screen"] in up.stderr  # how to move it
    assert serving(ports) == []


def test_experiment_starts_the_services_itself_when_none_answers(tmp_path):
    """`make experiment` on a fresh machine: the same launcher, on the configured ports, then gone."""
    ports = free_ports()
    exp = subprocess.run([*TRUSTLAB, "experiment", "--runs", "1", "--iterations", "20", "--instructors",
                          "reliable", "--out", str(tmp_path / "results")], cwd=tmp_path, env=environment(ports),
                         capture_output=True, text=True, timeout=600)
    assert exp.returncode == 0, exp.stdout + exp.stderr
    assert "no services answer: starting" in exp.stdout
    summary = json.loads((tmp_path / "results" / "summary.json").read_text())
    assert summary["trusted"] == "reliable"
    assert (tmp_path / "results" / "agent.sqlite").exists()  # its services ran with its own database
    assert_nothing_left(ports, [])


def test_ports_come_from_the_url_variables_else_design(monkeypatch):
    for var in URL_ENV.values():
        monkeypatch.delenv(var, raising=False)
    assert configured_ports() == {"memory": 8001, "screen": 8003, "instructors": 8002, "agent": 8004}
    monkeypatch.setenv(URL_ENV["agent"], "http://127.0.0.1:9104")
    monkeypatch.setenv(URL_ENV["memory"], "http://memory")  # no port: DESIGN's
    assert configured_ports() == {"memory": 8001, "screen": 8003, "instructors": 8002, "agent": 9104}
    assert Launcher().urls["agent"] == "http://127.0.0.1:9104"
    assert Launcher(ports={"agent": 9200}).ports["agent"] == 9200  # explicit ports win
    for bad in ("localhost:9000", "http://127.0.0.1:notaport", "ftp://host:21"):
        monkeypatch.setenv(URL_ENV["screen"], bad)
        with pytest.raises(LaunchError, match="TRUSTLAB_SCREEN_URL"):
            configured_ports()


def test_a_service_failing_at_start_is_reported_with_its_output(tmp_path):
    launcher = Launcher(ports=free_ports(), env={"TRUSTLAB_MEMORY_ORDER": "7"}, log=None)
    with pytest.raises(LaunchError, match=r"memory service exited with code 1 while starting") as err:
        launcher.start(["memory"])
    assert "order" in str(err.value)  # the settings error, from the service's own output
    assert launcher.processes == {}


def test_cancel_while_starting_stops_what_was_started(tmp_path):
    ports = free_ports()
    cancel = threading.Event()
    cancel.set()
    launcher = Launcher(ports=ports, env={"TRUSTLAB_AGENT_DB": str(tmp_path / "agent.sqlite")}, log=None)
    with pytest.raises(LaunchCancelled):
        launcher.start(cancel=cancel)
    assert launcher.processes == {}
    assert_nothing_left(ports, [])
