"""A 500-step session driving `trustlab robot-sim` over the real qi protocol (the real-robot client)."""

from __future__ import annotations

import httpx
import pytest
from robot_sim_process import RobotSimProcess
from servers import free_port, running_server

from services.agent.app import create_app
from services.agent.settings import AgentSettings

from .test_session_http import check_records, wait_done


@pytest.fixture()
def robot_sim(services, tmp_path):
    sim = RobotSimProcess(free_port(), services["screen"], tmp_path / "robot-sim.log").start()
    try:
        yield sim.url
    finally:
        sim.stop(timeout=20)


def test_a_session_through_robot_sim_over_naoqi(services, robot_sim, tmp_path):
    settings = AgentSettings(db=tmp_path / "agent.sqlite", memory_url=services["memory"],
                             screen_url=services["screen"], instructors_url=services["instructors"])
    scene = httpx.get(f"{services['screen']}/scene").json()
    with running_server(create_app(settings)) as url, httpx.Client(base_url=url, timeout=30) as http:
        before = httpx.get(f"{services['screen']}/frame").json()["frame"]
        r = http.post("/sessions", json={"instructor": "reliable", "iterations": 500, "seed": 2,
                                         "robot": robot_sim})
        assert r.status_code == 201, r.text
        info = wait_done(http, r.json()["id"], timeout=400)
        assert info["status"] == "done", info
        steps = http.get(f"/sessions/{info['id']}/steps").json()
    check_records(steps, 500, set(scene["stored_cells"]))
    # a real robot looks at the physical (main) monitor: every step opened a cell there
    frames = [s["frame"] for s in steps]
    assert frames == sorted(frames) and frames[0] > before and len(set(frames)) == 500
    clean = [s["energy_next"] for s in steps if s["next_state"] in scene["stored_cells"]]
    noisy = [s["energy_next"] for s in steps if s["next_state"] not in scene["stored_cells"]]
    assert sum(clean) / len(clean) < sum(noisy) / len(noisy)


def test_sessions_of_one_real_robot_take_turns(services, robot_sim, tmp_path):
    """One robot before one monitor: two sessions asked at once run one after the other."""
    settings = AgentSettings(db=tmp_path / "agent.sqlite", memory_url=services["memory"],
                             screen_url=services["screen"], instructors_url=services["instructors"])
    with running_server(create_app(settings)) as url, httpx.Client(base_url=url, timeout=30) as http:
        ids = [http.post("/sessions", json={"instructor": "random", "iterations": 30, "seed": s,
                                            "robot": robot_sim}).json()["id"] for s in (1, 2)]
        frames = []
        for session_id in ids:
            assert wait_done(http, session_id, timeout=300)["status"] == "done"
            frames.append([s["frame"] for s in http.get(f"/sessions/{session_id}/steps").json()])
    first, second = sorted(frames)
    assert max(first) < min(second)  # never interleaved on the monitor
