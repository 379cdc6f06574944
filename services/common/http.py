"""What every TrustLab service shares at its HTTP edge: JSON errors, body limits, health.

Domain code raises the errors of :mod:`domain.errors`, which know nothing of
HTTP; only this layer turns them into HTTP answers (:data:`STATUS`), always JSON
``{"detail": "..."}`` with the status DESIGN fixes (404 unknown, 413 too large,
415 wrong media type, 422 invalid), never a 500 for bad input.
"""

from __future__ import annotations

import logging
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exception_handlers import http_exception_handler
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field
from starlette.exceptions import HTTPException
from starlette.routing import compile_path
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from domain.errors import (
    Conflict,
    DomainError,
    Invalid,
    NotFound,
    TimedOut,
    TooLarge,
    Unauthorized,
    Unavailable,
    UpstreamError,
    WrongMediaType,
    kind_of,
)

log = logging.getLogger("trustlab.http")

try:  # FastAPI keeps an included router's routes in it: this walks them all
    from fastapi.routing import iter_route_contexts as _all_routes
except ImportError:  # older FastAPI copies them into the app's own list
    def _all_routes(routes):
        return routes


#: the HTTP status of each kind of domain error (:func:`domain.errors.kind_of`: a class of two
#: kinds answers with the one it names first)
STATUS: dict[type[DomainError], int] = {
    Invalid: 422,
    NotFound: 404,
    Conflict: 409,
    TooLarge: 413,
    WrongMediaType: 415,
    Unauthorized: 401,
    Unavailable: 503,
    UpstreamError: 502,
    TimedOut: 504,
}
#: headers sent with an answer to a kind of error
HEADERS: dict[type[DomainError], dict[str, str]] = {
    Unauthorized: {"WWW-Authenticate": 'Bearer realm="trustlab"'},
}


def status_of(exc: DomainError) -> int:
    """The status a domain error is answered with: its kind's (422 for a DomainError of no kind)."""
    return STATUS.get(kind_of(exc), 422)


def headers_of(exc: DomainError) -> dict[str, str] | None:
    return HEADERS.get(kind_of(exc))


class ValidationIssue(BaseModel):
    loc: list[str | int]
    msg: str
    type: str


class ErrorBody(BaseModel):
    """What every refusal answers: ``detail`` a readable line; ``errors`` for 422s of validation."""

    detail: str = Field(description="what is wrong, for a person to read")
    errors: list[ValidationIssue] | None = Field(None, description="each invalid field (validation 422s)")


def _validation_message(exc: RequestValidationError) -> str:
    parts = []
    for err in exc.errors():
        where = ".".join(str(p) for p in err.get("loc", ()) if p != "body") or "body"
        parts.append(f"{where}: {err.get('msg', 'invalid')}")
    return "; ".join(parts) or "invalid request"


#: what each refusal means, as the OpenAPI documents say it (a route lists its own with :func:`errors`)
ERROR_STATUSES: dict[int, str] = {
    401: "no or a wrong bearer token: the route changes state and TRUSTLAB_TOKEN guards it",
    404: "unknown: nothing of that name or id",
    409: "conflicts with the current state",
    413: "request body too large",
    415: "wrong media type",
    422: "invalid request: `detail` names the problem, `errors` each invalid field",
    502: "a service it needs answered wrongly",
    503: "a service it needs is unavailable, or it is too busy to take more",
    504: "no answer in time",
}

_ERROR_REF = {"$ref": "#/components/schemas/ErrorBody"}


def errors(*statuses: int) -> dict[int | str, dict[str, Any]]:
    """A route's ``responses=``: each refusal status it answers, with :class:`ErrorBody` as JSON.

    ``@app.get("/things/{id}", responses=errors(404))``. The statuses every route of a kind
    shares are added to the document by :func:`install_error_handlers`: 401 on each route the
    token guards, 413 on each that takes a body, 422 on each with parameters or a body.
    """
    unknown = [s for s in statuses if s not in ERROR_STATUSES]
    if unknown:
        raise ValueError(f"no description for status(es) {unknown}; add them to ERROR_STATUSES")
    return {status: _error_response(status) for status in statuses}


#: one server-sent event, as OpenAPI describes a stream's items (``data`` here is JSON text)
SERVER_SENT_EVENT = {"type": "object", "required": ["data"], "properties": {
    "event": {"type": "string"}, "data": {"type": "string"}, "id": {"type": "string"},
    "retry": {"type": "integer", "minimum": 0}}}


def event_stream(description: str) -> dict[int | str, dict[str, Any]]:
    """A server-sent events route's 200, for ``responses=``: ``text/event-stream``, not JSON."""
    return {200: {"description": description, "content": {"text/event-stream": {"schema": SERVER_SENT_EVENT}}}}


def _error_response(status: int) -> dict[str, Any]:
    # explicit content (not ``model=``): FastAPI would give a model the route's own media type,
    # text/event-stream or image/png, while refusals are always JSON
    return {"description": ERROR_STATUSES[status], "content": {"application/json": {"schema": dict(_ERROR_REF)}}}


