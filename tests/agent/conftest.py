"""The whole system over real loopback HTTP: memory, screen, instructors (and agent) servers."""

from __future__ import annotations

import pytest
from servers import loopback_system


@pytest.fixture(scope="module")
def services():
    """URLs of running memory, screen and instructor services (uvicorn on loopback)."""
    with loopback_system() as urls:
        yield urls
