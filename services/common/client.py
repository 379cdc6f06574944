"""The base of every service's typed async client: one pooled httpx client, our errors.

Each service's ``client.py`` subclasses :class:`ServiceClient` and adds typed methods
over its own pydantic schemas; this class owns the connection pool, the timeouts and
the translation of transport failures and error answers into :class:`ServiceError`.
Its pool is a :class:`DirectClient`: httpx's client, minus the per-request machinery
that TrustLab's calls never use.
"""

from __future__ import annotations

from typing import Any

import httpx
from httpx_aiohttp import AiohttpTransport

from services.common.auth import auth_headers

DEFAULT_TIMEOUT = httpx.Timeout(10.0, connect=3.0)
#: parsed URLs kept by a DirectClient (the paths a session calls each step; others are parsed anew)
URLS_KEPT = 4096


class DirectClient(httpx.AsyncClient):
    """An ``httpx.AsyncClient`` whose plain requests go straight to its transport.

    A request of a method, a URL and any of ``params``, ``headers``, ``content``, ``json``
    (every call the services' clients make) is built once and handed to the transport
    (the aiohttp pool over the network, the ASGI app in-process) with the client's
    headers and timeout, its URL parsed once per distinct URL. Skipped: following
    redirects, storing cookies, auth flows and event hooks, none of which these calls
    use. bench/bench_client.py: ~0.2 ms less client CPU per loopback request (0.51 against
    0.72 ms), ~0.1 ms less per in-process request (0.21 against 0.30 ms). Any other
    request, and every request of a client given auth, cookies or event hooks, takes
    httpx's full path.
    """

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._urls: dict[str, httpx.URL] = {}

    async def request(self, method: str, url: httpx.URL | str, *, content: Any = None, json: Any = None,
                      params: Any = None, headers: Any = None, timeout: Any = httpx.USE_CLIENT_DEFAULT,
                      **kwargs) -> httpx.Response:
        hooks = self.event_hooks
        if (any(v is not None and v is not httpx.USE_CLIENT_DEFAULT for v in kwargs.values())
                or self.auth is not None or self.cookies or hooks["request"] or hooks["response"]):
            return await super().request(method, url, content=content, json=json, params=params,
                                         headers=headers, timeout=timeout, **kwargs)
        timeout = self.timeout if timeout is httpx.USE_CLIENT_DEFAULT else httpx.Timeout(timeout)
        request = httpx.Request(method, self._url(url), params=params, content=content, json=json,
                                headers=self._merge_headers(headers) if headers else self.headers,
                                extensions={"timeout": timeout.as_dict()})
        response = await self._transport.handle_async_request(request)
        response.request = request
        try:
            await response.aread()  # and so back to the pool
        except BaseException:
            await response.aclose()
            raise
        return response

    def _url(self, url: httpx.URL | str) -> httpx.URL:
        if isinstance(url, httpx.URL):
            return self._merge_url(url)
        parsed = self._urls.get(url)
        if parsed is None:
            parsed = self._merge_url(url)
            if len(self._urls) >= URLS_KEPT:
                self._urls.clear()
            self._urls[url] = parsed
        return parsed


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
        limits = httpx.Limits(max_keepalive_connections=32, max_connections=64)
        # over the network, aiohttp's connection pool under httpx's API: ~0.6 ms less per
        # loopback request than httpx's own (httpcore) and less CPU (bench/bench_client.py)
        self.http = http or DirectClient(
            base_url=self.base_url, transport=transport or AiohttpTransport(limits=limits),
            timeout=timeout, headers=headers, limits=limits,
        )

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
