"""``--perception`` reaches the memory the runs recall with, whatever the transport, and the
results name the perception that ran (as that memory reported it)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import httpx
import pytest
from servers import loopback_system
from test_experiment import assert_nothing_listens, services_on_free_ports

from domain.sarsa import LearnerParams
from services.memory.settings import DEFAULT_PERCEPTION

RUN = ["--runs", "1", "--iterations", "8", "--instructors", "reliable", "--seed", "3"]
STUDY = {"profile": "study", "crop": "fixed", "resize": "linear", "threshold": 125, "order": 2, "energy": "study"}
CLEAN = {"profile": "clean", "crop": "screen", "resize": "area", "threshold": "otsu", "order": 3, "energy": "flips",
         "window": None}
#: the environment without a perception of its own (a developer's shell may set one)
BARE = {k: v for k, v in os.environ.items() if not k.startswith("TRUSTLAB_MEMORY_")}


def experiment(out, *args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "trustlab", "experiment", *RUN, "--out", str(out), *args],
                          env=BARE if env is None else env, capture_output=True, text=True, timeout=300)


def steps(out) -> list[dict]:
    return [json.loads(line) for line in (out / "runs" / "reliable" / "run_0.steps.jsonl").read_text().splitlines()]


def ran(out) -> dict:
    """The perception summary.json names, checked against what report.md says."""
    perception = json.loads((out / "summary.json").read_text())["perception"]
    report = (out / "report.md").read_text()
    assert f"Perception: profile `{perception['profile']}`" in report
    assert f"order {perception['order']}, energy rule `{perception['energy']}`" in report
    return perception


def test_the_flag_and_the_variable_reach_the_memory_of_the_core_and_the_in_process_apps(tmp_path):
    results = {}
    for name, args, env in (
        ("core study", ["--transport", "core", "--perception", "study"], None),
        ("inprocess study", ["--transport", "inprocess", "--perception", "study"], None),
        ("core clean", ["--transport", "core", "--perception", "clean"], None),
        ("core default", ["--transport", "core"], None),
        ("core variable", ["--transport", "core"], BARE | {"TRUSTLAB_MEMORY_PERCEPTION": "study"}),
        ("core flag over variable", ["--transport", "core", "--perception", "clean"],
         BARE | {"TRUSTLAB_MEMORY_PERCEPTION": "study"}),
    ):
        out = tmp_path / name.replace(" ", "-")
        r = experiment(out, *args, env=env)
        assert r.returncode == 0, (name, r.stdout + r.stderr)
        results[name] = (ran(out), steps(out))
    study, study_steps = results["core study"]
    assert study.items() >= STUDY.items() and study["window"] >= 1
    assert results["core clean"][0] == CLEAN
    assert results["core default"] == results[f"core {DEFAULT_PERCEPTION}"]  # no flag, no variable
    # the profile changes the memory's answers: the same seed's energies differ
    clean_steps = results["core clean"][1]
    assert [s["energy_next"] for s in study_steps] != [s["energy_next"] for s in clean_steps]
    # the same records whichever way the profile was given, and on either transport
    for name in ("inprocess study", "core variable"):
        assert results[name] == (study, study_steps), name
    assert results["core flag over variable"] == results["core clean"]
    # worker processes build their memories with the profile too
    out = tmp_path / "workers"
    r = subprocess.run([sys.executable, "-m", "trustlab", "experiment", "--runs", "1", "--iterations", "8",
                        "--instructors", "reliable,random", "--seed", "3", "--out", str(out), "--transport", "core",
                        "--workers", "2", "--perception", "study"], env=BARE, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert ran(out) == study and steps(out) == study_steps
    # and each step holds its TD error after the update: (1 - mu) td_error off a self-loop
    mu = LearnerParams().mu
    for s in study_steps:
        if (s["state"], s["action"]) != (s["next_state"], s["next_action"]):
            assert s["td_error_after"] == pytest.approx((1 - mu) * s["td_error"])
    run = json.loads((tmp_path / "core-study" / "runs" / "reliable" / "run_0.json").read_text())
    assert run["td_errors_after"] == [s["td_error_after"] for s in study_steps]


def test_over_http_the_services_it_starts_run_the_profile(tmp_path):
    ports, env = services_on_free_ports()
    out = tmp_path / "out"
    r = experiment(out, "--perception", "study", env={k: v for k, v in env.items() if k in BARE or "_URL" in k})
    assert r.returncode == 0, r.stdout + r.stderr
    assert "starting memory, screen, instructors and agent" in r.stdout
    assert ran(out).items() >= STUDY.items()
    assert_nothing_listens(ports)


def test_over_http_a_running_memory_of_another_profile_is_refused(tmp_path):
    other = "study" if DEFAULT_PERCEPTION == "clean" else "clean"
    with loopback_system(db=tmp_path / "agent.sqlite") as urls:  # a memory of the default profile
        env = BARE | {f"TRUSTLAB_{name.upper()}_URL": url for name, url in urls.items()}
        for extra in ([], ["--detach"]):
            r = experiment(tmp_path / "out", "--perception", other, *extra, env=env)
            assert r.returncode == 1, r.stdout + r.stderr
            assert (f"--perception {other}: the memory service running at {urls['memory']} runs the "
                    f"{DEFAULT_PERCEPTION!r} profile") in " ".join(r.stderr.split()), r.stderr
            assert f"TRUSTLAB_MEMORY_PERCEPTION={other}" in r.stderr and "Traceback" not in r.stderr
        assert not httpx.get(f"{urls['agent']}/sessions").json()  # nothing was posted
        # the profile it does run is taken
        r = experiment(tmp_path / "same", "--perception", DEFAULT_PERCEPTION, env=env)
        assert r.returncode == 0, r.stdout + r.stderr
        assert ran(tmp_path / "same")["profile"] == DEFAULT_PERCEPTION


def test_a_bad_profile_is_refused_before_anything_starts(tmp_path):
    for command in (["experiment", "--transport", "core"], ["up"], ["serve", "memory"]):
        r = subprocess.run([sys.executable, "-m", "trustlab", *command, "--perception", "fuzzy"], env=BARE,
                           capture_output=True, text=True, timeout=60)
        assert r.returncode == 2 and "--perception must be" in r.stderr and "'fuzzy'" in r.stderr, command


def test_up_starts_the_memory_with_the_profile(tmp_path):
    ports, env = services_on_free_ports()
    env = {k: v for k, v in env.items() if k in BARE or "_URL" in k} | {"TRUSTLAB_AGENT_DB": str(tmp_path / "a.db")}
    log = tmp_path / "up.log"
    with log.open("w") as out:
        proc = subprocess.Popen([sys.executable, "-m", "trustlab", "up", "--perception", "study"], env=env,
                                stdout=out, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while "Ctrl-C stops them all" not in log.read_text():  # up has announced the services
            assert proc.poll() is None and time.monotonic() < deadline, log.read_text()
            time.sleep(0.2)
        memory = f"http://127.0.0.1:{ports['memory']}"
        health = httpx.get(f"{memory}/healthz", timeout=5).json()
        assert health["perception"] == "study" and health["pipeline"].items() >= STUDY.items()
        info = httpx.get(f"{memory}/memories", timeout=5).json()
        assert info["perception"] == "study" and info["pipeline"] == health["pipeline"]
        assert "perception   study (order 2, energy rule study;" in log.read_text()
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=60)
    assert_nothing_listens(ports)
