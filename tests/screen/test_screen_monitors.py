"""Named monitors: concurrent sessions each look at their own frame."""

import httpx
import pytest
from servers import running_server

from services.screen.app import create_app


@pytest.fixture(scope="module")
def http():
    with running_server(create_app()) as url, httpx.Client(base_url=url, timeout=10) as client:
        yield client


def test_monitors_are_independent(http):
    assert http.post("/monitors/a/command", json={"text": "Open 3"}).json()["cell"] == 3
    assert http.post("/monitors/b/open/7").json() == http.get("/monitors/b/frame").json()
    a = http.get("/monitors/a/frame.png")
    b = http.get("/monitors/b/frame.png")
    assert (a.headers["x-frame-number"], b.headers["x-frame-number"]) == ("1", "1")
    assert a.content == http.get("/cells/3.png").content and b.content == http.get("/cells/7.png").content
    assert http.get("/frame").json()["cell"] is None  # the main monitor saw none of it
    assert http.get("/frame", params={"monitor": "a"}).json()["cell"] == 3
    # the kiosk of a named monitor, with its relative links
    page = http.get("/monitors/a/")
    assert page.status_code == 200 and 'EventSource("events")' in page.text
    assert http.get("/monitors/a/scene").json()["rows"] == 4


def test_bad_monitor_names_are_refused(http):
    r = http.post("/monitors/..x/open/1")
    assert r.status_code == 422 and "monitor" in r.json()["detail"]
    r = http.get("/frame", params={"monitor": "x" * 65})
    assert r.status_code == 422
    assert http.get("/healthz").status_code == 200
