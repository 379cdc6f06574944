"""The whole system over real loopback HTTP: memory, screen, instructors (and agent) servers."""

from __future__ import annotations

import contextlib

import pytest

from services.common.testing import running_server
from services.instructors.app import create_app as instructors_app
from services.instructors.settings import InstructorSettings
from services.memory.app import create_app as memory_app
from services.screen.app import create_app as screen_app


@pytest.fixture(scope="module")
def services():
    """URLs of running memory, screen and instructor services (uvicorn on loopback)."""
    with contextlib.ExitStack() as stack:
        screen = stack.enter_context(running_server(screen_app()))
        memory = stack.enter_context(running_server(memory_app()))
        instructors = stack.enter_context(running_server(instructors_app(InstructorSettings(screen_url=screen))))
        yield {"screen": screen, "memory": memory, "instructors": instructors}
