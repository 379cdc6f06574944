"""The whole system in one process: the four FastAPI apps wired by httpx ASGI transports.

No sockets: what `trustlab experiment --transport inprocess` and the sweeps use. The apps,
routes and schemas are exactly those served over HTTP (trustlab/core.py has the services'
core modules without them: `--transport core`, the Gymnasium env).
"""

from __future__ import annotations

import contextlib
from pathlib import Path

import httpx

from services.agent.app import create_app as agent_app
from services.agent.settings import AgentSettings
from services.instructors.app import create_app as instructors_app
from services.instructors.settings import InstructorSettings
from services.memory.app import create_app as memory_app
from services.memory.settings import memory_settings
from services.screen.app import create_app as screen_app
from services.screen.settings import ScreenSettings

BASE = {name: f"http://{name}.inprocess" for name in ("memory", "instructors", "screen", "agent")}


@contextlib.asynccontextmanager
async def inprocess_system(*, scene: Path | None = None, db: Path | str = ":memory:",
                           agent_settings: dict | None = None, perception: str | None = None):
    """Yields {name: httpx.AsyncClient} for the four services, lifespans run; ``perception``
    the memory's profile (default: its settings')."""
    screen = screen_app(ScreenSettings(scene=scene))
    memory = memory_app(memory_settings(perception, scene=scene))
    transports = {"screen": httpx.ASGITransport(app=screen), "memory": httpx.ASGITransport(app=memory)}
    instructors = instructors_app(InstructorSettings(screen_url=BASE["screen"]),
                                  screen_transport=transports["screen"])
    transports["instructors"] = httpx.ASGITransport(app=instructors)
    agent = agent_app(AgentSettings(db=db, memory_url=BASE["memory"], screen_url=BASE["screen"],
                                    instructors_url=BASE["instructors"], **(agent_settings or {})),
                      transports=transports)
    transports["agent"] = httpx.ASGITransport(app=agent)
    async with contextlib.AsyncExitStack() as stack:
        for app in (screen, memory, instructors, agent):
            await stack.enter_async_context(app.router.lifespan_context(app))
        clients = {}
        for name, transport in transports.items():
            clients[name] = await stack.enter_async_context(
                httpx.AsyncClient(transport=transport, base_url=BASE[name], timeout=30))
        yield clients
