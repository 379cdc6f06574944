"""The caregivers in the instructor service over real loopback HTTP: made, reported to, asked, restarted.

The service's caregiver looks through the screen and memory services; fed the learner steps
of a core run, it answers the very records the core's caregiver made (the same seed tree,
the same perception), and a new service on the same database carries on where the killed
one stopped.
"""

from __future__ import annotations

import contextlib

import httpx
import numpy as np
import pytest
from servers import refused_url, running_server

from domain.sarsa import LearnerParams
from services.instructors.app import create_app
from services.instructors.settings import InstructorSettings
from services.memory.app import create_app as create_memory
from trustlab.core import CoreSystem
from trustlab.scaffold import run_session

SEED = 123456789
STEPS = 24


@pytest.fixture(scope="module")
def memory_url():
    with running_server(create_memory()) as url:
        yield url


@pytest.fixture(scope="module")
def core_run():
    """A core run of the theory-of-mind caregiver: the learner's steps and the caregiver's records."""
    system = CoreSystem.of()
    trust = np.random.default_rng(0).uniform(-0.5, 1.0, size=(20, 20))
    out = run_session(system, "caregiver-tom", 0, SEED, STEPS, robot="sim:nao", params=LearnerParams(), trust=trust)
    return trust, out


@contextlib.contextmanager
def instructors(screen_url, memory_url, db, **settings):
    app = create_app(InstructorSettings(screen_url=screen_url, memory_url=memory_url, caregiver_db=db, **settings))
    with running_server(app) as url, httpx.Client(base_url=url, timeout=30) as http:
        yield http


def _create(http, name="caregiver-tom", **body):
    return http.post(f"/instructors/{name}/sessions", json={"session": "s1", "seed": SEED, "state": 3, **body})


def test_a_caregiver_answers_curl_learns_from_reports_and_survives_a_restart(screen_url, memory_url, core_run,
                                                                              tmp_path):
    trust, out = core_run
    steps, expected = out.steps, out.caregiver_steps
    start = steps[0]["state"]
    db = tmp_path / "caregivers.sqlite"
    half = STEPS // 2
    with instructors(screen_url, memory_url, db) as http:
        names = {i["name"] for i in http.get("/instructors").json()["instructors"]}
        assert {"caregiver-tom", "caregiver-trust", "caregiver-base"} <= names
        made = _create(http, state=start, trust=trust.tolist())
        assert made.status_code == 201, made.text
        assert made.json()["steps"] == 0 and made.json()["kind"] == "tom" and made.json()["state"] == start
        assert _create(http, state=start, trust=trust.tolist()).status_code == 200  # a retried creation
        advice = http.get("/instructors/caregiver-tom/suggest", params={"state": 5, "session": "s1"})
        assert advice.status_code == 200, advice.text
        assert advice.json()["source"] == "q" and advice.json()["next_state"] == int(np.argmax(trust[5]))
        for k in range(half):
            got = http.post("/instructors/caregiver-tom/sessions/s1/steps", json=steps[k])
            assert got.status_code == 200, got.text
            assert got.json() == expected[k]  # the core's caregiver, record for record
        again = http.post("/instructors/caregiver-tom/sessions/s1/steps", json=steps[half - 1])
        assert again.json() == expected[half - 1]  # a retried report changes nothing
        before = http.get("/instructors/caregiver-tom/sessions/s1").json()
        assert before["steps"] == half
    # the service is gone (its process state with it); a new one on the same database goes on
    with instructors(screen_url, memory_url, db) as http:
        after = http.get("/instructors/caregiver-tom/sessions/s1").json()
        assert after == before
        for k in range(half, STEPS):
            got = http.post("/instructors/caregiver-tom/sessions/s1/steps", json=steps[k])
            assert got.json() == expected[k]
        final = http.get("/instructors/caregiver-tom/sessions/s1").json()
        np.testing.assert_allclose(final["q"], out.caregiver.q)
        np.testing.assert_array_equal(final["tom"], out.tom)
        row = int(np.argmax(np.max(out.tom, axis=1)))
        if out.tom[row].max() > 0:
            advice = http.get("/instructors/caregiver-tom/suggest", params={"state": row, "session": "s1"}).json()
            assert (advice["source"], advice["next_state"]) == ("tom", int(np.argmax(out.tom[row])))


