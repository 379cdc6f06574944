"""The screen service over real loopback HTTP (uvicorn), through ScreenClient and raw httpx."""

import json
from dataclasses import replace

import httpx
import numpy as np
import pytest
from servers import running_server

from domain.imaging import decode_image
from services.common.errors import ServiceError
from services.common.scene import Scene, default_scene, save_scene
from services.screen.app import create_app
from services.screen.client import ScreenClient
from services.screen.render import grid_size
from services.screen.settings import ScreenSettings

SCENE = default_scene()


@pytest.fixture(scope="module")
def url():
    with running_server(create_app(ScreenSettings())) as base:
        yield base


@pytest.fixture
async def screen(url):
    async with ScreenClient(url) as client:
        yield client


@pytest.fixture
async def http(url):
    async with httpx.AsyncClient(base_url=url, timeout=10) as client:
        yield client


def small_scene() -> Scene:
    """A 2x3 scene made from the default one: cells 9, 2, 3, 0, 4, 13 (stored at 0, 3, 5)."""
    picked = [9, 2, 3, 0, 4, 13]
    cells = [replace(SCENE.cells[old], id=new) for new, old in enumerate(picked)]
    return Scene(2, 3, cells, dict(SCENE.memory), [SCENE.images[old] for old in picked])


async def test_health_names_the_scene(screen):
    health = await screen.healthz()
    assert health == {"status": "ok", "service": "screen", "fingerprint": SCENE.fingerprint, "cells": 20}


async def test_scene_is_the_layout_with_fingerprint_and_stored_cells(screen, http):
    layout = await screen.scene()
    assert (layout.rows, layout.cols, layout.fingerprint) == (4, 5, SCENE.fingerprint)
    assert layout.stored_cells == [0, 1, 9, 11, 13]
    raw = (await http.get("/scene")).json()
    assert raw["cells"] == SCENE.layout()["cells"]  # params as extra keys, as in layout.json
    assert layout.cells[2].params == {"level": "heavy", "noise": 0.5, "channels": 3, "grain": 1, "seed": 2023}
    assert layout.cells[3].params == {"boxes": SCENE.cell(3).params["boxes"]}


async def test_scene_etag_revalidates(screen, http):
    first = await http.get("/scene")
    etag = first.headers["ETag"]
    assert etag == f'"{SCENE.fingerprint}"'
    for header in (etag, f"W/{etag}", f'"other", {etag}', "*"):
        again = await http.get("/scene", headers={"If-None-Match": header})
        assert again.status_code == 304 and again.content == b"" and again.headers["ETag"] == etag
    assert (await http.get("/scene", headers={"If-None-Match": '"stale"'})).status_code == 200
    assert await screen.scene(if_none_match=SCENE.fingerprint) is None
    assert (await screen.scene(if_none_match="stale")).fingerprint == SCENE.fingerprint


async def test_pictures_are_the_grid_and_the_exact_cell_images(screen, http):
    grid = decode_image(await screen.scene_png(), grayscale=True)
    assert grid.shape == grid_size(4, 5)
    for cell in range(20):
        answer = await http.get(f"/cells/{cell}.png")
        assert answer.headers["content-type"] == "image/png"
        assert np.array_equal(decode_image(answer.content, grayscale=True), SCENE.images[cell])


async def test_opening_numbers_frames_and_frame_png_shows_the_cell(screen):
    start = (await screen.frame()).frame
    opened = await screen.open(13)
    assert (opened.cell, opened.frame) == (13, start + 1)
    said = await screen.command("Open seven.")
    assert (said.cell, said.frame) == (7, start + 2)
    assert said.at >= opened.at
    now = await screen.frame()
    assert now == said
    png, number = await screen.frame_png()
    assert number == start + 2
    assert np.array_equal(decode_image(png, grayscale=True), SCENE.images[7])


async def test_before_any_open_the_monitor_shows_the_grid():
    with running_server(create_app(ScreenSettings())) as fresh:
        async with ScreenClient(fresh) as screen:
            frame = await screen.frame()
            png, number = await screen.frame_png()
            assert (frame.cell, frame.frame, number) == (None, 0, 0)
            assert png == await screen.scene_png()


