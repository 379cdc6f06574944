"""The base of every service's typed async client: one pooled httpx client, our errors.

Each service's ``client.py`` subclasses :class:`ServiceClient` and adds typed methods
over its own pydantic schemas; this class owns the connection pool, the timeouts and
the translation of transport failures and error answers into :class:`ServiceError`.
Its pool is a :class:`DirectClient`: httpx's client, minus the per-request machinery
that TrustLab's calls never use.
"""

from __future__ import annotations

import json as json_module
from typing import Any

import aiohttp
import httpx
import yarl
from httpx_aiohttp import AiohttpTransport
from httpx_aiohttp.transport import map_aiohttp_exceptions

from services.common.auth import auth_headers

DEFAULT_TIMEOUT = httpx.Timeout(10.0, connect=3.0)
#: parsed URLs kept by a DirectClient (the paths a session calls each step; others are parsed anew)
URLS_KEPT = 4096


class DirectClient(httpx.AsyncClient):
    """An ``httpx.AsyncClient`` whose plain requests skip its per-request machinery.

    A plain request (a method, a URL and any of ``params``, ``headers``, ``content``,
    ``json``: every call the services' clients make) goes with the client's headers and
    timeout, its URL parsed once per distinct URL, either straight to aiohttp's pool (a
    client made without a transport: over the network) or as one ``httpx.Request`` to the
    given transport (in-process, the ASGI app). Skipped: following redirects, storing
    cookies, auth flows and event hooks, which none of those calls use, and over the
    network httpx's request and response streams around aiohttp's. Any other request, and
    every request of a client given auth, cookies or event hooks, takes httpx's full path
    (over the same aiohttp pool). bench/bench_client.py has the figures.
    """

    def __init__(self, *args, transport: httpx.AsyncBaseTransport | None = None,
                 limits: httpx.Limits = httpx.Limits(max_keepalive_connections=32, max_connections=64),
                 **kwargs) -> None:
        self._limits = limits
        self._session: aiohttp.ClientSession | None = None
        self._pooled = transport is None  # ours: aiohttp's pool, shared with httpx's path
        if self._pooled:
            transport = AiohttpTransport(client=self._aiohttp, limits=limits)
        super().__init__(*args, transport=transport, limits=limits, **kwargs)
        self._urls: dict[str, tuple[httpx.URL, yarl.URL | None]] = {}
        self._aiohttp_timeout = _aiohttp_timeout(self.timeout)

    async def request(self, method: str, url: httpx.URL | str, *, content: Any = None, json: Any = None,
                      params: Any = None, headers: Any = None, timeout: Any = httpx.USE_CLIENT_DEFAULT,
                      **kwargs) -> httpx.Response:
        hooks = self.event_hooks
        if (any(v is not None and v is not httpx.USE_CLIENT_DEFAULT for v in kwargs.values())
                or self.auth is not None or self.cookies or hooks["request"] or hooks["response"]
                or not isinstance(content, (bytes, str, type(None)))):  # a stream: httpx's path
            return await super().request(method, url, content=content, json=json, params=params,
                                         headers=headers, timeout=timeout, **kwargs)
        target, target_yarl = self._url(url)
        if params:
            target = target.copy_merge_params(params)
            target_yarl = self._pool_url(target)
        merged = self._merge_headers(headers) if headers else self.headers
        if self._pooled:
            return await self._send_pooled(method, target, target_yarl, merged, content, json, timeout)
        timeout = self.timeout if timeout is httpx.USE_CLIENT_DEFAULT else httpx.Timeout(timeout)
        request = httpx.Request(method, target, content=content, json=json, headers=merged,
                                extensions={"timeout": timeout.as_dict()})
        response = await self._transport.handle_async_request(request)
        response.request = request
        try:
            await response.aread()  # and so back to the pool
        except BaseException:
            await response.aclose()
            raise
        return response

    async def _send_pooled(self, method: str, url: httpx.URL, url_yarl: yarl.URL, headers: httpx.Headers,
                           content: Any, json: Any, timeout: Any) -> httpx.Response:
        """One request on aiohttp's pool, sent as httpx would send it, answered as an httpx.Response."""
        if json is not None:
            content = _json_bytes(json)
            headers = httpx.Headers(headers)
            headers.setdefault("Content-Type", "application/json")
        elif isinstance(content, str):
            content = content.encode()
        wait = self._aiohttp_timeout if timeout is httpx.USE_CLIENT_DEFAULT else _aiohttp_timeout(httpx.Timeout(timeout))
        with map_aiohttp_exceptions():
            async with self._aiohttp().request(
                method, url_yarl, headers=headers, data=content or None, allow_redirects=False,
                auto_decompress=False, compress=False, timeout=wait,
                skip_auto_headers=("User-Agent", "Accept", "Accept-Encoding", "Content-Type"),
            ) as answer:
                body = await answer.read()
        return httpx.Response(answer.status, headers=answer.raw_headers, content=body,
                              request=httpx.Request(method, url, headers=headers))

    async def aclose(self) -> None:
        await super().aclose()
        await self._close_pool()

    async def __aexit__(self, *exc) -> None:
        await super().__aexit__(*exc)
        await self._close_pool()

    async def _close_pool(self) -> None:
        if self._session is not None:  # the transport closes it only once it has used it itself
            await self._session.close()

    def _aiohttp(self) -> aiohttp.ClientSession:
        """The aiohttp pool, made on first use (inside the event loop, as aiohttp wants)."""
        if self._session is None or self._session.closed:
            expiry = self._limits.keepalive_expiry
            connector = aiohttp.TCPConnector(limit=self._limits.max_connections or 0,
                                             keepalive_timeout=expiry if expiry is not None else 365 * 86400)
            self._session = aiohttp.ClientSession(connector=connector, cookie_jar=aiohttp.DummyCookieJar())
        return self._session

    def _url(self, url: httpx.URL | str) -> tuple[httpx.URL, yarl.URL | None]:
        """The request's URL as httpx has it, and as aiohttp does when it goes to the pool."""
        parsed = self._urls.get(url) if isinstance(url, str) else None
        if parsed is None:
            merged = self._merge_url(url)
            parsed = merged, self._pool_url(merged)
            if isinstance(url, str):
                if len(self._urls) >= URLS_KEPT:
                    self._urls.clear()
                self._urls[url] = parsed
        return parsed

    def _pool_url(self, url: httpx.URL) -> yarl.URL | None:
        return yarl.URL(str(url), encoded=True) if self._pooled else None


