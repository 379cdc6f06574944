"""Property-based fuzzing of every service's OpenAPI document with schemathesis (in-process, ASGI).

Each service's own document drives the generation: valid and invalid bodies, queries,
paths and headers. Every answer must be no 5xx, of a declared content type, conform to
the declared response schema (refusals included: ``ErrorBody``), and every 4xx must be
JSON with a ``detail`` that says what is wrong. The services a service calls (screen,
memory, instructors) run under uvicorn on loopback. Bounded: a fixed number of examples
per operation, derandomised, so a CI run is short and repeats.
"""

from __future__ import annotations

import contextlib

import pytest
import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import (
    content_type_conformance,
    negative_data_rejection,
    response_schema_conformance,
)

from servers import free_port, running_server
from services.agent.app import create_app as agent_app
from services.agent.settings import AgentSettings
from services.instructors.app import create_app as instructors_app
from services.instructors.settings import InstructorSettings
from services.memory.app import create_app as memory_app
from services.screen.app import create_app as screen_app

EXAMPLES = 40
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=True, database=None,
                suppress_health_check=list(HealthCheck))


def refusals_say_what_is_wrong(ctx, response, case) -> None:
    """A 4xx is JSON ``{"detail": "<a readable line>", ...}`` (DESIGN: never a bare refusal)."""
    if 400 <= response.status_code < 500:
        body = response.json()
        assert isinstance(body, dict) and isinstance(body.get("detail"), str) and body["detail"].strip(), (
            f"{response.status_code} without a readable detail: {response.text[:200]}")


CHECKS = [not_a_server_error, content_type_conformance, response_schema_conformance,
          negative_data_rejection, refusals_say_what_is_wrong]


#: the services a service under test calls, on ports fixed now (the schemas load at import)
PORTS = {name: free_port() for name in ("screen", "memory", "instructors")}
URLS = {name: f"http://127.0.0.1:{port}" for name, port in PORTS.items()}


@pytest.fixture(scope="module", autouse=True)
def backends():
    """Real screen, memory and instructors on loopback: what the instructors and the agent call."""
    apps = {"screen": screen_app(), "memory": memory_app(),
            "instructors": instructors_app(InstructorSettings(screen_url=URLS["screen"], human_timeout=0.2))}
    with contextlib.ExitStack() as stack:
        for name, app in apps.items():
            stack.enter_context(running_server(app, port=PORTS[name]))
        yield URLS


def _schema(app):
    # server-sent event streams never end by themselves: they are tested where they are made
    return schemathesis.openapi.from_asgi("/openapi.json", app).exclude(path_regex=r"/events$")


memory = _schema(memory_app())
screen = _schema(screen_app())
instructors = _schema(instructors_app(InstructorSettings(screen_url=URLS["screen"], human_timeout=0.2)))
# one session steps at a time, and a lost service fails it fast: the fuzzer starts many
agent = _schema(agent_app(AgentSettings(db=":memory:", memory_url=URLS["memory"], screen_url=URLS["screen"],
                                        instructors_url=URLS["instructors"], max_concurrent=1, retry_for=1)))


#: body field -> (cap, the schema's maximum): a valid value above the cap is lowered to it
BOUNDS = {"iterations": (3, 1_000_000), "runs": (1, 1000)}


def _bounded(case) -> None:
    """Sessions the fuzzer starts stay short; a value's validity is left as generated."""
    if isinstance(case.body, dict):
        for key, (cap, maximum) in BOUNDS.items():
            value = case.body.get(key)
            if type(value) is int and cap < value <= maximum:
                case.body[key] = cap


@memory.parametrize()
@FUZZ
def test_memory_api(case):
    case.call_and_validate(checks=CHECKS)


@screen.parametrize()
@FUZZ
def test_screen_api(case):
    case.call_and_validate(checks=CHECKS)


@instructors.parametrize()
@FUZZ
def test_instructors_api(case):
    case.call_and_validate(checks=CHECKS)


@agent.parametrize()
@FUZZ
def test_agent_api(case):
    _bounded(case)
    case.call_and_validate(checks=CHECKS)
