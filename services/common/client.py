"""The base of every service's typed async client: one pooled httpx client, our errors.

Each service's ``client.py`` subclasses :class:`ServiceClient` and adds typed methods
over its own pydantic schemas; this class owns the connection pool (an
``httpx.AsyncClient``: over the network on aiohttp's pool through httpx-aiohttp's
transport, in-process on the transport it is given), the timeouts and the translation of
transport failures and error answers into :class:`ServiceError` (an UpstreamError; a
:class:`ServiceUnreachable`, an Unavailable, when nothing answered).
"""

from __future__ import annotations

import re
from typing import Any

import httpx

from domain.errors import Unavailable, UpstreamError
from services.common.auth import auth_headers

DEFAULT_TIMEOUT = httpx.Timeout(10.0, connect=3.0)


def transport_failure(exc: httpx.TransportError) -> str:
    """What went wrong on the way, in a line: the error's kind and message, without the TLS
    context object aiohttp puts in its connect errors (``ssl:<ssl.SSLContext object at 0x...>``)."""
    reason = re.sub(r" ssl:(<[^>]*>|\S+)", "", str(exc)).strip()
    return f"{type(exc).__name__}: {reason}" if reason else type(exc).__name__


class ServiceError(UpstreamError):
    """A call to a TrustLab service failed: it answered an error (``status``, its ``detail``), an
    UpstreamError; or nothing answered (``status`` None, :attr:`unreachable`), and the error is
    made as a :class:`ServiceUnreachable`, an Unavailable: the kind is the failure's."""

    def __new__(cls, message: str = "", *, url: str = "", status: int | None = None, detail: Any = None):
        if cls is ServiceError and status is None:
            cls = ServiceUnreachable
        return super().__new__(cls, message)

    def __init__(self, message: str = "", *, url: str = "", status: int | None = None, detail: Any = None):
        super().__init__(message)
        self.url = url
        self.status = status
        self.detail = detail

    @property
    def unreachable(self) -> bool:
        return self.status is None

    def __reduce__(self):  # pickled whole (a failed trial's error crosses processes), of the same kind
        return _service_error, (type(self), self.message, self.url, self.status, self.detail)


class ServiceUnreachable(Unavailable, ServiceError):
    """Nothing answered: the service is down, or not where its URL says."""


def _service_error(cls: type[ServiceError], message: str, url: str, status: int | None, detail: Any) -> ServiceError:
    return cls(message, url=url, status=status, detail=detail)


class ServiceClient:
    """Pooled keep-alive client for one service at ``base_url``.

    ``transport`` may be an ``httpx.ASGITransport`` to call the app in-process (the default:
    httpx-aiohttp's, over the network);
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
        # over the network aiohttp's pool: the protocol over HTTP runs faster on it than on httpx's
        # own (bench/bench_client.py; docs/performance.md)
        if http is None and transport is None:  # aiohttp imported here: the core and in-process never load it
            from httpx_aiohttp import AiohttpTransport

            transport = AiohttpTransport()
        self.http = http or httpx.AsyncClient(base_url=self.base_url, transport=transport,
                                              timeout=timeout, headers=headers)

    async def request(self, method: str, path: str, **kwargs) -> httpx.Response:
        url = f"{self.base_url}{path}"
        if self._auth:
            kwargs["headers"] = {**self._auth, **(kwargs.get("headers") or {})}
        try:
            response = await self.http.request(method, url, **kwargs)
        except httpx.TransportError as exc:
            raise ServiceError(f"{self.service} at {self.base_url} unreachable: {transport_failure(exc)}",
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
