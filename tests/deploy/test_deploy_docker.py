"""Compose for real: an engine, the image on a local base, the system in containers.

Follows DOCKER.md through tests/deploy/docker-engine.sh (which a person can run too):
the engine is started if none answers (and stopped again), the base image is built
once with debootstrap and kept, the project image is built on it, then
docker-compose.host.yml brings the four services up, they pass their healthchecks,
a short experiment runs in the `experiment` container and writes summary.json to a
mounted folder. Skipped only where no engine can start. Deselect with -m "not docker".
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest
import yaml
from deploy_compose import FILES, HOST, ROOT, load

from trustlab.launcher import ORDER, port_free

pytestmark = [pytest.mark.docker, pytest.mark.timeout(2700)]

SCRIPT = Path(__file__).with_name("docker-engine.sh")
BASE_IMAGE = "local/python-base:bookworm"
PROJECT = "trustlab-deploy-test"
IMAGE = load(HOST)["services"]["memory"]["image"]
PORTS = {"memory": 8001, "instructors": 8002, "screen": 8003, "agent": 8004}
CANNOT = 3  #: the script's exit code for "no engine can start here"


def script(*args: str, timeout: float) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", str(SCRIPT), *args], capture_output=True, text=True, timeout=timeout)


def run(cmd: list[str], env: dict[str, str] | None = None, timeout: float = 600) -> subprocess.CompletedProcess:
    done = subprocess.run(cmd, cwd=ROOT, env={**os.environ, **(env or {})}, capture_output=True, text=True,
                          timeout=timeout)
    assert done.returncode == 0, f"{' '.join(cmd)} failed:\n{done.stdout}\n{done.stderr}"
    return done


def wait_for(condition, what: str, timeout: float) -> None:
    """A deadline against hanging, not a timed assertion."""
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"gave up waiting for {what}")
        time.sleep(1)


def timed(label: str, timings: dict[str, float], fn, *args, **kw):
    start = time.monotonic()
    result = fn(*args, **kw)
    timings[label] = time.monotonic() - start
    print(f"deploy: {label} took {timings[label]:.0f} s", file=sys.stderr)
    return result


@pytest.fixture(scope="module")
def compose_cli():
    if sys.platform != "linux":
        pytest.skip("the engine recipe (DOCKER.md) is for Linux")
    done = script("install", timeout=900)
    if done.returncode == CANNOT:
        pytest.skip(done.stderr.strip())
    assert done.returncode == 0, done.stderr


@pytest.fixture(scope="module")
def engine(compose_cli):
    done = script("start", timeout=900)
    if done.returncode == CANNOT:
        pytest.skip(done.stderr.strip())
    assert done.returncode == 0, done.stderr
    started = done.stdout.strip()  # the daemon's PID when this test started it
    try:
        yield
    finally:
        if started:
            stopped = script("stop", started, timeout=120)
            assert stopped.returncode == 0, stopped.stderr


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """A host folder for the experiment container, writable by the image's user (uid 1000)."""
    path = tmp_path_factory.mktemp("compose-results")
    if os.geteuid() == 0:
        os.chown(path, 1000, 1000)
    else:
        path.chmod(0o777)
    return path


@pytest.fixture(scope="module")
def system(engine, results):
    """docker-compose.host.yml up, every service healthy; down (volumes too) afterwards."""
    env = {"BASE": BASE_IMAGE, "TRUSTLAB_RESULTS": str(results)}
    compose = ["docker-compose", "-f", str(HOST), "-p", PROJECT]
    timings: dict[str, float] = {}

    base = timed("base image", timings, script, "base", BASE_IMAGE, timeout=1200)
    assert base.returncode == 0, base.stderr
    previous = subprocess.run(["docker", "image", "inspect", "-f", "{{.Id}}", IMAGE], capture_output=True, text=True)
    timed("image build", timings, run, [*compose, "build"], env, timeout=2400)
    built = run(["docker", "image", "inspect", "-f", "{{.Id}}", IMAGE]).stdout.strip()
    if previous.returncode == 0 and previous.stdout.strip() != built:  # the old build, now untagged: GBs on vfs
        subprocess.run(["docker", "rmi", previous.stdout.strip()], capture_output=True)

    def ports_free() -> bool:
        return all(port_free("127.0.0.1", p) for p in PORTS.values())
    # other work on this machine may hold DESIGN's ports for a while: wait for them
    wait_for(ports_free, f"ports {sorted(PORTS.values())} to be free (something else listens there)", 300)
    try:
        timed("compose up", timings, run, [*compose, "up", "-d"], env, timeout=900)
        ids = {name: run([*compose, "ps", "-q", name], env).stdout.strip() for name in ORDER}

        def status(name: str) -> str:
            return run(["docker", "inspect", "-f", "{{.State.Health.Status}}", ids[name]]).stdout.strip()

        def all_healthy() -> bool:
            states = {name: status(name) for name in ORDER}
            sick = [n for n, s in states.items() if s == "unhealthy"]
            assert not sick, f"unhealthy: {sick}\n" + run([*compose, "logs", "--tail", "30"], env).stdout
            return all(s == "healthy" for s in states.values())

        timed("healthy", timings, wait_for, all_healthy, "every healthcheck to pass", 600)
        yield {"compose": compose, "env": env, "ids": ids, "status": status, "timings": timings}
    finally:
        timed("compose down", timings, run, [*compose, "down", "-v", "--remove-orphans"], env, timeout=600)
        left = run(["docker", "ps", "-aq", "--filter", f"label=com.docker.compose.project={PROJECT}"])
        assert left.stdout.strip() == "", "containers left behind"


