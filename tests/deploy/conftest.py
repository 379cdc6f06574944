"""Deployment tests: `trustlab up`, the compose files, and compose on a real engine."""


def pytest_configure(config):
    config.addinivalue_line(
        "markers", "docker: starts a Docker engine and builds the image (minutes); deselect with -m 'not docker'")