def _aiohttp_timeout(timeout: httpx.Timeout) -> aiohttp.ClientTimeout:
    """httpx's timeout as httpx-aiohttp's transport gives it to aiohttp."""
    return aiohttp.ClientTimeout(sock_connect=timeout.connect, sock_read=timeout.read, connect=timeout.connect)


def _json_bytes(value: Any) -> bytes:
    """A JSON body as httpx encodes one."""
    return json_module.dumps(value, ensure_ascii=False, separators=(",", ":"), allow_nan=False).encode("utf-8")


class ServiceError(Exception):
    """A call to a TrustLab service failed; ``status`` is None when nothing answered."""

    def __init__(self, message: str, *, url: str, status: int | None = None, detail: Any = None):
        super().__init__(message)
        self.url = url
        self.status = status
        self.detail = detail

    @property
    def unreachable(self) -> bool:
        return self.status is None


class ServiceClient:
    """Pooled keep-alive client for one service at ``base_url``.

    ``transport`` may be an ``httpx.ASGITransport`` to call the app in-process;
    ``http`` an existing ``httpx.AsyncClient`` to share (then it is not closed here).
    """

    service = "service"

    def __init__(self, base_url: str, *, transport: httpx.AsyncBaseTransport | None = None,
                 timeout: httpx.Timeout | float = DEFAULT_TIMEOUT,
                 headers: dict[str, str] | None = None,
                 http: httpx.AsyncClient | None = None) -> None:
        self.base_url = base_url.rstrip("/")
        # per request, not on the pool: a shared ``http`` client (in-process wiring) sends it too
        self._auth = auth_headers()
        self._own = http is None
        # over the network (no transport) a DirectClient's requests go to aiohttp's pool
        self.http = http or DirectClient(base_url=self.base_url, transport=transport, timeout=timeout,
                                         headers=headers)

    async def request(self, method: str, path: str, **kwargs) -> httpx.Response:
        url = f"{self.base_url}{path}"
        if self._auth:
            kwargs["headers"] = {**self._auth, **(kwargs.get("headers") or {})}
        try:
            response = await self.http.request(method, url, **kwargs)
        except httpx.TransportError as exc:
            raise ServiceError(f"{self.service} at {self.base_url} unreachable: {exc!r}",
                               url=url) from exc
        if response.status_code >= 400:
            try:
                detail = response.json().get("detail")
            except ValueError:
                detail = response.text[:500]
            raise ServiceError(
                f"{self.service} answered {response.status_code} to {method} {path}: {detail}",
                url=url, status=response.status_code, detail=detail,
            )
        return response

    async def get_json(self, path: str, **kwargs) -> Any:
        return (await self.request("GET", path, **kwargs)).json()

    async def healthz(self) -> dict:
        return await self.get_json("/healthz")

    async def aclose(self) -> None:
        if self._own:
            await self.http.aclose()

    async def __aenter__(self):
        return self

    async def __aexit__(self, *exc) -> None:
        await self.aclose()
