"""The agent's control API: start sessions and experiments, follow them, resume them."""

from __future__ import annotations

import asyncio
import json
from contextlib import asynccontextmanager
from typing import Annotated

import httpx
from fastapi import Depends, FastAPI, Query, Request
from sse_starlette.sse import EventSourceResponse

from services.common.auth import require_token
from services.common.http import BodyLimitMiddleware, NotFound, errors, event_stream, install_error_handlers

from .manager import SessionManager
from .results import experiment_info, run_record, session_info
from .schemas import (SAFE_INT, ExperimentCreate, ExperimentInfo, SessionCreate, SessionCreated, SessionInfo)
from .settings import AgentSettings
from .store import Store


async def _manager(request: Request) -> SessionManager:
    return request.app.state.manager


Manager = Annotated[SessionManager, Depends(_manager)]


async def _known_session(session_id: str, m: Manager) -> dict:
    row = m.store.session(session_id)
    if row is None:
        raise NotFound(f"no session {session_id!r}")
    return row


Session = Annotated[dict, Depends(_known_session)]


def create_app(settings: AgentSettings | None = None,
               transports: dict[str, httpx.AsyncBaseTransport] | None = None) -> FastAPI:
    """``transports`` wires the agent to in-process apps (httpx ASGI transports) instead of URLs."""
    settings = settings or AgentSettings()

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        store = Store(settings.db)
        manager = SessionManager(settings, store, transports)
        app.state.store, app.state.manager = store, manager
        await manager.start()
        try:
            yield
        finally:
            await manager.stop()
            store.close()

    app = FastAPI(title="TrustLab agent", version="0.1.0", lifespan=lifespan,
                  description="SARSA on an energy-based internal reward, driving a (simulated) Pepper.")
    app.add_middleware(BodyLimitMiddleware, max_bytes=1024 * 1024)
    install_error_handlers(app)
    needs_token = require_token()

    @app.get("/healthz")
    async def healthz(m: Manager) -> dict:
        running = sum(1 for t in m.tasks.values() if not t.done())
        return {"status": "ok", "service": "agent", "sessions_running": running}

    @app.post("/sessions", response_model=SessionCreated, status_code=201, dependencies=needs_token,
              responses=errors(503))
    async def create_session(req: SessionCreate, m: Manager) -> SessionCreated:
        return SessionCreated(id=await m.create_session(req), status="running")

    @app.get("/sessions", response_model=list[SessionInfo])
    async def list_sessions(m: Manager) -> list[SessionInfo]:
        return [session_info(row) for row in m.store.sessions()]

    @app.get("/sessions/{session_id}", response_model=SessionInfo, responses=errors(404))
    async def get_session(row: Session) -> SessionInfo:
        return session_info(row)

    @app.get("/sessions/{session_id}/steps", responses=errors(404))
    async def get_steps(row: Session, m: Manager,
                        offset: Annotated[int, Query(ge=0, le=SAFE_INT, description="steps after this one")] = 0,
                        limit: Annotated[int | None, Query(ge=1, le=1_000_000)] = None) -> list[dict]:
        return m.store.steps(row["id"], offset=offset, limit=limit)

    @app.get("/sessions/{session_id}/record", responses=errors(404))
    async def get_record(row: Session, m: Manager) -> dict:
        """The finished session as a run record: what `trustlab analyze` reads."""
        return run_record(row, m.store.steps(row["id"])).to_dict()

    @app.post("/sessions/{session_id}/resume", response_model=SessionInfo, dependencies=needs_token,
              responses=errors(404, 409, 503))
    async def resume(row: Session, m: Manager) -> SessionInfo:
        return session_info(await m.resume(row["id"]))

    @app.get("/sessions/{session_id}/events", response_class=EventSourceResponse,
             responses=event_stream("a status event, a step event per recorded step, then end") | errors(404))
    async def events(row: Session, m: Manager) -> EventSourceResponse:
        """Server-sent events: one ``step`` event per recorded step, then ``end``."""
        session_id = row["id"]
        queue = m.watch(session_id)

        async def stream():
            try:
                current = m.store.session(session_id)
                yield {"event": "status", "data": session_info(current).model_dump_json()}
                if current["status"] in ("done", "failed"):
                    return
                while True:
                    record = await queue.get()
                    if record is None:
                        yield {"event": "end", "data": session_info(m.store.session(session_id)).model_dump_json()}
                        return
                    yield {"event": "step", "data": json.dumps(record)}
            finally:
                m.unwatch(session_id, queue)

        return EventSourceResponse(stream())

    @app.post("/experiments", response_model=ExperimentInfo, status_code=201, dependencies=needs_token,
              responses=errors(503))
    async def create_experiment(req: ExperimentCreate, m: Manager) -> ExperimentInfo:
        experiment_id, _ = await m.create_experiment(req)
        return experiment_info(m.store, experiment_id)

    @app.get("/experiments/{experiment_id}", response_model=ExperimentInfo, responses=errors(404))
    async def get_experiment(experiment_id: str, m: Manager) -> ExperimentInfo:
        return await asyncio.to_thread(experiment_info, m.store, experiment_id, True)

    return app
