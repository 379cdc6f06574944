"""The kiosk page in a real headless browser (Debian's chromium, driven by playwright).

Open the page, open a cell over HTTP, and see the page change without a reload: the DOM
(which picture is shown, loaded) and the pixels (a screenshot, saved to /tmp/kiosk.png).
"""

from pathlib import Path

import httpx
import pytest
from servers import running_server

from services.screen.app import create_app
from services.screen.settings import ScreenSettings

pytestmark = pytest.mark.browser

SCREENSHOT = Path("/tmp/kiosk.png")
WAIT_MS = 15_000


async def test_kiosk_shows_the_grid_then_the_opened_cell_live(chromium):
    with running_server(create_app(ScreenSettings())) as url:
        async with httpx.AsyncClient(base_url=url, timeout=10) as http:
            page = await chromium.new_page(viewport={"width": 1024, "height": 768})
            await page.goto(url + "/")
            await page.wait_for_function(
                "document.body.dataset.connected === 'yes' && document.body.dataset.shown === '0'",
                timeout=WAIT_MS,
            )
            assert await page.evaluate("document.body.dataset.cell") == "grid"
            assert await page.evaluate("document.getElementById('screen').naturalWidth") == 836
            before = await page.screenshot()

            opened = (await http.post("/command", json={"text": "Open 13"})).json()
            await page.wait_for_function(
                f"document.body.dataset.shown === '{opened['frame']}'", timeout=WAIT_MS
            )
            shown = await page.evaluate(
                "({cell: document.body.dataset.cell, src: document.getElementById('screen').src,"
                " width: document.getElementById('screen').naturalWidth})"
            )
            assert shown == {"cell": "13", "src": url + "/cells/13.png", "width": 512}
            after = await page.screenshot(path=str(SCREENSHOT))
            assert after != before

            again = (await http.post("/open/13")).json()  # the same picture, a new frame
            await page.wait_for_function(
                f"document.body.dataset.shown === '{again['frame']}'", timeout=WAIT_MS
            )
            navigations = await page.evaluate("performance.getEntriesByType('navigation').length")
            assert navigations == 1  # changed in place, never reloaded