def test_compose_reads_both_files_as_the_tests_do(compose_cli):
    """`docker-compose config` (the real parser: merge keys, interpolation) agrees with deploy_compose.load."""
    env = {"BASE": BASE_IMAGE, "TRUSTLAB_AGENT_ROBOT": "tcp://192.168.1.20:9559", "TRUSTLAB_HOST": "0.0.0.0"}
    for path in FILES.values():
        config = yaml.safe_load(run(["docker-compose", "-f", str(path), "config"], env).stdout)["services"]
        ours = load(path, env)["services"]
        assert set(config) == set(ours)
        for name, svc in ours.items():
            for key in ("command", "entrypoint"):
                if key in svc:
                    assert [str(a) for a in config[name][key]] == svc[key], (path.name, name, key)
            assert config[name]["environment"] == {k: str(v) for k, v in svc["environment"].items()}
            assert config[name]["build"]["args"] == {"BASE": BASE_IMAGE}
            if "healthcheck" in svc:
                assert config[name]["healthcheck"]["test"] == svc["healthcheck"]["test"]
            assert config[name].get("network_mode") == svc.get("network_mode")


def test_the_system_runs_a_session_in_containers(system, results):
    compose, env, ids = system["compose"], system["env"], system["ids"]
    for port in PORTS.values():  # on the host's network, at DESIGN's ports
        assert httpx.get(f"http://127.0.0.1:{port}/healthz", timeout=10).status_code == 200
    user = run(["docker", "exec", ids["agent"], "id", "-u"]).stdout.strip()
    assert user == "1000"  # not root

    exp = timed("experiment", system["timings"], run,
                [*compose, "run", "--rm", "-T", "experiment", "--runs", "1", "--iterations", "30",
                 "--instructors", "reliable,random", "--out", "results/deploy-test"], env, timeout=900)
    assert "using the running services" in exp.stdout
    out = results / "deploy-test"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["trusted"] in ("reliable", "random")
    assert set(summary["instructors"]) == {"reliable", "random"}
    for s in summary["instructors"].values():
        assert len(s["final_rewards"]) == 1 and s["avg"] == s["final_rewards"][0]
    assert (out / "report.md").exists()
    assert (out / "summary.json").stat().st_uid == 1000  # written by the image's user

    def sessions() -> list:
        return sorted((s["instructor"], s["status"], s["steps_done"])
                      for s in httpx.get("http://127.0.0.1:8004/sessions", timeout=10).json())

    assert sessions() == [("random", "done", 30), ("reliable", "done", 30)]

    # the agent's records live on its volume: a new agent container still has them
    timed("agent recreated", system["timings"], run,
          [*compose, "up", "-d", "--no-deps", "--force-recreate", "agent"], env, timeout=600)
    ids["agent"] = run([*compose, "ps", "-q", "agent"], env).stdout.strip()
    wait_for(lambda: system["status"]("agent") == "healthy", "the new agent container to be healthy", 300)
    assert sessions() == [("random", "done", 30), ("reliable", "done", 30)]

    # restart: unless-stopped brings back a service whose process ended
    run(["docker", "exec", ids["memory"], "python", "-c", "import os, signal; os.kill(1, signal.SIGTERM)"])
    wait_for(lambda: int(run(["docker", "inspect", "-f", "{{.RestartCount}}", ids["memory"]]).stdout) >= 1,
             "memory to be restarted", 300)
    wait_for(lambda: system["status"]("memory") == "healthy", "the restarted memory service to be healthy", 300)
