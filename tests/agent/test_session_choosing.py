"""Choosing sessions: several instructors and a trust model, over HTTP against the real services,
in one process and on the core; resumed after the agent is killed; bad requests refused."""

from __future__ import annotations

import asyncio
import os
import signal
import time

import httpx
import pytest
from servers import free_port

from .test_resume import start_agent
from .test_session_http import check_records, wait_done

LABELS = ["reliable", "less-reliable", "random"]
BODY = {"instructors": LABELS, "trust_model": {"name": "thompson", "params": {"discount": 0.95}},
        "iterations": 200, "seed": 13}


def check_choosing(steps: list[dict], iterations: int, labels=LABELS) -> None:
    check_records(steps, iterations)
    assert all(set(s["trust"]) == set(labels) for s in steps)
    assert all((s["asked_instructor"] in labels) == s["asked"] for s in steps)
    assert len({s["asked_instructor"] for s in steps if s["asked"]}) >= 2


def test_a_choosing_session_killed_and_resumed_records_what_an_uninterrupted_one_does(services, tmp_path):
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    agent = start_agent(port, tmp_path / "a.sqlite", services)
    try:
        with httpx.Client(base_url=url, timeout=30) as http:
            killed = http.post("/sessions", json=BODY).json()["id"]
            while http.get(f"/sessions/{killed}").json()["steps_done"] < 60:
                time.sleep(0.05)
        os.killpg(agent.pid, signal.SIGKILL)
        agent.wait()
        agent = start_agent(port, tmp_path / "a.sqlite", services)  # resumes it: the model rebuilt from the records
        with httpx.Client(base_url=url, timeout=30) as http:
            info = wait_done(http, killed)
            assert info["status"] == "done" and info["steps_done"] == 200, info
            assert info["instructor"] == "thompson" and info["config"]["trust_model"]["name"] == "thompson"
            assert [e["label"] for e in info["config"]["instructors"]] == LABELS
            resumed = http.get(f"/sessions/{killed}/steps").json()
            check_choosing(resumed, 200)
            whole = http.post("/sessions", json=BODY).json()["id"]
            wait_done(http, whole)
            uninterrupted = http.get(f"/sessions/{whole}/steps").json()
            record = http.get(f"/sessions/{whole}/record").json()
            assert record["meta"]["trust_model"]["name"] == "thompson"
    finally:
        os.killpg(agent.pid, signal.SIGKILL)
        agent.wait()
    strip = lambda steps: [{k: v for k, v in s.items() if k != "frame"} for s in steps]  # noqa: E731
    assert strip(resumed) == strip(uninterrupted)


SWAP = {"instructors": [{"name": "scheduled", "label": "first", "params": {"reliability": 1, "reliability_after": 0,
                                                                            "after": 40}},
                        {"name": "scheduled", "label": "second", "params": {"reliability": 0, "reliability_after": 1,
                                                                             "after": 40}}],
        "trust_model": {"name": "beta"}, "iterations": 80, "seed": 3}


def test_every_transport_gives_the_same_choosing_session(services):
    """Over loopback HTTP, in one process and on the core: labelled instructors on a schedule."""
    from services.agent.schemas import ExperimentCreate
    from trustlab.core import core_system
    from trustlab.system import inprocess_system

    async def inprocess() -> list[dict]:
        async with inprocess_system() as clients:
            agent = clients["agent"]
            sid = (await agent.post("/sessions", json=SWAP)).json()["id"]
            while (await agent.get(f"/sessions/{sid}")).json()["status"] not in ("done", "failed"):
                await asyncio.sleep(0.02)
            return (await agent.get(f"/sessions/{sid}/steps")).json()

    async def core() -> list[dict]:  # the core runs experiments: one run of one choosing session
        async with core_system() as (agent, _):
            req = ExperimentCreate(instructors=["reliable", "random"], runs=1, iterations=60, seed=1,
                                   trust_model={"name": "thompson"})
            info = await agent.create_experiment(req)
            await asyncio.gather(*agent.tasks.values())
            assert agent.store.session(info.sessions[0].id)["config"]["instructors"][1]["label"] == "random"
            return agent.store.steps(info.sessions[0].id)

    port = free_port()
    agent = start_agent(port, ":memory:", services)
    try:
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=30) as http:
            sid = http.post("/sessions", json=SWAP).json()["id"]
            wait_done(http, sid)
            over_http = http.get(f"/sessions/{sid}/steps").json()
    finally:
        os.killpg(agent.pid, signal.SIGKILL)
        agent.wait()
    check_choosing(over_http, 80, ["first", "second"])
    assert asyncio.run(inprocess()) == over_http
    for s in over_http:  # the schedule: "first" is reliable before step 40, "second" after
        if s["asked"]:
            reliable_now = (s["asked_instructor"] == "first") == (s["step"] < 40)
            assert (s["suggestion"] in {0, 1, 9, 11, 13}) == reliable_now, s
    steps = asyncio.run(core())
    check_choosing(steps, 60, ["reliable", "random"])


@pytest.mark.parametrize("body, says", [
    ({"trust_model": {"name": "oracle"}}, "trust_model.name: Input should be 'cumulative', 'beta'"),
    ({"trust_model": {"name": "beta", "params": {"forgetting": 2}}}, r"forgetting must be in (0, 1], got 2"),
    ({"trust_model": {"name": "beta", "params": {"discount": 0.5}}}, "'beta' takes no parameter 'discount'"),
    ({"instructors": ["reliable"]}, "instructors: List should have at least 2 items"),
    ({"instructors": ["mixed", "mixed"]}, "labels must be distinct: 'mixed' names two"),
    ({"instructors": ["reliable", "nobody"]}, "unknown instructor 'nobody'"),
    ({"trust_model": None}, "needs the trust_model that chooses among them"),
    ({"instructors": None}, "trust_model chooses among instructors: give two or more"),
])
def test_bad_choosing_sessions_are_refused_naming_the_problem(body, says):
    from trustlab.system import inprocess_system

    async def post() -> httpx.Response:
        async with inprocess_system() as clients:
            return await clients["agent"].post("/sessions", json={k: v for k, v in (BODY | body).items()
                                                                  if v is not None})

    answer = asyncio.run(post())
    assert answer.status_code == 422 and says in answer.json()["detail"], answer.json()


def test_the_openapi_documents_list_the_new_fields():
    from domain.trust import MODELS
    from services.agent.app import create_app as agent_app
    from services.instructors.app import create_app as instructors_app

    schemas = agent_app().openapi()["components"]["schemas"]
    session = schemas["SessionCreate"]["properties"]
    assert {"instructors", "trust_model"} <= set(session)
    assert schemas["TrustModelSpec"]["properties"]["name"]["enum"] == list(MODELS)
    assert "forgetting" in schemas["TrustModelSpec"]["properties"]["params"]["description"]
    assert set(schemas["InstructorEntry"]["properties"]) == {"name", "label", "params"}
    assert "trust_model" in schemas["ExperimentCreate"]["properties"]
    suggest = instructors_app().openapi()["paths"]["/instructors/{name}/suggest"]["get"]["parameters"]
    assert {"step", "reliability_after", "after", "over"} <= {p["name"] for p in suggest}
