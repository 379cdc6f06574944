"""The agent's control API: start sessions and experiments, follow them, resume or cancel them."""

from __future__ import annotations

import asyncio
import json
from contextlib import asynccontextmanager
from typing import Annotated

import httpx
from fastapi import Depends, FastAPI, Query, Request
from sse_starlette.sse import EventSourceResponse

from domain.errors import NotFound
from services.common.auth import require_token
from services.common.http import BodyLimitMiddleware, errors, event_stream, install_error_handlers

from .manager import SessionManager
from .results import experiment_info, run_record, session_info
from .schemas import SAFE_INT, ExperimentCreate, ExperimentInfo, SessionCreate, SessionCreated, SessionInfo, Status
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
        """``sessions_resumed``: the unfinished sessions it found in its database at start."""
        return {"status": "ok", "service": "agent", "sessions_running": len(m.slots.stepping),
                "sessions_queued": len(m.slots.waiting), "sessions_resumed": m.resumed}

    @app.post("/sessions", response_model=SessionCreated, status_code=201, dependencies=needs_token,
              responses=errors(503))
    async def create_session(req: SessionCreate, m: Manager) -> SessionCreated:
        """``running`` when a slot is free, else ``queued`` (it starts once one is)."""
        session_id = await m.create_session(req)
        return SessionCreated(id=session_id, status=m.store.session(session_id)["status"])

    @app.get("/sessions", response_model=list[SessionInfo])
    async def list_sessions(m: Manager, status: Annotated[Status | None, Query(
            description="only the sessions of this status")] = None) -> list[SessionInfo]:
        positions = m.slots.positions()
        return [session_info(row, positions.get(row["id"])) for row in m.store.sessions(status=status)]

    @app.get("/sessions/{session_id}", response_model=SessionInfo, responses=errors(404))
    async def get_session(row: Session, m: Manager) -> SessionInfo:
        return session_info(row, m.queue_position(row["id"]))

    @app.get("/sessions/{session_id}/steps", responses=errors(404))
    async def get_steps(row: Session, m: Manager,
                        offset: Annotated[int, Query(ge=0, le=SAFE_INT, description="steps after this one")] = 0,
                        limit: Annotated[int | None, Query(ge=1, le=1_000_000)] = None) -> list[dict]:
        return m.store.steps(row["id"], offset=offset, limit=limit)

    @app.get("/sessions/{session_id}/record", responses=errors(404, 409))
    async def get_record(row: Session, m: Manager) -> dict:
        """The finished session as a run record: what `trustlab analyze` reads."""
        return run_record(row, m.store.steps(row["id"])).to_dict()

    @app.post("/sessions/{session_id}/resume", response_model=SessionInfo, dependencies=needs_token,
              responses=errors(404, 409, 503))
    async def resume(row: Session, m: Manager) -> SessionInfo:
        return session_info(await m.resume(row["id"]), m.queue_position(row["id"]))

    @app.post("/sessions/{session_id}/cancel", response_model=SessionInfo, dependencies=needs_token,
              responses=errors(404, 409))
    async def cancel(row: Session, m: Manager) -> SessionInfo:
        """Stop the session at a step boundary; its steps are kept, it is never resumed (409 if done)."""
        return session_info(await m.cancel_session(row["id"]))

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
                if current["status"] in ("done", "failed", "cancelled"):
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
        return experiment_info(m.store, experiment_id, queue_positions=m.slots.positions())

    @app.get("/experiments/{experiment_id}", response_model=ExperimentInfo, responses=errors(404))
    async def get_experiment(experiment_id: str, m: Manager) -> ExperimentInfo:
        return await asyncio.to_thread(experiment_info, m.store, experiment_id, True, m.slots.positions())

    @app.post("/experiments/{experiment_id}/cancel", response_model=ExperimentInfo, dependencies=needs_token,
              responses=errors(404))
    async def cancel_experiment(experiment_id: str, m: Manager) -> ExperimentInfo:
        """Cancel every session of the experiment that has not finished; their steps are kept."""
        await m.cancel_experiment(experiment_id)
        return experiment_info(m.store, experiment_id)

    return app
