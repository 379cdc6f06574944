"""The optional shared token (``TRUSTLAB_TOKEN``): state-changing endpoints need it, reads do not.

With the variable set when the apps are made, every state-changing endpoint answers 401
(JSON, ``WWW-Authenticate: Bearer``) without ``Authorization: Bearer <token>`` or with a
wrong one; GETs, ``/healthz``, the kiosk page and recall stay open. The services' own
clients send the token, so a whole session runs. The token is never logged or echoed.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time

import httpx
import pytest
from servers import free_port, loopback_system

from services.common.auth import TOKEN_ENV

TOKEN = "tl-0123456789abcdef-secret"
GUESS = "tl-guessed-wrong-token"


@pytest.fixture(scope="module")
def urls(tmp_path_factory):
    """The four services made (and so configured) with the token set."""
    with pytest.MonkeyPatch.context() as env:
        env.setenv(TOKEN_ENV, TOKEN)
        with loopback_system(db=tmp_path_factory.mktemp("agent") / "agent.sqlite", retry_for=5) as urls:
            yield urls


GUARDED = [
    # past the guard, refused on its merits (patterns of two lengths): the stored set stays as it is
    ("memory", "PUT", "/memories", {"json": {"patterns": [{"name": "a", "pattern": [1, -1]},
                                                          {"name": "b", "pattern": [1, -1, 1]}]}}),
    ("screen", "POST", "/open/3", {}),
    ("screen", "POST", "/command", {"json": {"text": "Open 3"}}),
    ("screen", "POST", "/monitors/m1/open/3", {}),
    ("screen", "POST", "/monitors/m1/command", {"json": {"text": "Open 3"}}),
    ("instructors", "POST", "/console/answer", {"json": {"next_state": 3}}),
    ("agent", "POST", "/sessions", {"json": {"instructor": "reliable", "iterations": 2}}),
    ("agent", "POST", "/sessions/nope/resume", {}),
    ("agent", "POST", "/sessions/nope/cancel", {}),
    ("agent", "POST", "/experiments/nope/cancel", {}),
    ("agent", "POST", "/experiments", {"json": {"instructors": ["reliable"], "runs": 1, "iterations": 2}}),
]
OPEN = [
    ("memory", "GET", "/healthz", {}), ("memory", "GET", "/memories", {}),
    ("memory", "POST", "/recall", {"json": {"pattern": [1] * 1024}}),
    ("screen", "GET", "/healthz", {}), ("screen", "GET", "/", {}), ("screen", "GET", "/monitors/m1/", {}),
    ("screen", "GET", "/scene", {}), ("screen", "GET", "/frame.png", {}),
    ("instructors", "GET", "/healthz", {}), ("instructors", "GET", "/instructors", {}),
    ("instructors", "GET", "/instructors/reliable/suggest?state=3", {}), ("instructors", "GET", "/console", {}),
    ("agent", "GET", "/healthz", {}), ("agent", "GET", "/sessions", {}),
]


def ids(cases):
    return [f"{c[0]} {c[1]} {c[2]}" for c in cases]


@pytest.mark.parametrize("service, method, path, kwargs", GUARDED, ids=ids(GUARDED))
def test_state_changing_endpoints_need_the_token(urls, service, method, path, kwargs):
    url = urls[service] + path
    for headers in ({}, {"Authorization": f"Bearer {GUESS}"}, {"Authorization": f"Basic {TOKEN}"},
                    {"Authorization": f"Bearer {TOKEN}x"}):
        r = httpx.request(method, url, headers=headers, **kwargs)
        assert r.status_code == 401, (headers, r.text)
        assert r.headers["www-authenticate"].startswith("Bearer")
        assert "needs the shared token" in r.json()["detail"]
        assert TOKEN not in r.text and GUESS not in r.text
    r = httpx.request(method, url, headers={"Authorization": f"Bearer {TOKEN}"}, **kwargs)
    assert r.status_code != 401 and r.status_code < 500, r.text  # past the guard: answered on its merits


@pytest.mark.parametrize("service, method, path, kwargs", OPEN, ids=ids(OPEN))
def test_reads_health_and_the_kiosk_stay_open(urls, service, method, path, kwargs):
    r = httpx.request(method, urls[service] + path, **kwargs)
    assert r.status_code == 200, r.text


def test_the_openapi_document_declares_the_bearer_scheme_where_it_is_needed(urls):
    doc = httpx.get(urls["screen"] + "/openapi.json").json()
    assert any(s.get("scheme") == "bearer" for s in doc["components"]["securitySchemes"].values())
    assert doc["paths"]["/command"]["post"]["security"] and "security" not in doc["paths"]["/scene"]["get"]


def test_with_the_token_in_its_environment_the_system_runs_a_session(urls, monkeypatch):
    """The agent's clients send the token (it opens cells on the screen with POST /command)."""
    monkeypatch.setenv(TOKEN_ENV, TOKEN)
    from services.agent.client import AgentClient
    from services.agent.schemas import SessionCreate

    async def run() -> dict:
        async with AgentClient(urls["agent"]) as agent:
            created = await agent.create_session(SessionCreate(instructor="random", iterations=12, seed=4))
            for _ in range(600):
                info = await agent.session(created.id)
                if info.status in ("done", "failed"):
                    return info.model_dump()
                await __import__("asyncio").sleep(0.1)
        raise AssertionError("the session did not finish")

    info = __import__("asyncio").run(run())
    assert info["status"] == "done" and info["steps_done"] == 12, info


def test_a_refused_request_leaves_no_token_in_the_log(tmp_path):
    port = free_port()
    log = tmp_path / "screen.log"
    with open(log, "wb") as out:
        proc = subprocess.Popen([sys.executable, "-m", "trustlab", "serve", "screen", "--port", str(port),
                                 "--log-level", "debug"], stdout=out, stderr=subprocess.STDOUT,
                                env=os.environ | {TOKEN_ENV: TOKEN}, start_new_session=True)
    try:
        url = f"http://127.0.0.1:{port}"
        deadline = time.monotonic() + 60
        while True:
            with contextlib.suppress(httpx.HTTPError):
                if httpx.get(url + "/healthz").status_code == 200:
                    break
            assert time.monotonic() < deadline and proc.poll() is None, log.read_text()
            time.sleep(0.05)
        refused = httpx.post(url + "/command", json={"text": "Open 3"}, headers={"Authorization": f"Bearer {GUESS}"})
        accepted = httpx.post(url + "/command", json={"text": "Open 3"}, headers={"Authorization": f"Bearer {TOKEN}"})
        assert (refused.status_code, accepted.status_code) == (401, 200)
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=30)
    output = log.read_text()
    assert "refused POST /command from 127.0.0.1: a wrong bearer token" in output, output
    assert TOKEN not in output and GUESS not in output
