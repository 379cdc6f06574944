"""Run an ASGI app under a real uvicorn server on a loopback port, in a thread.

Used by the tests and benchmarks for real-HTTP checks (not a mock: the same server
the CLI runs, only in-process so a test can start and stop it quickly).
"""

from __future__ import annotations

import contextlib
import socket
import threading
import time
from collections.abc import Iterator

import uvicorn


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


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
