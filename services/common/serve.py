"""Run one service under uvicorn: what `trustlab serve NAME`, `trustlab up` and compose run."""

from __future__ import annotations

import importlib

#: name -> (module with ``create_app``, default port); ports are fixed by DESIGN.
SERVICES: dict[str, tuple[str, int]] = {
    "memory": ("services.memory.app", 8001),
    "instructors": ("services.instructors.app", 8002),
    "screen": ("services.screen.app", 8003),
    "agent": ("services.agent.app", 8004),
}

#: the environment variable through which the agent (and the CLI) finds each service.
URL_ENV: dict[str, str] = {name: f"TRUSTLAB_{name.upper()}_URL" for name in SERVICES}

DEFAULT_HOST = "127.0.0.1"


def default_url(name: str, host: str = DEFAULT_HOST) -> str:
    return f"http://{host}:{SERVICES[name][1]}"


def app_factory(name: str):
    if name not in SERVICES:
        raise KeyError(f"unknown service {name!r}; choose one of {', '.join(SERVICES)}")
    module = importlib.import_module(SERVICES[name][0])
    return module.create_app


def serve(name: str, host: str = DEFAULT_HOST, port: int | None = None, log_level: str = "info") -> None:
    import cv2
    import uvicorn

    # one service, one event loop, one core: OpenCV's own threads on each film or image would
    # contend with the other services for the cores (docs/performance.md, "25 December (afternoon)")
    cv2.setNumThreads(1)
    factory = app_factory(name)
    uvicorn.run(
        factory(),
        host=host,
        port=port or SERVICES[name][1],
        log_level=log_level,
        timeout_graceful_shutdown=5,
    )
