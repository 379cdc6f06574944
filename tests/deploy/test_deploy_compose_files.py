"""The two compose files and the launcher describe the same system.

Read without an engine: services, commands, ports, variables, healthchecks, order of
start, volumes and the image they share (docker-compose itself reads them in
test_deploy_docker.py).
"""

import re
import subprocess
import sys

import pytest
import tomllib
from config_reference import COMPOSE, SHARED, settings
from deploy_compose import BRIDGE, FILES, HOST, ROOT, load, variables
from servers import free_port, running_server

from services.common.serve import SERVICES, URL_ENV
from services.memory.app import create_app as create_memory
from services.memory.settings import MemorySettings
from trustlab.experiment import ExperimentOptions
from trustlab.launcher import ORDER, Launcher, service_args

PORTS = {name: port for name, (_, port) in SERVICES.items()}


@pytest.fixture(autouse=True)
def _no_url_env(monkeypatch):
    """The launcher reads TRUSTLAB_*_URL: compare against DESIGN's ports, whatever the shell set."""
    for var in URL_ENV.values():
        monkeypatch.delenv(var, raising=False)


@pytest.fixture(scope="module")
def bridge():
    return load(BRIDGE)["services"]


@pytest.fixture(scope="module")
def host():
    return load(HOST)["services"]


def test_both_files_hold_the_four_services_and_the_experiment(bridge, host):
    assert set(ORDER) == set(SERVICES)
    assert set(bridge) == set(host) == set(ORDER) | {"experiment"}


def test_commands_are_the_launchers(bridge, host):
    launcher = Launcher(host="127.0.0.1")
    for name in ORDER:
        assert bridge[name]["command"] == service_args(name, "0.0.0.0", PORTS[name])
        assert host[name]["command"] == service_args(name, "127.0.0.1", PORTS[name])
        # what `trustlab up` runs: `python -m trustlab` + the same arguments
        assert launcher.command(name)[1:3] == ["-m", "trustlab"]
        assert launcher.command(name)[3:] == host[name]["command"]


def test_host_file_binds_the_address_given_by_env():
    services = load(HOST, {"TRUSTLAB_HOST": "0.0.0.0"})["services"]
    for name in ORDER:
        assert services[name]["command"] == service_args(name, "0.0.0.0", PORTS[name])


def test_bridge_publishes_each_port_host_file_uses_the_host_network(bridge, host):
    for name in ORDER:
        assert bridge[name]["ports"] == [f"{PORTS[name]}:{PORTS[name]}"]
        assert "network_mode" not in bridge[name]
        assert "ports" not in host[name]
    for name in host:
        assert host[name]["network_mode"] == "host"
        assert host[name]["build"]["network"] == "host"
    assert "ports" not in bridge["experiment"]


def test_healthchecks_are_identical_and_probe_the_launchers_healthz(bridge, host):
    for name in ORDER:
        check = bridge[name]["healthcheck"]
        assert check == host[name]["healthcheck"]
        assert check["test"][:3] == ["CMD", "python", "-c"]  # the image's own Python: slim images have no curl
        urls = re.findall(r"http://[^'\"]+", check["test"][3])
        assert urls == [f"{Launcher(host='127.0.0.1').urls[name]}/healthz"]


def test_the_healthcheck_command_passes_on_a_live_service_and_fails_on_a_dead_port(bridge):
    """The probe itself, run with this Python against a real service on a free port."""
    probe = bridge["memory"]["healthcheck"]["test"][3]
    with running_server(create_memory(MemorySettings())) as url:
        port = url.rsplit(":", 1)[1]
        alive = subprocess.run([sys.executable, "-c", probe.replace(":8001/", f":{port}/")], capture_output=True)
    dead = subprocess.run([sys.executable, "-c", probe.replace(":8001/", f":{free_port()}/")], capture_output=True)
    assert alive.returncode == 0, alive.stderr
    assert dead.returncode != 0


def test_environment_has_the_same_variables_and_the_launchers_urls(bridge, host):
    launcher_env = Launcher(host="127.0.0.1").environment()
    for name in bridge:
        assert set(bridge[name]["environment"]) == set(host[name]["environment"]), name
        for svc, var in URL_ENV.items():
            assert bridge[name]["environment"][var] == f"http://{svc}:{PORTS[svc]}"
            assert host[name]["environment"][var] == launcher_env[var]


def test_every_variable_is_a_setting_or_a_documented_one(bridge, host):
    known = {s.variable for s in settings()} | set(SHARED)
    for services in (bridge, host):
        for name, svc in services.items():
            for var in svc["environment"]:
                assert var in known, f"{name}: {var} is no setting and not in the configuration reference"
    for path in FILES.values():
        for var in variables(path):
            assert var in known | set(COMPOSE), f"{path.name} interpolates ${{{var}}}, undocumented"


