"""Fixtures shared across the test tree."""

from __future__ import annotations

import shutil

import pytest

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
