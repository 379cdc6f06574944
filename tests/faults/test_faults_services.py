"""A service killed mid-session (SIGKILL), each one its own process: the session waits, then goes on.

Restarted on the same port, the session pauses and continues; its records hold every
step exactly once and are the very records of a session nothing happened to. Down for
longer than the agent's retry limit, the session fails with the service named, its
steps kept, and ``POST /sessions/{id}/resume`` finishes it once the service is back.
"""

from __future__ import annotations

import pytest
from agent.test_session_http import check_records

from .conftest import BODY
from .processes import wait_for, wait_steps, without_frames

SERVICES = ("memory", "screen", "instructors")
#: what the paused session's error names for each lost service
NAMED = {"memory": "memory service", "screen": "screen", "instructors": "instructors"}


@pytest.mark.parametrize("name", SERVICES)
def test_killed_service_restarted_the_session_pauses_and_continues(system, patient, reference, name):
    session_id = patient.post("/sessions", json=BODY).json()["id"]
    wait_steps(patient, session_id, 15)
    with system.down(name):
        paused = wait_for(patient, session_id, ("paused", "failed", "done"))
    assert paused["status"] == "paused", paused
    assert NAMED[name] in paused["error"] and "waiting for" in paused["error"], paused["error"]
    info = wait_for(patient, session_id, ("done", "failed"))
    assert info["status"] == "done" and info["error"] is None, info
    steps = patient.get(f"/sessions/{session_id}/steps").json()
    check_records(steps, BODY["iterations"])
    assert without_frames(steps) == without_frames(reference)


@pytest.mark.parametrize("name", SERVICES)
def test_service_down_past_the_limit_fails_the_session_which_resumes_later(system, hasty, reference, name):
    http, _ = hasty
    session_id = http.post("/sessions", json=BODY).json()["id"]
    wait_steps(http, session_id, 15)
    with system.down(name):
        failed = wait_for(http, session_id, ("failed", "done"))
        kept = http.get(f"/sessions/{session_id}/steps").json()
    assert failed["status"] == "failed", failed
    assert NAMED[name] in failed["error"], failed["error"]
    assert 15 <= failed["steps_done"] < BODY["iterations"]
    check_records(kept, failed["steps_done"])
    assert without_frames(kept) == without_frames(reference[: len(kept)])
    resumed = http.post(f"/sessions/{session_id}/resume")
    assert resumed.status_code == 200 and resumed.json()["status"] in ("running", "paused", "done"), resumed.text
    info = wait_for(http, session_id, ("done", "failed"))
    assert info["status"] == "done", info
    steps = http.get(f"/sessions/{session_id}/steps").json()
    check_records(steps, BODY["iterations"])
    assert without_frames(steps) == without_frames(reference)
