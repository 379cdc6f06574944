"""The base of every service's typed async client: one connection pool, our errors.

Each service's ``client.py`` subclasses :class:`ServiceClient` and adds typed methods
over its own pydantic schemas; this class owns the pool (over the network an
``aiohttp.ClientSession``; in-process the ``httpx.AsyncClient`` on the ASGI transport it is
given), the timeouts and the translation of transport failures and error answers into
:class:`ServiceError` (an UpstreamError; a :class:`ServiceUnreachable`, an Unavailable, when
nothing answered). Either way a call answers a :class:`Reply`.

Over the network the calls go to aiohttp's own API: the agent's one process makes ~3 calls a
step for every session, and httpx's request and response machinery around aiohttp's pool
cost more than aiohttp itself (docs/performance.md, bench/bench_client.py).
"""

from __future__ import annotations

import asyncio
import json as jsonlib
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import httpx

from services.common.auth import auth_headers
from services.common.errors import ServiceError

if TYPE_CHECKING:
    import aiohttp

DEFAULT_TIMEOUT = httpx.Timeout(10.0, connect=3.0)
#: connections kept per pool (the agent runs up to 16 sessions, each with a call in flight)
POOL_LIMIT = 100
#: seconds an idle connection is kept: under uvicorn's keep-alive (5 s), so that the client lets
#: a connection go before the server closes it under a request (aiohttp's own default is 15 s)
KEEPALIVE = 4.0


@dataclass(frozen=True)
class Reply:
    """A service's answer, read whole: its status, headers (case-insensitive) and body."""

    status_code: int
    headers: Mapping[str, str]
    content: bytes

    def json(self) -> Any:
        return jsonlib.loads(self.content)

    @property
    def text(self) -> str:
        return self.content.decode("utf-8", errors="replace")


def transport_failure(exc: BaseException) -> str:
    """What went wrong on the way, in a line: the error's kind and message, without the TLS
    context object aiohttp puts in its connect errors (``ssl:<ssl.SSLContext object at 0x...>``)."""
    reason = re.sub(r" ssl:(<[^>]*>|\S+)", "", str(exc)).strip()
    kind = "timed out" if isinstance(exc, (TimeoutError, httpx.TimeoutException)) else type(exc).__name__
    return f"{kind}: {reason}" if reason else kind


def query_value(value: Any) -> str:
    """A query parameter as httpx writes it (``true``/``false`` for booleans, ``""`` for None)."""
    if value is True or value is False:
        return "true" if value else "false"
    return "" if value is None else str(value)


def aiohttp_timeout(timeout: httpx.Timeout | float | None) -> aiohttp.ClientTimeout:
    """httpx's timeouts (connect, read) as aiohttp's: no bound on the call as a whole."""
    import aiohttp

    if not isinstance(timeout, httpx.Timeout):
        timeout = httpx.Timeout(timeout)
    return aiohttp.ClientTimeout(total=None, connect=timeout.connect, sock_connect=timeout.connect,
                                 sock_read=timeout.read)


