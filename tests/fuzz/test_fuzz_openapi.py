"""Every service's OpenAPI document, fuzzed by schemathesis' own CLI with all its checks.

``schemathesis run URL/openapi.json --checks all`` against each service on loopback (real
uvicorn servers, the token set, so the guarded routes are fuzzed with it and without):
every phase (examples, coverage, fuzzing, stateful), every check, and ours
(``schemathesis_hooks.py``: a refusal says what is wrong). Any finding fails the test,
with schemathesis' report, but those ``schemathesis_hooks.BEYOND_THE_DOCUMENT`` lists: each
a refusal of a rule no schema can state, on its operations, with the reason. Bounded: a fixed seed, a few examples per operation, each event
stream read to its first event (``schemathesis.toml``), and the agent's sessions capped to a
few steps, in a database of the test's own.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import threading
from pathlib import Path

import httpx
import pytest
from servers import free_port, running_server

from services.agent.app import create_app as agent_app
from services.agent.settings import AgentSettings
from services.common.auth import TOKEN_ENV
from services.instructors.app import create_app as instructors_app
from services.instructors.settings import InstructorSettings
from services.memory.app import create_app as memory_app
from services.screen.app import create_app as screen_app

HERE = Path(__file__).parent
SCHEMATHESIS = Path(sys.executable).with_name("schemathesis")
TOKEN = "fuzzing-token"
SEED = 1
#: test cases per operation and phase (schemathesis' --max-examples)
EXAMPLES = 10


#: each service under test, and the services it calls (started first)
NEEDS = {"memory": ("memory",), "screen": ("screen",), "instructors": ("screen", "memory", "instructors"),
         "agent": ("screen", "memory", "instructors", "agent")}


@pytest.fixture
def system(service, tmp_path):
    """``service`` and those it calls on loopback, guarded by a token, fresh for each run (the
    memory's stored set the scene's; the agent's database a new file, its sessions stopped after)."""
    ports = {name: free_port() for name in NEEDS[service]}
    urls = {name: f"http://127.0.0.1:{port}" for name, port in ports.items()}
    makers = {
        "screen": lambda: screen_app(),
        "memory": lambda: memory_app(),
        "instructors": lambda: instructors_app(InstructorSettings(
            screen_url=urls["screen"], memory_url=urls["memory"], caregiver_db=tmp_path / "caregivers.sqlite",
            human_timeout=10)),
        # one session steps at a time, and a lost service fails it fast
        "agent": lambda: agent_app(AgentSettings(
            db=tmp_path / "agent.sqlite", memory_url=urls["memory"], screen_url=urls["screen"],
            instructors_url=urls["instructors"], max_concurrent=1, max_queued=100_000, retry_for=1)),
    }
    with pytest.MonkeyPatch.context() as env, contextlib.ExitStack() as stack:
        env.setenv(TOKEN_ENV, TOKEN)  # read by each app as it is made, and by its clients
        for name in NEEDS[service]:
            stack.enter_context(running_server(makers[name](), port=ports[name]))
        if "instructors" in urls:
            stack.enter_context(person_at_the_console(urls["instructors"]))
        yield urls


@contextlib.contextmanager
def person_at_the_console(url: str):
    """Someone who answers the human instructor's questions at once (with the robot's own cell),
    as a study's operator does: without one, each question ends in a 504 after the timeout."""
    stop = threading.Event()

    def answer() -> None:
        with httpx.Client(base_url=url, headers={"Authorization": f"Bearer {TOKEN}"}, timeout=5) as http:
            while not stop.wait(0.02):
                with contextlib.suppress(httpx.HTTPError):
                    for question in http.get("/console/pending").json()["pending"]:
                        http.post("/console/answer", json={"request": question["request"],
                                                           "next_state": question["state"]})

    thread = threading.Thread(target=answer, daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join(timeout=10)


def schemathesis_run(url: str, folder: Path) -> subprocess.CompletedProcess:
    """The CLI's run, in ``folder`` (where it keeps its cache of crashes: a fresh one each run)."""
    command = [str(SCHEMATHESIS), "--config-file", str(HERE / "schemathesis.toml"), "run", f"{url}/openapi.json",
               "--checks", "all", "--seed", str(SEED), "--max-examples", str(EXAMPLES),
               "--header", f"Authorization: Bearer {TOKEN}", "--generation-database", "none",
               "--no-color"]
    env = os.environ | {"SCHEMATHESIS_HOOKS": str(HERE / "schemathesis_hooks.py")}
    env.pop(TOKEN_ENV, None)
    return subprocess.run(command, capture_output=True, text=True, env=env, cwd=folder, timeout=600, check=False)


@pytest.mark.parametrize("service", ["memory", "screen", "instructors", "agent"])
def test_schemathesis_finds_nothing(system, service, tmp_path):
    result = schemathesis_run(system[service], tmp_path)
    lines = [line.strip() for line in result.stdout.splitlines()]
    summary = lines[-1].strip("= ") if lines else "(no output)"
    counts = [line for line in lines if line.endswith("generated") or " generated, " in line
              or line.startswith("Filtered:")]
    print(f"{service}: {summary} ({'; '.join(counts)})")
    # 1 on any failure or error (warnings, e.g. "mostly rejected", are advice: they are in its report)
    assert result.returncode == 0, f"schemathesis on the {service} service: {summary}\n{result.stdout[-30000:]}"
