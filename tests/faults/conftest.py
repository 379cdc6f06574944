"""One system of real processes for the fault tests, and the record of an uninterrupted session."""

from __future__ import annotations

import httpx
import pytest
from agent.test_session_http import check_records

from .processes import System, wait_for

#: the session every fault interrupts (and its uninterrupted reference)
BODY = {"instructor": "less-reliable", "iterations": 50, "seed": 21}
#: how long the patient agent waits for a lost service: far longer than a restart takes
PATIENT = 60.0
#: the hasty agent's limit: a service down longer than this fails its sessions
HASTY = 3.0


@pytest.fixture(scope="module")
def system(tmp_path_factory):
    system = System(tmp_path_factory.mktemp("faults"), retry_for=PATIENT)
    try:
        yield system.start()
    finally:
        system.stop()


@pytest.fixture(scope="module")
def patient(system):
    """A client of the system's agent (waits up to a minute for a lost service)."""
    with httpx.Client(base_url=system.urls["agent"], timeout=30) as http:
        yield http


@pytest.fixture(scope="module")
def hasty(system):
    """A client of a second agent on the same services that gives up after 3 s."""
    launcher = system.another_agent("hasty", retry_for=HASTY)
    try:
        with httpx.Client(base_url=launcher.urls["agent"], timeout=30) as http:
            yield http, launcher
    finally:
        launcher.stop()


@pytest.fixture(scope="module")
def reference(patient):
    """The steps of BODY's session run with nothing going wrong."""
    session_id = patient.post("/sessions", json=BODY).json()["id"]
    assert wait_for(patient, session_id, ("done", "failed"))["status"] == "done"
    steps = patient.get(f"/sessions/{session_id}/steps").json()
    check_records(steps, BODY["iterations"])
    return steps
