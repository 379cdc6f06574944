"""The screen service: the monitor before the robot (port 8003).

Routes only wire HTTP to the core (display, monitor, command). Refusals, consistently:
a cell *resource* that does not exist (``GET /cells/25.png``) is 404; a cell *argument*
out of range (``POST /open/25``, ``{"text": "Open twenty"}``) is 422, like any other
invalid request; a path segment that is not an integer is 422.
"""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Annotated

from fastapi import APIRouter, Depends, FastAPI, Header, Path, Request, Response
from fastapi.responses import HTMLResponse
from pydantic import StringConstraints
from sse_starlette import EventSourceResponse

from domain.command import parse_command
from services.common.auth import require_token
from services.common.http import BodyLimitMiddleware, errors, event_stream, install_error_handlers
from services.common.scene import default_scene, load_scene
from services.screen.display import Display
from services.screen.kiosk import KIOSK_HTML
from services.screen.monitor import MAIN, MONITOR_PATTERN, Monitor, Monitors, Shown
from services.screen.schemas import FRAME_HEADER, Command, Frame, Health, SceneLayout
from services.screen.settings import ScreenSettings

PNG = "image/png"


async def _display(request: Request) -> Display:
    return request.app.state.display


#: a monitor's name: in the path under /monitors/{monitor}, else the query's ?monitor=
MonitorName = Annotated[str, StringConstraints(pattern=MONITOR_PATTERN)]


async def _monitor(request: Request, monitor: MonitorName = MAIN) -> Monitor:
    """The monitor a route acts on: ``main``, or the one named in ``/monitors/{monitor}/...``
    (also ``?monitor=`` on the plain routes)."""
    return request.app.state.monitors.get(monitor)


async def _monitor_path(monitor: Annotated[str, Path(
        pattern=MONITOR_PATTERN, description="a named monitor (1-64 letters, digits, '_', '.', '-')")]) -> None:
    """Declares ``{monitor}`` on every route under ``/monitors/{monitor}``, also on those that
    show the same thing on every monitor (the scene, the cells, the kiosk page)."""


DisplayDep = Annotated[Display, Depends(_display)]
MonitorDep = Annotated[Monitor, Depends(_monitor)]


def _frame(shown: Shown) -> Frame:
    return Frame(cell=shown.cell, frame=shown.frame, at=shown.at)


def _etag_matches(if_none_match: str | None, fingerprint: str) -> bool:
    if not if_none_match:
        return False
    tags = {t.strip().removeprefix("W/").strip('"') for t in if_none_match.split(",")}
    return "*" in tags or fingerprint in tags


def create_app(settings: ScreenSettings | None = None) -> FastAPI:
    settings = settings or ScreenSettings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        scene = load_scene(settings.scene) if settings.scene else default_scene()
        app.state.display = Display.of(scene)
        app.state.monitors = Monitors(scene.n_cells)
        yield

    app = FastAPI(
        title="TrustLab screen",
        summary="The monitor before the robot: the scene, the frame shown now, a kiosk page.",
        lifespan=lifespan,
    )
    app.add_middleware(BodyLimitMiddleware, max_bytes=settings.max_body_bytes)
    install_error_handlers(app)
    needs_token = require_token()

    @app.get("/healthz")
    async def healthz(display: DisplayDep) -> Health:
        return Health(fingerprint=display.fingerprint, cells=display.scene.n_cells)

    # every route below is served twice: for the main monitor at the root, and for any
    # named monitor under /monitors/{monitor} (relative links in the kiosk page follow)
    app_routes = APIRouter()

    @app_routes.get("/scene", response_model=SceneLayout, responses={304: {"description": "unchanged"}})
    async def scene(
        display: DisplayDep, if_none_match: Annotated[str | None, Header()] = None
    ) -> Response:
        """The layout; ETag is the scene's fingerprint, so clients can revalidate cheaply."""
        etag = {"ETag": f'"{display.fingerprint}"'}
        if _etag_matches(if_none_match, display.fingerprint):
            return Response(status_code=304, headers=etag)
        return Response(display.layout_json, media_type="application/json", headers=etag)

    @app_routes.get("/scene.png", response_class=Response)
    async def scene_png(display: DisplayDep) -> Response:
        return Response(display.grid_png, media_type=PNG)

    @app_routes.get("/cells/{cell}.png", response_class=Response, responses=errors(404))
    async def cell_png(cell: int, display: DisplayDep) -> Response:
        return Response(display.png(cell), media_type=PNG)

    @app_routes.post("/open/{cell}", dependencies=needs_token)
    async def open_cell(cell: int, monitor: MonitorDep) -> Frame:
        return _frame(monitor.open(cell))

    @app_routes.post("/command", dependencies=needs_token)
    async def command(body: Command, monitor: MonitorDep) -> Frame:
        """The robot's voice command, e.g. ``{"text": "Open 13"}``."""
        return _frame(monitor.open(parse_command(body.text, monitor.n_cells)))

    @app_routes.get("/frame")
    async def frame(monitor: MonitorDep) -> Frame:
        return _frame(monitor.shown)

    @app_routes.get("/frame.png", response_class=Response)
    async def frame_png(display: DisplayDep, monitor: MonitorDep) -> Response:
        shown = monitor.shown
        headers = {FRAME_HEADER: str(shown.frame), "Cache-Control": "no-store"}
        return Response(display.png(shown.cell), media_type=PNG, headers=headers)

    @app_routes.get("/events", response_class=EventSourceResponse,
                    responses=event_stream("the frame shown now, then a frame event per change"))
    async def events(monitor: MonitorDep) -> EventSourceResponse:
        """Server-sent events: the current frame, then one ``frame`` event per change."""

        async def stream() -> AsyncIterator[dict]:
            async for shown in monitor.watch():
                yield {"event": "frame", "id": str(shown.frame), "data": _frame(shown).model_dump_json()}

        return EventSourceResponse(stream(), ping=15)

    @app_routes.get("/", response_class=HTMLResponse)
    async def kiosk() -> HTMLResponse:
        return HTMLResponse(KIOSK_HTML)

    # the named monitors first: simulated sessions call them every step, and the routes are
    # matched in order (no root route starts with /monitors/, so the order changes no answer)
    app.include_router(app_routes, prefix="/monitors/{monitor}", dependencies=[Depends(_monitor_path)])
    app.include_router(app_routes)
    return app