def test_start_order_waits_for_health(bridge, host):
    for services in (bridge, host):
        deps = {name: svc.get("depends_on", {}) for name, svc in services.items()}
        assert set(deps["agent"]) == {"memory", "instructors", "screen"}
        assert set(deps["experiment"]) == set(ORDER)
        assert set(deps["instructors"]) == {"screen"}
        # the order the launcher starts them in respects every dependency
        for name in ORDER:
            assert all(ORDER.index(dep) < ORDER.index(name) for dep in deps[name]), name
        for name, d in deps.items():
            assert all(c == {"condition": "service_healthy"} for c in d.values()), name
    assert {n: s.get("depends_on") for n, s in bridge.items()} == {n: s.get("depends_on") for n, s in host.items()}


def test_services_restart_the_experiment_runs_once(bridge, host):
    for services in (bridge, host):
        for name in ORDER:
            assert services[name]["restart"] == "unless-stopped"
            assert "profiles" not in services[name]
        assert services["experiment"]["profiles"] == ["experiment"]
        assert services["experiment"]["restart"] == "no"
        assert services["experiment"]["entrypoint"][:2] == ["trustlab", "experiment"]


def test_agent_records_live_on_a_named_volume():
    for path in FILES.values():
        compose = load(path)
        agent = compose["services"]["agent"]
        db = agent["environment"]["TRUSTLAB_AGENT_DB"]
        mounts = dict(v.split(":")[::-1] for v in agent["volumes"])
        folder = db.rsplit("/", 1)[0]
        assert folder in mounts, f"{path.name}: {db} is not on a volume"
        assert mounts[folder] in compose["volumes"]


def test_robot_address_comes_from_the_environment():
    for path in FILES.values():
        default = load(path)["services"]
        assert default["agent"]["environment"]["TRUSTLAB_AGENT_ROBOT"] == "sim"
        pepper = load(path, {"TRUSTLAB_AGENT_ROBOT": "tcp://192.168.1.20:9559"})["services"]
        assert pepper["agent"]["environment"]["TRUSTLAB_AGENT_ROBOT"] == "tcp://192.168.1.20:9559"
        entry = pepper["experiment"]["entrypoint"]
        assert entry[entry.index("--robot") + 1] == "tcp://192.168.1.20:9559"


def test_experiment_writes_its_default_results_folder_to_a_mounted_host_folder():
    workdir = re.findall(r"^WORKDIR\s+(\S+)", (ROOT / "Dockerfile").read_text(), re.M)[-1]
    default_out = ExperimentOptions().out_dir()
    for path in FILES.values():
        mounts = load(path)["services"]["experiment"]["volumes"]
        assert mounts == [f"./results:{workdir}/{default_out.parts[0]}"]
        custom = load(path, {"TRUSTLAB_RESULTS": "/srv/trustlab"})["services"]["experiment"]["volumes"]
        assert custom == [f"/srv/trustlab:{workdir}/{default_out.parts[0]}"]


def test_one_image_built_from_the_dockerfile_on_a_chosen_base(bridge, host):
    for services in (bridge, host):
        assert {s["image"] for s in services.values()} == {"trustlab:latest"}
        assert {s["build"]["context"] for s in services.values()} == {"."}
        assert {s["build"]["args"]["BASE"] for s in services.values()} == {"python:3.11-slim"}
    local = load(HOST, {"BASE": "local/python-base:bookworm"})["services"]
    assert local["memory"]["build"]["args"]["BASE"] == "local/python-base:bookworm"

    dockerfile = (ROOT / "Dockerfile").read_text()
    lines = [ln for ln in dockerfile.splitlines() if ln and not ln.startswith("#")]
    assert lines[0] == "ARG BASE=python:3.11-slim"
    assert lines[1] == "FROM ${BASE}"
    users = re.findall(r"^USER\s+(\S+)", dockerfile, re.M)
    assert users and users[-1] not in ("root", "0"), "the image must run as a non-root user"
    assert re.search(r'^ENTRYPOINT \["trustlab"\]$', dockerfile, re.M)  # so compose's commands start at `serve`


def test_dockerignore_lets_in_only_what_the_build_needs():
    patterns = [ln for ln in (ROOT / ".dockerignore").read_text().splitlines() if ln and not ln.startswith("#")]
    assert patterns[0] == "*"
    allowed = {p[1:] for p in patterns if p.startswith("!")}
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    packages = {p.rstrip("*") for p in project["tool"]["setuptools"]["packages"]["find"]["include"]}
    assert allowed == {"pyproject.toml", project["project"]["readme"]} | packages
    assert all((ROOT / p).exists() for p in allowed)
