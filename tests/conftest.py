"""Fixtures shared across the test tree."""

from __future__ import annotations

import shutil

import pytest

from services.common.scene import default_scene, save_scene

#: what chromium needs on these machines (no sandbox as root, no background networking)
CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]


@pytest.fixture
async def chromium():
    """A headless Debian chromium driven by playwright (never a downloaded browser)."""
    path = shutil.which("chromium") or shutil.which("chromium-browser")
    if path is None:
        pytest.skip("no chromium installed (apt-get install chromium)")
    api = pytest.importorskip("playwright.async_api", reason="playwright is not installed (pip install -e '.[dev]')")
    async with api.async_playwright() as pw:
        browser = await pw.chromium.launch(executable_path=path, args=CHROMIUM_ARGS)
        try:
            yield browser
        finally:
            await browser.close()


@pytest.fixture(scope="session")
def saved_scene(tmp_path_factory):
    """The built-in scene saved as a scene folder (read-only by convention)."""
    path = tmp_path_factory.mktemp("scenes") / "default"
    save_scene(default_scene(), path)
    return path


@pytest.fixture
def scene_folder(saved_scene, tmp_path):
    """A fresh, writable copy of the saved built-in scene, for a test to break."""
    path = tmp_path / "scene"
    shutil.copytree(saved_scene, path)
    return path