def install_error_handlers(app: FastAPI) -> None:
    """JSON bodies for every refusal, with a one-line ``detail`` a person can read.

    The OpenAPI document says so too (see :func:`_document_errors`), and a 405 lists every
    method of its path in ``Allow``.
    """
    _document_errors(app)

    @app.exception_handler(DomainError)
    async def _domain(_: Request, exc: DomainError) -> JSONResponse:
        return JSONResponse({"detail": exc.message}, status_code=status_of(exc), headers=headers_of(exc))

    @app.exception_handler(RequestValidationError)
    async def _invalid(_: Request, exc: RequestValidationError) -> JSONResponse:
        errors: list[dict[str, Any]] = []
        for err in exc.errors():
            errors.append({k: err[k] for k in ("loc", "msg", "type") if k in err})
        return JSONResponse(
            {"detail": _validation_message(exc), "errors": errors}, status_code=422
        )

    @app.exception_handler(HTTPException)
    async def _http(request: Request, exc: HTTPException):
        # FastAPI answers 400 "There was an error parsing the body" for a body json.loads
        # cannot take (nested thousands deep: RecursionError); say what is wrong, as a 422
        if exc.status_code == 400 and isinstance(exc.__cause__, RecursionError):
            return JSONResponse({"detail": "request body: JSON nested too deeply to read"}, status_code=422)
        if exc.status_code == 400 and exc.__cause__ is not None:
            cause = exc.__cause__
            return JSONResponse({"detail": f"request body could not be read: {type(cause).__name__} {cause}"},
                                status_code=422)
        if exc.status_code == 405:
            return _method_not_allowed(request)
        return await http_exception_handler(request, exc)


def _method_not_allowed(request: Request) -> JSONResponse:
    """405 with every method the path answers: the router stops at the first route of the path,
    and FastAPI makes one route per method, so Starlette's own ``Allow`` names only that one."""
    path = request.url.path
    methods: set[str] = set()
    for route in _all_routes(request.app.router.routes):
        if route.path is not None and route.methods and compile_path(route.path)[0].match(path):
            methods |= route.methods
    allow = ", ".join(sorted(methods))
    return JSONResponse({"detail": f"{request.method} is not allowed on {path}; it answers {allow}"},
                        status_code=405, headers={"Allow": allow})


def _document_errors(app: FastAPI) -> None:
    """Declare :class:`ErrorBody` for every refusal in the app's OpenAPI document.

    FastAPI's own 422 schema (``detail`` a list) is replaced by :class:`ErrorBody`, so clients
    and schema checks see what is sent; each operation the bearer token guards answers 401,
    each that takes a body 413 (:class:`BodyLimitMiddleware`).
    """
    generate = app.openapi

    def openapi() -> dict[str, Any]:
        if app.openapi_schema is None:
            schema = generate()
            schemas = schema.setdefault("components", {}).setdefault("schemas", {})
            body = ErrorBody.model_json_schema(ref_template="#/components/schemas/{model}")
            schemas.update(body.pop("$defs", {}))
            schemas["ErrorBody"] = body
            schemas.pop("HTTPValidationError", None)
            schemas.pop("ValidationError", None)
            limited = any(m.cls is BodyLimitMiddleware for m in app.user_middleware)
            for operations in schema.get("paths", {}).values():
                for operation in operations.values():
                    _declare_errors(operation, limited)
            app.openapi_schema = schema
        return app.openapi_schema

    app.openapi = openapi


def _declare_errors(operation: dict[str, Any], body_limited: bool) -> None:
    responses = operation.setdefault("responses", {})
    validation = responses.get("422", {}).get("content", {}).get("application/json", {})
    if validation.get("schema", {}).get("$ref", "").endswith("/HTTPValidationError"):
        responses["422"] = _error_response(422)
    if operation.get("security"):
        responses.setdefault("401", _error_response(401))
    if body_limited and "requestBody" in operation:
        responses.setdefault("413", _error_response(413))


class BodyLimitMiddleware:
    """Refuse request bodies over ``max_bytes`` with 413 before they are read whole.

    Checks ``Content-Length`` up front and counts streamed chunks for bodies that
    do not declare one, so a client cannot make the service buffer gigabytes.
    """

    def __init__(self, app: ASGIApp, max_bytes: int) -> None:
        self.app = app
        self.max_bytes = max_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        for name, value in scope.get("headers", ()):
            if name == b"content-length":
                try:
                    declared = int(value)
                except ValueError:
                    declared = -1
                if declared > self.max_bytes:
                    await self._refuse(send, declared)
                    return
        seen = 0

        async def limited_receive() -> Message:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.max_bytes:
                    raise _BodyTooLarge(seen, self.max_bytes)
            return message

        started = False

        async def tracking_send(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, limited_receive, tracking_send)
        except _BodyTooLarge:
            if not started:
                await self._refuse(send, seen)

    async def _refuse(self, send: Send, size: int) -> None:
        response = JSONResponse({"detail": _too_large(size, self.max_bytes)}, status_code=413)
        await response({"type": "http"}, _empty_receive, send)


def _too_large(size: int, limit: int) -> str:
    return f"request body too large ({size} bytes; limit {limit})"


class _BodyTooLarge(HTTPException):
    """Raised from ``receive``: an HTTPException, so that FastAPI's body parsing passes it on
    as the 413 it is (any other error there becomes "There was an error parsing the body")."""

    def __init__(self, seen: int, limit: int) -> None:
        super().__init__(413, _too_large(seen, limit))


async def _empty_receive() -> Message:
    return {"type": "http.disconnect"}
