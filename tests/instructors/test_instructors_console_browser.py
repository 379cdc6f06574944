"""The human instructor's console in a real headless browser: a person's click answers the robot."""

import asyncio

import pytest
from servers import running_server

from services.instructors.app import create_app
from services.instructors.client import InstructorsClient
from services.instructors.settings import InstructorSettings

pytestmark = pytest.mark.browser

WAIT_MS = 15_000


async def test_a_click_in_the_console_is_the_human_suggestion(screen_url, chromium):
    settings = InstructorSettings(screen_url=screen_url, human_timeout=30)
    with running_server(create_app(settings)) as url:
        async with InstructorsClient(url) as client:
            page = await chromium.new_page(viewport={"width": 1000, "height": 900})
            await page.goto(url + "/console")
            await page.wait_for_function(
                "document.querySelectorAll('#grid button').length === 20", timeout=WAIT_MS
            )
            assert await page.locator("#grid button").first.is_disabled()  # nobody asks yet

            asked = asyncio.create_task(client.suggest("human", 8, timeout=30))
            cell = page.locator('#grid button[data-cell="13"]')
            await cell.wait_for(state="visible", timeout=WAIT_MS)
            await page.wait_for_function(
                "!document.querySelector('#grid button').disabled", timeout=WAIT_MS
            )
            assert "The robot is at cell 8" in await page.text_content("#question")
            assert await page.locator('#grid button[data-cell="8"]').get_attribute("class") == "current"
            await page.wait_for_function(  # the cells' pictures come from the screen service
                "[...document.querySelectorAll('#grid img')].every(i => i.naturalWidth === 512)",
                timeout=WAIT_MS,
            )
            await page.screenshot(path="/tmp/console.png")
            await cell.click()
            suggestion = await asyncio.wait_for(asked, 30)
            assert (suggestion.instructor, suggestion.state, suggestion.next_state) == ("human", 8, 13)
            await page.wait_for_function(
                "document.getElementById('status').textContent.startsWith('Sent cell 13')", timeout=WAIT_MS
            )


async def test_with_a_shared_token_the_console_answers_with_it(screen_url, chromium, monkeypatch):
    monkeypatch.setenv("TRUSTLAB_TOKEN", "lab-secret")
    settings = InstructorSettings(screen_url=screen_url, human_timeout=30)
    with running_server(create_app(settings)) as url:
        async with InstructorsClient(url) as client:
            page = await chromium.new_page()
            await page.goto(url + "/console#token=lab-secret")
            asked = asyncio.create_task(client.suggest("human", 2, timeout=30))
            # the grid is drawn once the page has read the scene: wait for a button, then for it to wake
            await page.wait_for_function(
                "document.querySelector('#grid button') && !document.querySelector('#grid button').disabled",
                timeout=WAIT_MS)
            assert "token" not in page.url  # taken out of the address bar
            await page.locator('#grid button[data-cell="9"]').click()
            assert (await asyncio.wait_for(asked, 30)).next_state == 9
            # a console opened without it is refused, and says why
            other = await chromium.new_page()
            await other.goto(url + "/console")
            asked = asyncio.create_task(client.suggest("human", 2, timeout=5))
            await other.wait_for_function("!document.querySelector('#grid button').disabled", timeout=WAIT_MS)
            await other.locator('#grid button[data-cell="9"]').click()
            await other.wait_for_function(
                "document.getElementById('status').textContent.startsWith('Not sent')", timeout=WAIT_MS)
            asked.cancel()
