"""An agent session advised by a caregiver of the instructor service, over real loopback HTTP.

The agent makes the caregiver at the session's start, asks it with the session's id and
reports each step back; the learner's and the caregiver's records equal a core run's of the
same seed (trustlab.scaffold.run_session).
"""

from __future__ import annotations

import contextlib
import time

import httpx
import numpy as np
from servers import running_server

from domain.sarsa import LearnerParams
from services.agent.app import create_app as create_agent
from services.agent.settings import AgentSettings
from services.instructors.app import create_app as create_instructors
from services.instructors.settings import InstructorSettings
from services.memory.app import create_app as create_memory
from services.screen.app import create_app as create_screen
from trustlab.core import CoreSystem
from trustlab.scaffold import run_session

SEED, STEPS = 31, 40


@contextlib.contextmanager
def system(tmp_path):
    with contextlib.ExitStack() as stack:
        screen = stack.enter_context(running_server(create_screen()))
        memory = stack.enter_context(running_server(create_memory()))
        instructors = stack.enter_context(running_server(create_instructors(InstructorSettings(
            screen_url=screen, memory_url=memory, caregiver_db=tmp_path / "caregivers.sqlite"))))
        agent = stack.enter_context(running_server(create_agent(AgentSettings(
            db=tmp_path / "agent.sqlite", memory_url=memory, screen_url=screen, instructors_url=instructors))))
        yield agent, instructors


def test_an_agent_session_with_a_caregiver_reports_each_step_to_it(tmp_path):
    core = run_session(CoreSystem.of(), "caregiver-base", 0, SEED, STEPS, robot="sim", params=LearnerParams(),
                       trust=None)
    with system(tmp_path) as (agent, instructors), httpx.Client(timeout=30) as http:
        made = http.post(f"{agent}/sessions", json={"instructor": "caregiver-base", "iterations": STEPS,
                                                     "seed": SEED})
        assert made.status_code in (200, 201), made.text
        session = made.json()["id"]
        deadline = time.monotonic() + 120
        while (info := http.get(f"{agent}/sessions/{session}").json())["status"] not in ("done", "failed"):
            assert time.monotonic() < deadline, info
            time.sleep(0.2)
        assert info["status"] == "done", info
        steps = http.get(f"{agent}/sessions/{session}/steps").json()
        caregiver = http.get(f"{instructors}/instructors/caregiver-base/sessions/{session}").json()
    assert caregiver["steps"] == STEPS and caregiver["suggestions"] == info["interactions"] > 0
    assert np.sum(caregiver["tom"]) == steps[-1]["cumulative_reward"]
    # the same learner as the core's, and the same caregiver
    assert steps == core.steps
    np.testing.assert_allclose(caregiver["q"], core.caregiver.q)
    assert caregiver["cumulative_reward"] == core.caregiver_steps[-1]["cumulative_reward"]
