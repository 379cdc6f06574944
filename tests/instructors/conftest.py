"""Fixtures for the instructor tests: a real screen service to learn the scene from."""

import pytest
from servers import running_server

from services.screen.app import create_app as create_screen
from services.screen.settings import ScreenSettings


@pytest.fixture(scope="session")
def screen_url():
    with running_server(create_screen(ScreenSettings())) as url:
        yield url