@pytest.mark.parametrize(
    ("method", "path", "body", "status", "says"),
    [
        ("GET", "/cells/20.png", None, 404, "no cell 20: cells are numbered 0..19"),
        ("GET", "/cells/-1.png", None, 404, "no cell -1"),
        ("GET", "/cells/x.png", None, 422, "path.cell: Input should be a valid integer"),
        ("POST", "/open/20", None, 422, "there is no cell 20; the grid has cells 0 to 19"),
        ("POST", "/open/-1", None, 422, "there is no cell -1"),
        ("POST", "/open/seven", None, 422, "path.cell: Input should be a valid integer"),
        ("POST", "/command", {"text": "Open twenty"}, 422, "there is no cell 20"),
        ("POST", "/command", {"text": "jump 3"}, 422, "is not an open command"),
        ("POST", "/command", {"text": "open"}, 422, "names no cell"),
        ("POST", "/command", {}, 422, "text: Field required"),
        ("POST", "/command", {"text": 13}, 422, "text: Input should be a valid string"),
        ("POST", "/command", {"text": "open " + "9" * 300}, 422, "at most 200 characters"),
        ("GET", "/nowhere", None, 404, "Not Found"),
    ],
)
async def test_refusals_are_json_with_a_message(http, method, path, body, status, says):
    before = (await http.get("/frame")).json()
    answer = await http.request(method, path, json=body)
    assert answer.status_code == status
    assert says in answer.json()["detail"]
    assert (await http.get("/frame")).json() == before  # a refusal opens nothing


async def test_refuses_broken_json_and_huge_bodies(http):
    broken = await http.post("/command", content=b'{"text": "open', headers={"content-type": "application/json"})
    assert broken.status_code == 422 and "JSON" in broken.json()["detail"]
    huge = await http.post("/command", content=b"x" * 10_000, headers={"content-type": "application/json"})
    assert huge.status_code == 413 and "too large" in huge.json()["detail"]


async def test_client_raises_service_error_with_the_message(screen):
    with pytest.raises(ServiceError) as info:
        await screen.command("open twenty")
    assert info.value.status == 422 and "there is no cell 20" in str(info.value)


async def read_events(lines, count):
    """The next ``count`` server-sent events from an iterator over a stream's lines, as dicts."""
    events, event = [], {}
    async for line in lines:
        if not line:
            if event:
                events.append(event)
                event = {}
                if len(events) == count:
                    return events
        elif not line.startswith(":"):
            field, _, value = line.partition(":")
            event[field] = value.removeprefix(" ")
    raise AssertionError(f"stream ended after {len(events)} events")


async def test_events_send_the_current_frame_then_each_change(url, http):
    async with httpx.AsyncClient(base_url=url, timeout=10) as watcher:
        async with watcher.stream("GET", "/events") as stream:
            assert stream.headers["content-type"].startswith("text/event-stream")
            lines = stream.aiter_lines()
            [now] = await read_events(lines, 1)
            current = json.loads(now["data"])
            assert now["event"] == "frame" and current == (await http.get("/frame")).json()
            await http.post("/open/5")
            await http.post("/command", json={"text": "open five"})
            changes = await read_events(lines, 2)
    frames = [json.loads(e["data"]) for e in changes]
    assert [(f["cell"], f["frame"]) for f in frames] == [(5, current["frame"] + 1), (5, current["frame"] + 2)]
    assert [e["id"] for e in changes] == [str(f["frame"]) for f in frames]


@pytest.mark.parametrize("how", ["settings", "env"])
async def test_serves_a_scene_folder(tmp_path, monkeypatch, how):
    folder = tmp_path / "scene"
    save_scene(small_scene(), folder)
    if how == "env":
        monkeypatch.setenv("TRUSTLAB_SCREEN_SCENE", str(folder))
        app = create_app()
    else:
        app = create_app(ScreenSettings(scene=folder))
    with running_server(app) as custom:
        async with ScreenClient(custom) as screen:
            layout = await screen.scene()
            assert (layout.rows, layout.cols, layout.stored_cells) == (2, 3, [0, 3, 5])
            assert layout.fingerprint == small_scene().fingerprint != SCENE.fingerprint
            assert decode_image(await screen.scene_png(), grayscale=True).shape == grid_size(2, 3)
            assert (await screen.command("open five")).cell == 5
            with pytest.raises(ServiceError, match="there is no cell 6; the grid has cells 0 to 5"):
                await screen.command("open six")
