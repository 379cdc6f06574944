"""The agent's work under the user's control, over real loopback HTTP: the queue, cancel, limits.

One slot and room for two waiting sessions: the first session steps, the next two show
``queued`` with their places, a fourth is refused (503) until the queue drains; a request
for more steps than TRUSTLAB_AGENT_MAX_STEPS is refused (413) naming the limit; a cancelled
session keeps its steps, frees its slot and is never resumed.
"""

from __future__ import annotations

import time

import httpx
import pytest
from servers import running_server

from services.agent.app import create_app
from services.agent.settings import AgentSettings

from .test_session_http import check_records

LONG = {"instructor": "reliable", "iterations": 20_000, "seed": 3}
MAX_STEPS = 100_000


@pytest.fixture()
def agent(services, tmp_path):
    settings = AgentSettings(db=tmp_path / "agent.sqlite", memory_url=services["memory"],
                             screen_url=services["screen"], instructors_url=services["instructors"],
                             max_concurrent=1, max_queued=2, max_steps=MAX_STEPS)
    with running_server(create_app(settings)) as url:
        with httpx.Client(base_url=url, timeout=60) as client:
            yield client


def wait_until(http: httpx.Client, session_id: str, done, timeout: float = 120) -> dict:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        info = http.get(f"/sessions/{session_id}").json()
        if done(info):
            return info
        time.sleep(0.05)
    raise AssertionError(f"session {session_id}: gave up waiting, last {info}")


def test_queued_sessions_show_their_place_and_a_full_queue_refuses_new_work(agent):
    first = agent.post("/sessions", json=LONG)
    assert first.status_code == 201 and first.json()["status"] == "running", first.text
    a = first.json()["id"]
    b, c = (agent.post("/sessions", json=LONG | {"seed": s}).json() for s in (4, 5))
    assert b["status"] == c["status"] == "queued"
    assert agent.get(f"/sessions/{b['id']}").json()["queue_position"] == 1
    assert agent.get(f"/sessions/{c['id']}").json()["queue_position"] == 2
    assert agent.get(f"/sessions/{a}").json()["queue_position"] is None
    # a session that exists but is not done has no record yet (409), one that does not exist 404
    for session_id, status in ((a, "running"), (b["id"], "queued")):
        early = agent.get(f"/sessions/{session_id}/record")
        assert early.status_code == 409 and f"has not finished ({status}" in early.json()["detail"], early.text
    assert agent.get("/sessions/nope/record").status_code == 404
    health = agent.get("/healthz").json()
    assert (health["sessions_running"], health["sessions_queued"]) == (1, 2)

    refused = agent.post("/sessions", json=LONG | {"seed": 6})
    assert refused.status_code == 503, refused.text
    assert "TRUSTLAB_AGENT_MAX_QUEUED" in refused.json()["detail"] and "2 session(s) wait" in refused.json()["detail"]
    assert len(agent.get("/sessions").json()) == 3  # nothing was created

    # the first in the queue cancelled: the other moves up; the listing filters by status
    cancelled = agent.post(f"/sessions/{b['id']}/cancel")
    assert cancelled.status_code == 200 and cancelled.json()["status"] == "cancelled", cancelled.text
    assert cancelled.json()["steps_done"] == 0
    assert agent.get(f"/sessions/{c['id']}").json()["queue_position"] == 1
    assert [s["id"] for s in agent.get("/sessions", params={"status": "queued"}).json()] == [c["id"]]
    assert agent.get("/sessions", params={"status": "stuck"}).status_code == 422

    # the stepping one cancelled: its steps are kept, and its slot goes to the queued one
    wait_until(agent, a, lambda s: s["steps_done"] >= 5)
    stopped = agent.post(f"/sessions/{a}/cancel").json()
    assert stopped["status"] == "cancelled" and 5 <= stopped["steps_done"] < LONG["iterations"]
    steps = agent.get(f"/sessions/{a}/steps").json()
    check_records(steps, stopped["steps_done"])
    assert wait_until(agent, c["id"], lambda s: s["status"] != "queued")["status"] == "running"
    assert agent.get(f"/sessions/{a}").json()["steps_done"] == stopped["steps_done"]  # it stays stopped

    again = agent.post(f"/sessions/{a}/cancel")
    assert again.status_code == 200 and again.json()["status"] == "cancelled"
    resumed = agent.post(f"/sessions/{a}/resume")
    assert resumed.status_code == 409 and "cancelled" in resumed.json()["detail"]
    assert agent.post("/sessions/nope/cancel").status_code == 404
    assert agent.post(f"/sessions/{c['id']}/cancel").json()["status"] == "cancelled"
    health = agent.get("/healthz").json()
    assert (health["sessions_running"], health["sessions_queued"]) == (0, 0)


def test_an_experiment_reports_its_sessions_by_status_and_cancels_as_one(agent):
    r = agent.post("/experiments", json={"instructors": ["reliable", "random"], "runs": 1, "iterations": 20_000,
                                         "seed": 2})
    assert r.status_code == 201, r.text
    info = r.json()
    assert info["counts"] == {"queued": 1, "running": 1, "paused": 0, "done": 0, "failed": 0, "cancelled": 0}
    assert [s["queue_position"] for s in info["sessions"]] == [None, 1]
    first = info["sessions"][0]["id"]
    wait_until(agent, first, lambda s: s["steps_done"] >= 3)
    cancelled = agent.post(f"/experiments/{info['id']}/cancel")
    assert cancelled.status_code == 200, cancelled.text
    info = cancelled.json()
    assert info["status"] == "cancelled" and info["counts"]["cancelled"] == 2
    for s in info["sessions"]:
        assert len(agent.get(f"/sessions/{s['id']}/steps").json()) == s["steps_done"]
    assert info["sessions"][0]["steps_done"] >= 3 and info["sessions"][1]["steps_done"] == 0
    assert agent.get(f"/experiments/{info['id']}").json()["status"] == "cancelled"
    assert agent.post("/experiments/nope/cancel").status_code == 404


def test_a_request_for_too_many_steps_is_refused_naming_the_limit(agent):
    huge = agent.post("/experiments", json={"runs": 1000, "iterations": 1_000_000})
    assert huge.status_code == 413, huge.text
    detail = huge.json()["detail"]
    assert "TRUSTLAB_AGENT_MAX_STEPS" in detail and f"{MAX_STEPS:,}" in detail and "3,000,000,000" in detail
    long = agent.post("/sessions", json=LONG | {"iterations": MAX_STEPS + 1})
    assert long.status_code == 413 and "TRUSTLAB_AGENT_MAX_STEPS" in long.json()["detail"]
    # more sessions than the agent ever holds (1 stepping + 2 queued), however short
    many = agent.post("/experiments", json={"runs": 2, "iterations": 10})
    assert many.status_code == 413 and "TRUSTLAB_AGENT_MAX_QUEUED" in many.json()["detail"], many.text
    assert agent.get("/sessions").json() == []  # nothing was created
    assert agent.get("/healthz").status_code == 200
