"""What the services' OpenAPI documents say they answer, and the 405s' ``Allow``.

Every refusal an operation documents is JSON :class:`ErrorBody`; the token-guarded
operations (and only they) document 401, those taking a body 413; the event streams
are ``text/event-stream``; a 405 names every method its path answers.
"""

from __future__ import annotations

import pytest
from servers import inprocess_client

from services.agent.app import create_app as agent_app
from services.common.auth import TOKEN_ENV
from services.common.http import ERROR_STATUSES, errors
from services.instructors.app import create_app as instructors_app
from services.memory.app import create_app as memory_app
from services.screen.app import create_app as screen_app

APPS = {"memory": memory_app, "screen": screen_app, "instructors": instructors_app, "agent": agent_app}
ERROR_REF = {"$ref": "#/components/schemas/ErrorBody"}


def document(service: str, monkeypatch, token: str | None) -> dict:
    if token:
        monkeypatch.setenv(TOKEN_ENV, token)
    else:
        monkeypatch.delenv(TOKEN_ENV, raising=False)
    return APPS[service]().openapi()  # the document needs no startup


def operations(doc: dict):
    for path, methods in doc["paths"].items():
        for method, operation in methods.items():
            yield f"{method.upper()} {path}", operation


@pytest.mark.parametrize("service", APPS)
@pytest.mark.parametrize("token", [None, "a-token"])
def test_every_documented_refusal_is_the_json_error_body(service, token, monkeypatch):
    doc = document(service, monkeypatch, token)
    assert "HTTPValidationError" not in doc["components"]["schemas"]  # FastAPI's 422, never sent
    assert doc["components"]["schemas"]["ErrorBody"]["required"] == ["detail"]
    for name, operation in operations(doc):
        for status, response in operation["responses"].items():
            if int(status) >= 400:
                assert response["content"] == {"application/json": {"schema": ERROR_REF}}, (name, status)
                assert response["description"] == ERROR_STATUSES[int(status)], (name, status)
        guarded = bool(operation.get("security"))
        assert guarded == bool(token and operation["responses"].get("401")), name
        assert ("413" in operation["responses"]) == ("requestBody" in operation), name


def test_the_routes_document_what_they_answer(monkeypatch):
    """The refusals the issue found undocumented, each on its route."""
    expected = {
        "agent": {"GET /sessions/{session_id}": {"404", "422"}, "GET /sessions/{session_id}/steps": {"404", "422"},
                  "GET /sessions/{session_id}/record": {"404", "409", "422"},
                  "POST /sessions/{session_id}/resume": {"401", "404", "409", "422", "503"},
                  "GET /experiments/{experiment_id}": {"404", "422"},
                  "POST /sessions": {"401", "413", "422", "503"}, "POST /experiments": {"401", "413", "422", "503"}},
        "instructors": {"POST /console/answer": {"401", "404", "413", "422", "502", "503"}},
        "memory": {"POST /recall/image": {"409", "413", "415", "422"}, "POST /recall": {"409", "413", "415", "422"}},
        "screen": {"GET /cells/{cell}.png": {"404", "422"}},
    }
    for service, routes in expected.items():
        documented = dict(operations(document(service, monkeypatch, "a-token")))
        for name, statuses in routes.items():
            refusals = {s for s in documented[name]["responses"] if int(s) >= 400}
            assert refusals == statuses, (service, name, refusals)


@pytest.mark.parametrize("service, path", [("agent", "/sessions/{session_id}/events"), ("screen", "/events"),
                                           ("screen", "/monitors/{monitor}/events")])
def test_event_streams_are_declared_as_event_streams(service, path, monkeypatch):
    ok = document(service, monkeypatch, None)["paths"][path]["get"]["responses"]["200"]
    assert list(ok["content"]) == ["text/event-stream"]


def test_errors_declares_each_status_once_and_refuses_unknown_ones():
    declared = errors(404, 409)
    assert list(declared) == [404, 409]
    assert declared[409]["content"]["application/json"]["schema"] == ERROR_REF
    with pytest.raises(ValueError, match="418"):
        errors(418)


@pytest.mark.parametrize("service, method, path, allowed", [
    ("agent", "DELETE", "/sessions", {"GET", "POST"}),
    ("agent", "PUT", "/sessions/abc", {"GET"}),
    ("memory", "POST", "/memories", {"GET", "PUT"}),
    ("screen", "DELETE", "/monitors/a/open/3", {"POST"}),
])
async def test_a_405_allows_every_method_of_its_path(service, method, path, allowed, monkeypatch, tmp_path):
    monkeypatch.delenv(TOKEN_ENV, raising=False)
    app = agent_app(_agent_settings(tmp_path)) if service == "agent" else APPS[service]()
    async with inprocess_client(app) as http:
        r = await http.request(method, path)
    assert r.status_code == 405
    assert set(r.headers["allow"].split(", ")) == allowed
    assert method in r.json()["detail"] and path in r.json()["detail"]


def _agent_settings(tmp_path):
    from services.agent.settings import AgentSettings

    # nothing to resume, and no service is called: a 405 is answered before any handler runs
    return AgentSettings(db=tmp_path / "agent.sqlite", resume_on_start=False)
