"""A learning session over real loopback HTTP, with the simulated Pepper."""

from __future__ import annotations

import json
import sqlite3
import time

import httpx
import pytest
from servers import running_server

from services.agent.app import create_app
from services.agent.settings import AgentSettings


@pytest.fixture()
def agent(services, tmp_path):
    settings = AgentSettings(db=tmp_path / "agent.sqlite", memory_url=services["memory"],
                             screen_url=services["screen"], instructors_url=services["instructors"])
    with running_server(create_app(settings)) as url:
        with httpx.Client(base_url=url, timeout=30) as client:
            yield client, settings


def wait_done(http: httpx.Client, session_id: str, timeout: float = 240) -> dict:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        info = http.get(f"/sessions/{session_id}").json()
        if info["status"] in ("done", "failed"):
            return info
        time.sleep(0.2)
    raise AssertionError(f"session {session_id} did not finish: {info}")


def check_records(steps: list[dict], iterations: int, stored_cells: set[int] | None = None) -> None:
    assert [s["step"] for s in steps] == list(range(1, iterations + 1))
    cumulative = 0
    for prev, s in zip([None] + steps[:-1], steps):
        assert s["reward"] == (1 if s["energy_state"] >= s["energy_next"] else -1)
        cumulative += s["reward"]
        assert s["cumulative_reward"] == cumulative
        assert s["next_state"] == s["action"]
        assert s["asked"] == (s["reward"] < 0)
        if s["asked"]:
            assert s["next_action"] == s["suggestion"]
            if stored_cells is not None:
                assert s["suggestion"] in stored_cells
        if prev is not None:
            assert (s["state"], s["action"], s["energy_state"]) == (
                prev["next_state"], prev["next_action"], prev["energy_next"])


def test_a_full_session_of_500_steps(agent, services):
    http, settings = agent
    scene = httpx.get(f"{services['screen']}/scene").json()
    r = http.post("/sessions", json={"instructor": "reliable", "iterations": 500, "seed": 7})
    assert r.status_code == 201 and r.json()["status"] == "running"
    session_id = r.json()["id"]
    info = wait_done(http, session_id)
    assert info["status"] == "done", info
    assert info["steps_done"] == info["iterations"] == 500
    steps = http.get(f"/sessions/{session_id}/steps").json()
    check_records(steps, 500, set(scene["stored_cells"]))
    assert info["cumulative_reward"] == steps[-1]["cumulative_reward"]
    assert info["interactions"] == sum(s["asked"] for s in steps) > 0
    # the noisy camera makes one cell's perceptions differ, and clean cells cost less
    energies = {}
    for s in steps:
        energies.setdefault(s["next_state"], []).append(s["energy_next"])
    assert any(len(set(v)) > 1 for v in energies.values())
    clean = [e for c in scene["stored_cells"] for e in energies.get(c, [])]
    noisy = [e for c, v in energies.items() if c not in scene["stored_cells"] for e in v]
    assert sum(clean) / len(clean) < sum(noisy) / len(noisy)
    # persisted as it happened, in SQLite
    with sqlite3.connect(settings.db) as db:
        assert db.execute("SELECT COUNT(*) FROM steps WHERE session_id = ?", (session_id,)).fetchone()[0] == 500
    record = http.get(f"/sessions/{session_id}/record").json()
    assert len(record["cumulative"]) == 500 and sum(record["visits"]) == 501


def test_same_seed_same_session(agent):
    http, _ = agent
    # at the same time: each simulated robot looks at a monitor of its own
    ids = [http.post("/sessions", json={"instructor": "random", "iterations": 60, "seed": 3}).json()["id"]
           for _ in range(2)]
    for i in ids:
        assert wait_done(http, i)["status"] == "done"
    a, b = (http.get(f"/sessions/{i}/steps").json() for i in ids)
    strip = lambda steps: [{k: v for k, v in s.items() if k != "frame"} for s in steps]  # noqa: E731
    assert strip(a) == strip(b)
    c = http.post("/sessions", json={"instructor": "random", "iterations": 60, "seed": 4}).json()["id"]
    wait_done(http, c)
    assert strip(http.get(f"/sessions/{c}/steps").json()) != strip(a)


@pytest.mark.parametrize("body,status,fragment", [
    ({"instructor": "nobody"}, 422, "unknown instructor"),
    ({"instructor": "reliable", "iterations": 0}, 422, "iterations"),
    ({"instructor": "reliable", "robot": "usb://x"}, 422, "robot"),
    ({"instructor": "reliable", "learner": {"q_low": 0, "q_high": -1}}, 422, "q_low"),
    ({"instructor": "reliable", "camera": {"zoom": 2}}, 422, "unknown camera setting"),
    ({"instructor": "reliable", "camera": {"noise_sigma": 99}}, 422, "noise_sigma"),
    ({"instructor": "reliable", "camera": {"width": 640.5}}, 422, "width"),
])
def test_bad_session_requests(agent, body, status, fragment):
    http, _ = agent
    r = http.post("/sessions", json=body)
    assert r.status_code == status and fragment in r.json()["detail"], r.text
    assert http.get("/sessions/nope").status_code == 404
    assert http.get("/healthz").status_code == 200


