"""ServiceClient, over the network on aiohttp's pool and in-process on httpx's: our errors
for error answers and for nothing answering, the client's and a call's timeouts, the shared
token on every request, one kept-alive connection reused."""

from __future__ import annotations

import asyncio

import httpx
import pytest
from fastapi import FastAPI, Request
from servers import running_server

from services.common.auth import TOKEN_ENV
from services.common.client import KEEPALIVE, ServiceClient
from services.common.errors import ServiceError


def echo_app() -> FastAPI:
    app = FastAPI()

    @app.api_route("/echo", methods=["GET", "POST"])
    async def echo(request: Request) -> dict:
        return {"headers": dict(request.headers), "query": dict(request.query_params),
                "body": (await request.body()).decode("latin-1"),
                "peer": list(request.client) if request.client else None}

    @app.get("/slow")
    async def slow() -> dict:
        await asyncio.sleep(2)
        return {}

    @app.get("/refused")
    async def refused() -> None:
        from fastapi import HTTPException
        raise HTTPException(422, "cell 99 is not on the screen")

    return app


@pytest.fixture(scope="module")
def url():
    with running_server(echo_app()) as base:
        yield base


async def test_error_answers_are_service_errors_with_status_and_detail(url):
    async with ServiceClient(url) as client:
        with pytest.raises(ServiceError) as missing:
            await client.request("GET", "/nowhere")
        assert missing.value.status == 404 and not missing.value.unreachable
        with pytest.raises(ServiceError) as refused:
            await client.get_json("/refused")
        assert refused.value.status == 422
        assert refused.value.detail == "cell 99 is not on the screen"
        assert "422" in str(refused.value) and refused.value.url == url + "/refused"
        assert (await client.get_json("/echo"))["query"] == {}  # and it keeps serving


async def test_nothing_answering_is_an_unreachable_service_error():
    async with ServiceClient("http://127.0.0.1:9") as gone:  # the discard port: nothing listens
        with pytest.raises(ServiceError) as unreachable:
            await gone.healthz()
    assert unreachable.value.unreachable and unreachable.value.status is None
    assert "unreachable" in str(unreachable.value)


async def test_client_timeout_and_a_calls_own(url):
    async with ServiceClient(url, timeout=0.3) as client:
        with pytest.raises(ServiceError) as timed_out:
            await client.request("GET", "/slow")
        assert timed_out.value.unreachable
        assert isinstance(timed_out.value.__cause__, TimeoutError)
        assert "unreachable: timed out" in str(timed_out.value)
        # a per-call timeout overrides the client's
        assert (await client.request("GET", "/slow", timeout=5)).status_code == 200


async def test_token_sent_on_every_request_with_the_call_headers(url, monkeypatch):
    monkeypatch.setenv(TOKEN_ENV, "s3cret")
    async with ServiceClient(url, headers={"X-Default": "d"}) as client:
        sent = [(await client.request("POST", "/echo", json={"text": "Open 3"}, headers={"X-Seed": "7"})).json(),
                await client.get_json("/echo", params={"state": 4})]
    for answer in sent:
        assert answer["headers"]["authorization"] == "Bearer s3cret"
        assert answer["headers"]["x-default"] == "d"
    assert sent[0]["headers"]["x-seed"] == "7" and sent[0]["body"] == '{"text":"Open 3"}'
    assert sent[1]["query"] == {"state": "4"}
    monkeypatch.delenv(TOKEN_ENV)
    async with ServiceClient(url) as open_client:
        assert "authorization" not in (await open_client.get_json("/echo"))["headers"]


async def test_one_connection_kept_alive_and_reused(url):
    async with ServiceClient(url) as client:
        peers = {tuple((await client.get_json("/echo"))["peer"]) for _ in range(5)}
    assert len(peers) == 1  # the same client port each time: one connection


async def test_inprocess_transport_and_a_shared_client():
    app = echo_app()
    async with httpx.AsyncClient(transport=httpx.ASGITransport(app=app), base_url="http://echo.inprocess") as http:
        client = ServiceClient("http://echo.inprocess", http=http)
        assert (await client.get_json("/echo", params={"x": "y z"}))["query"] == {"x": "y z"}
        with pytest.raises(ServiceError) as missing:
            await client.request("GET", "/nowhere")
        assert missing.value.status == 404
        await client.aclose()  # a shared client is not closed by its ServiceClient
        assert not http.is_closed


async def test_an_idle_connection_is_let_go_before_the_server_would_close_it(url):
    async with ServiceClient(url) as client:
        first = tuple((await client.get_json("/echo"))["peer"])
        await asyncio.sleep(KEEPALIVE + 0.5)  # still under uvicorn's keep-alive (5 s): the client's choice
        again = tuple((await client.get_json("/echo"))["peer"])
    assert again != first  # a new connection, not one the server may be closing
