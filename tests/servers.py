"""Servers for the tests: an ASGI app under a real uvicorn server on a loopback port, in a
thread, and the four services so (not a mock: the same server the CLI runs, only
in-process so a test can start and stop it quickly); an app behind httpx's ASGI transport.

Imported as ``servers`` (tests/ is on the path, as for every helper here).
"""

from __future__ import annotations

import contextlib
import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import uvicorn

from services.agent.app import create_app as agent_app
from services.agent.settings import AgentSettings
from services.instructors.app import create_app as instructors_app
from services.instructors.settings import InstructorSettings
from services.memory.app import create_app as memory_app
from services.screen.app import create_app as screen_app


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def refused_url() -> Iterator[str]:
    """The URL of a service that is down: a loopback port held, bound but not listening, for the
    block, so that a connection to it is refused and no server started meanwhile (on
    :func:`free_port`'s next port, say) answers there instead."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        yield f"http://127.0.0.1:{s.getsockname()[1]}"


@contextlib.contextmanager
def running_server(app, port: int | None = None, timeout: float = 30.0) -> Iterator[str]:
    """Serve ``app`` on 127.0.0.1 and yield its base URL; stop it on exit."""
    port = port or free_port()
    config = uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning", lifespan="on")
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + timeout
    while not server.started:
        if not thread.is_alive():
            raise RuntimeError(f"server on port {port} failed to start")
        if time.monotonic() > deadline:
            server.should_exit = True
            raise TimeoutError(f"server on port {port} did not start in {timeout}s")
        time.sleep(0.02)
    try:
        yield f"http://127.0.0.1:{port}"
    finally:
        server.should_exit = True
        thread.join(timeout=10)


@contextlib.contextmanager
def loopback_system(*, db: Path | str | None = None, **agent_settings):
    """The loopback-HTTP twin of :func:`trustlab.system.inprocess_system`: each app under a real
    uvicorn server on a free port, in threads. Yields {name: URL}; the agent only when ``db`` is given."""
    with contextlib.ExitStack() as stack:
        urls = {"screen": stack.enter_context(running_server(screen_app()))}
        urls["memory"] = stack.enter_context(running_server(memory_app()))
        urls["instructors"] = stack.enter_context(
            running_server(instructors_app(InstructorSettings(screen_url=urls["screen"]))))
        if db is not None:
            urls["agent"] = stack.enter_context(running_server(agent_app(AgentSettings(
                db=db, memory_url=urls["memory"], screen_url=urls["screen"],
                instructors_url=urls["instructors"], **agent_settings))))
        yield urls


@contextlib.asynccontextmanager
async def inprocess_client(app, base_url: str = "http://inprocess"):
    """An httpx.AsyncClient wired to ``app`` through the ASGI transport, lifespan run.

    No sockets: the same app, routes and schemas as over HTTP, for fast runs and tests.
    """
    import httpx

    async with app.router.lifespan_context(app):
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(transport=transport, base_url=base_url) as client:
            yield client


def edit_layout(folder, change) -> None:
    """Rewrite a scene folder's layout.json through ``change(doc)`` (tests breaking scenes)."""
    import json
    from pathlib import Path

    path = Path(folder) / "layout.json"
    doc = json.loads(path.read_text())
    change(doc)
    path.write_text(json.dumps(doc))