def test_progress_streams_as_server_sent_events(agent):
    http, _ = agent
    session_id = http.post("/sessions", json={"instructor": "reliable", "iterations": 40, "seed": 9}).json()["id"]
    events = []
    with http.stream("GET", f"/sessions/{session_id}/events", timeout=60) as stream:
        event = None
        for line in stream.iter_lines():
            if line.startswith("event:"):
                event = line.split(":", 1)[1].strip()
            elif line.startswith("data:"):
                events.append((event, json.loads(line.split(":", 1)[1])))
                if event == "end":
                    break
    assert events[0][0] == "status"
    steps = [data["step"] for kind, data in events if kind == "step"]
    assert steps == list(range(steps[0], 41))  # every step after the stream opened, in order
    assert events[-1][0] == "end" and events[-1][1]["status"] == "done"


def test_camera_model_and_per_instructor_parameters(agent):
    http, _ = agent
    near = http.post("/sessions", json={"instructor": "reliable", "iterations": 40, "seed": 5}).json()["id"]
    far = http.post("/sessions", json={"instructor": "reliable", "iterations": 40, "seed": 5,
                                       "camera": {"screen_fraction": 0.15}}).json()["id"]
    wait_done(http, near)
    wait_done(http, far)
    mean = {}
    for sid in (near, far):  # mean energy per state perceived, so trajectories need not match
        per_state = {}
        for s in http.get(f"/sessions/{sid}/steps").json():
            per_state.setdefault(s["next_state"], []).append(s["energy_next"])
        mean[sid] = {k: sum(v) / len(v) for k, v in per_state.items()}
    common = set(mean[near]) & set(mean[far])
    # a monitor seen from afar costs more: the study's fixed crop then holds the bezel and the room
    assert common and sum(mean[far][k] for k in common) > 1.5 * sum(mean[near][k] for k in common), mean
    exp = http.post("/experiments", json={"instructors": ["mixed", "random"], "runs": 1, "iterations": 5,
                                          "params_by_instructor": {"mixed": {"reliability": 1.0}}}).json()
    configs = {s["instructor"]: s["config"]["instructor_params"] for s in exp["sessions"]}
    assert configs == {"mixed": {"reliability": 1.0}, "random": {}}
    wait_done(http, exp["sessions"][0]["id"])


def test_a_robot_is_what_the_document_says_on_sessions_and_experiments(agent):
    """``sim:nao`` is taken by both routes and their document's pattern; a bad robot is a 422
    naming it and the choices, on both (the robot's one check, check_robot_spec)."""
    import jsonschema_rs

    http, _ = agent
    schemas = http.get("/openapi.json").json()["components"]["schemas"]
    for model in ("SessionCreate", "ExperimentCreate"):
        string = next(s for s in schemas[model]["properties"]["robot"]["anyOf"] if s.get("type") == "string")
        document = jsonschema_rs.Draft202012Validator(string)
        assert document.is_valid("sim:nao") and document.is_valid("tcps://10.0.0.5:9503")
        assert not document.is_valid("sim:romeo") and not document.is_valid("tcp://10.0.0.5")
    session = http.post("/sessions", json={"instructor": "reliable", "iterations": 3, "seed": 2, "robot": "sim:nao"})
    assert session.status_code == 201, session.text
    info = wait_done(http, session.json()["id"])
    assert (info["status"], info["robot"], info["steps_done"]) == ("done", "sim:nao", 3), info
    experiment = http.post("/experiments", json={"instructors": ["random"], "runs": 1, "iterations": 3,
                                                 "robot": "sim:nao"})
    assert experiment.status_code == 201, experiment.text
    run = experiment.json()["sessions"][0]
    assert run["robot"] == "sim:nao" and wait_done(http, run["id"])["status"] == "done"
    for path, body in (("/sessions", {"instructor": "reliable"}), ("/experiments", {"runs": 1})):
        for robot, says in (("sim:romeo", "unknown simulated robot 'sim:romeo': use one of sim, sim:pepper, "
                                          "sim:nao"),
                            ("tcp://10.0.0.5", "robot URL 'tcp://10.0.0.5' needs a host and a port")):
            refused = http.post(path, json=body | {"robot": robot, "iterations": 3})
            assert refused.status_code == 422 and says in refused.json()["detail"], (path, refused.text)