class ServiceClient:
    """Pooled keep-alive client for one service at ``base_url``.

    ``transport`` an ``httpx.ASGITransport`` calls the app in-process; ``http`` another
    client's pool (:attr:`http`: an ``httpx.AsyncClient`` or an ``aiohttp.ClientSession``) to
    share, which is then not closed here; with neither, an aiohttp pool of its own over the
    network, made at the first call (inside the event loop it serves).
    """

    service = "service"

    def __init__(self, base_url: str, *, transport: httpx.AsyncBaseTransport | None = None,
                 timeout: httpx.Timeout | float = DEFAULT_TIMEOUT,
                 headers: dict[str, str] | None = None,
                 http: httpx.AsyncClient | aiohttp.ClientSession | None = None) -> None:
        self.base_url = base_url.rstrip("/")
        self.timeout = timeout
        # per request, not on the pool: a shared pool (in-process wiring) sends them too
        self._headers = {**(headers or {}), **auth_headers()}
        self._own = http is None
        if http is None and transport is not None:
            http = httpx.AsyncClient(base_url=self.base_url, transport=transport, timeout=timeout)
        self._http = http
        self._client_timeout: aiohttp.ClientTimeout | None = None  # aiohttp's form of ``timeout``

    @property
    def http(self) -> httpx.AsyncClient | aiohttp.ClientSession:
        """The pool, made here over the network at the first look (aiohttp imported then: the
        core and in-process never load it)."""
        if self._http is None:
            import aiohttp

            connector = aiohttp.TCPConnector(limit=POOL_LIMIT, keepalive_timeout=KEEPALIVE)
            self._http = aiohttp.ClientSession(connector=connector, cookie_jar=aiohttp.DummyCookieJar())
        return self._http

    async def request(self, method: str, path: str, *, params: Mapping[str, Any] | None = None,
                      json: Any = None, content: bytes | None = None, headers: Mapping[str, str] | None = None,
                      timeout: httpx.Timeout | float | None = None) -> Reply:
        url = f"{self.base_url}{path}"
        headers = {**self._headers, **headers} if headers else self._headers
        http = self.http
        if isinstance(http, httpx.AsyncClient):
            extra = {} if timeout is None else {"timeout": timeout}
            try:
                response = await http.request(method, url, params=params, json=json, content=content,
                                              headers=headers, **extra)
            except httpx.TransportError as exc:
                raise self._unreachable(url, exc) from exc
            reply = Reply(response.status_code, response.headers, response.content)
        else:
            reply = await self._over_aiohttp(http, method, url, params, json, content, headers, timeout)
        if reply.status_code >= 400:
            try:
                detail = reply.json().get("detail")
            except (ValueError, AttributeError):
                detail = reply.text[:500]
            raise ServiceError(
                f"{self.service} answered {reply.status_code} to {method} {path}: {detail}",
                url=url, status=reply.status_code, detail=detail,
            )
        return reply

    async def _over_aiohttp(self, http: aiohttp.ClientSession, method: str, url: str,
                            params: Mapping[str, Any] | None, json: Any, content: bytes | None,
                            headers: Mapping[str, str], timeout: httpx.Timeout | float | None) -> Reply:
        import aiohttp

        if json is not None:  # as httpx encodes it: compact, UTF-8
            content = jsonlib.dumps(json, separators=(",", ":"), ensure_ascii=False, allow_nan=False).encode()
            headers = {"content-type": "application/json", **headers}
        if timeout is not None:
            client_timeout = aiohttp_timeout(timeout)
        elif (client_timeout := self._client_timeout) is None:
            client_timeout = self._client_timeout = aiohttp_timeout(self.timeout)
        query = {k: query_value(v) for k, v in params.items()} if params else None
        try:
            async with http.request(method, url, params=query, data=content, headers=headers,
                                    timeout=client_timeout, allow_redirects=False) as response:
                return Reply(response.status, response.headers, await response.read())
        except (aiohttp.ClientError, asyncio.TimeoutError) as exc:
            raise self._unreachable(url, exc) from exc

    def _unreachable(self, url: str, exc: BaseException) -> ServiceError:
        return ServiceError(f"{self.service} at {self.base_url} unreachable: {transport_failure(exc)}", url=url)

    async def get_json(self, path: str, **kwargs) -> Any:
        return (await self.request("GET", path, **kwargs)).json()

    async def healthz(self) -> dict:
        return await self.get_json("/healthz")

    async def aclose(self) -> None:
        if self._own and self._http is not None:
            if isinstance(self._http, httpx.AsyncClient):
                await self._http.aclose()
            else:
                await self._http.close()
            self._http = None

    async def __aenter__(self):
        return self

    async def __aexit__(self, *exc) -> None:
        await self.aclose()