def test_bad_input_gets_a_4xx_naming_the_problem(screen_url, memory_url, tmp_path):
    trust_file = tmp_path / "trust.npy"
    np.save(trust_file, np.zeros((20, 20)))
    with instructors(screen_url, memory_url, tmp_path / "db.sqlite") as http:
        def refused(response, status, words):
            assert response.status_code == status, response.text
            assert words in response.text

        refused(http.get("/instructors/caregiver-x/suggest", params={"state": 1, "session": "s1"}), 404,
                "unknown instructor")
        refused(http.get("/instructors/caregiver-base/suggest", params={"state": 1}), 422, "session is required")
        refused(http.get("/instructors/caregiver-base/suggest", params={"state": 1, "session": "nobody"}), 404,
                "POST /instructors/caregiver-base/sessions first")
        refused(_create(http, name="caregiver-trust"), 422, "trust component")
        refused(_create(http, trust=[[0.0] * 4] * 4), 422, "shape (4, 4)")
        refused(_create(http, name="caregiver-base", state=20), 422, "out of range")
        refused(_create(http, name="caregiver-nobody"), 404, "unknown caregiver")
        refused(http.post("/instructors/caregiver-base/sessions", json={"session": "s1"}), 422, "seed")
        assert _create(http, name="caregiver-base").status_code == 201
        refused(_create(http, name="caregiver-base", seed=7), 409, "other values")
        report = {"step": 2, "state": 3, "action": 4, "next_action": 5, "reward": 1}
        refused(http.post("/instructors/caregiver-base/sessions/s1/steps", json=report), 409, "in order")
        refused(http.post("/instructors/caregiver-base/sessions/s1/steps", json={**report, "step": 1, "reward": 0}),
                422, "reward")
        refused(http.post("/instructors/caregiver-base/sessions/s1/steps", json={**report, "step": 1, "action": 99}),
                422, "cells 0 to 19")
        refused(http.get("/instructors/caregiver-base/suggest", params={"state": 25, "session": "s1"}), 422,
                "out of range")
        assert http.get("/healthz").status_code == 200  # still serving
    # the service's trust file is the default trust component
    with instructors(screen_url, memory_url, tmp_path / "db2.sqlite", trust_file=trust_file) as http:
        assert _create(http, name="caregiver-trust").status_code == 201


def test_a_caregiver_whose_memory_is_down_answers_503_and_the_service_keeps_serving(screen_url, memory_url,
                                                                                    tmp_path):
    db = tmp_path / "db.sqlite"
    with instructors(screen_url, memory_url, db) as http:
        assert _create(http, name="caregiver-base").status_code == 201
    with refused_url() as down:
        with instructors(screen_url, down, tmp_path / "fresh.sqlite") as http:
            made = _create(http, name="caregiver-base")
            assert made.status_code == 503 and "memory service" in made.json()["detail"], made.text
        # a caregiver rebuilt from the database needs its robot's memory too: 503, not a crash
        with instructors(screen_url, down, db) as http:
            for answer in (http.get("/instructors/caregiver-base/sessions/s1"),
                           http.get("/instructors/caregiver-base/suggest", params={"state": 3, "session": "s1"})):
                assert answer.status_code == 503 and "unreachable" in answer.json()["detail"], answer.text
            assert http.get("/healthz").status_code == 200
    with instructors(screen_url, memory_url, db) as http:  # the memory back: the same caregiver
        assert http.get("/instructors/caregiver-base/sessions/s1").json()["steps"] == 0
