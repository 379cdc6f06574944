"""DirectClient: httpx's client with plain requests sent without its per-request machinery.

The fast paths must send what httpx's full path sends (method, URL, query, headers, body,
the client's own headers and timeout) and read the whole answer: over the network straight
to aiohttp's pool (a DirectClient made without a transport), or as one request to a given
transport (aiohttp's under httpx, or in-process the ASGI app); anything they do not handle
goes the full way.
"""

from __future__ import annotations

import asyncio

import httpx
import pytest
from fastapi import FastAPI, Request
from httpx_aiohttp import AiohttpTransport

from servers import running_server
from services.common.client import DirectClient, ServiceClient, ServiceError


def echo_app() -> FastAPI:
    app = FastAPI()

    @app.api_route("/echo/{tail:path}", methods=["GET", "POST", "PUT"])
    async def echo(tail: str, request: Request) -> dict:
        return {"method": request.method, "path": request.url.path, "query": dict(request.query_params),
                "headers": {k: v for k, v in request.headers.items()},
                "body": (await request.body()).decode("latin-1")}

    @app.get("/slow")
    async def slow() -> dict:
        await asyncio.sleep(2)
        return {}

    @app.get("/big")
    async def big():
        from fastapi import Response
        return Response(bytes(range(256)) * 4096, media_type="application/octet-stream")

    return app


CALLS = [
    dict(method="GET", url="/echo/a/b", params={"seed": 7, "x": "y z"}),
    dict(method="POST", url="/echo/json", json={"text": "Open 13"}, headers={"X-Token": "t0ken"}),
    dict(method="POST", url="/echo/raw", content=b"\x00P5 raw", headers={"Content-Type": "image/x-portable-graymap"}),
    dict(method="PUT", url="/echo/", content=b""),
]


async def _answers(client: httpx.AsyncClient) -> list[dict]:
    return [(await client.request(**call)).json() for call in CALLS]


def _comparable(answer: dict) -> dict:
    # the full path adds nothing else; the connection header is the transport's business
    return {**answer, "headers": {k: v for k, v in answer["headers"].items() if k not in ("connection",)}}


@pytest.fixture(scope="module")
def url():
    with running_server(echo_app()) as base:
        yield base


@pytest.mark.parametrize("pooled", [True, False], ids=["aiohttp-pool", "aiohttp-transport"])
async def test_network_fast_path_sends_what_httpx_sends(url, pooled):
    headers = {"X-Default": "d"}
    transport = {} if pooled else {"transport": AiohttpTransport()}
    async with httpx.AsyncClient(base_url=url, transport=AiohttpTransport(), headers=headers) as plain, \
            DirectClient(base_url=url, headers=headers, **transport) as direct:
        expected, got = await _answers(plain), await _answers(direct)
        # unicode JSON is encoded as httpx encodes it
        text = {"text": "Öffne 13 ✓"}
        assert (await direct.post("/echo/u", json=text)).json()["body"] == \
            (await plain.post("/echo/u", json=text)).json()["body"]
    assert [_comparable(a) for a in got] == [_comparable(a) for a in expected]
    assert got[1]["headers"]["x-token"] == "t0ken" and got[1]["headers"]["x-default"] == "d"
    assert got[1]["headers"]["content-type"] == "application/json"
    assert got[0]["query"] == {"seed": "7", "x": "y z"}
    assert got[2]["body"] == "\x00P5 raw"


async def test_inprocess_fast_path_sends_what_httpx_sends():
    app = echo_app()
    async with httpx.AsyncClient(base_url="http://echo.inprocess", transport=httpx.ASGITransport(app=app)) as plain, \
            DirectClient(base_url="http://echo.inprocess", transport=httpx.ASGITransport(app=app)) as direct:
        assert await _answers(direct) == await _answers(plain)
        # absolute URLs too, and each distinct URL parsed once
        answer = (await direct.get("http://echo.inprocess/echo/abs")).json()
        assert answer["path"] == "/echo/abs"


async def test_whole_answer_read_and_connection_reused(url):
    async with DirectClient(base_url=url, limits=httpx.Limits(max_connections=1)) as direct:
        for _ in range(3):  # with one connection, an answer left unread would block the next
            response = await asyncio.wait_for(direct.get("/big"), 5)
            assert response.content == bytes(range(256)) * 4096
        assert response.request.url == httpx.URL(url + "/big")
        response.raise_for_status()
        # httpx's full path (following redirects forces it) shares the pool
        assert (await direct.get("/echo/full", follow_redirects=True)).json()["path"] == "/echo/full"


@pytest.mark.parametrize("pooled", [True, False], ids=["aiohttp-pool", "aiohttp-transport"])
async def test_client_timeout_applies_on_the_fast_path(url, pooled):
    transport = {} if pooled else {"transport": AiohttpTransport()}
    async with DirectClient(base_url=url, timeout=0.3, **transport) as direct:
        with pytest.raises(httpx.TimeoutException):
            await direct.get("/slow")
        # a per-request timeout overrides it
        assert (await direct.get("/slow", timeout=5)).status_code == 200


async def test_service_client_errors_on_the_fast_path(url):
    async with ServiceClient(url) as client:
        assert isinstance(client.http, DirectClient)
        with pytest.raises(ServiceError) as refused:
            await client.request("GET", "/nowhere")
        assert refused.value.status == 404
    async with ServiceClient("http://127.0.0.1:9") as gone:  # discard port: nothing answers
        with pytest.raises(ServiceError) as unreachable:
            await gone.request("GET", "/healthz")
        assert unreachable.value.unreachable


async def test_event_hooks_and_cookies_take_the_full_path():
    app = echo_app()
    seen: list[str] = []

    async def hook(request: httpx.Request) -> None:
        seen.append(request.url.path)

    async with DirectClient(base_url="http://echo.inprocess", transport=httpx.ASGITransport(app=app),
                            event_hooks={"request": [hook]}, cookies={"c": "1"}) as direct:
        answer = (await direct.get("/echo/hooked")).json()
    assert seen == ["/echo/hooked"]
    assert answer["headers"]["cookie"] == "c=1"
