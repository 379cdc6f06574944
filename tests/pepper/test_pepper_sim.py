"""The simulated Pepper against the real screen service over loopback HTTP (its frames
fetched by the screen's client), and on the screen's core in-process."""

import contextlib

import httpx
import numpy as np
import pytest
from fastapi import FastAPI, Response
from servers import free_port, running_server

from clients.pepper.camera import CameraModel
from clients.pepper.robot import RobotError
from clients.pepper.sim import FRAMES, FrameCache, SimulatedPepper
from services.common.scene import default_scene
from services.memory.preprocess import to_bipolar
from services.screen.client import ScreenClient
from services.screen.display import Display
from trustlab.core import CoreScreen

SCENE = default_scene()


@contextlib.asynccontextmanager
async def robot_at(url, http=None, **kw):
    """A simulated robot filming the monitor at ``url``, its frames fetched by the screen's client."""
    screen = ScreenClient(url, http=http)
    robot = SimulatedPepper(screen.frame_png, where=f"{url}/frame.png", **kw)
    try:
        yield robot
    finally:
        await robot.close()
        await screen.aclose()


@pytest.fixture
async def http():
    async with httpx.AsyncClient(timeout=10) as client:
        yield client


async def test_capture_films_the_cell_the_screen_shows(screen_url, http):
    async with robot_at(screen_url) as robot:
        for cell in (13, 4):
            await robot.say(f"Open {cell}")
            opened = (await http.post(f"{screen_url}/command", json={"text": f"Open {cell}"})).json()
            image = await robot.capture(np.random.default_rng(1))
            assert image.shape == (480, 640) and image.dtype == np.uint8  # gray, as kYuv
            assert robot.last_frame_number == opened["frame"]
            distance = int((to_bipolar(image) != to_bipolar(SCENE.images[cell])).sum())
            assert distance <= 48
        assert list(robot.utterances) == ["Open 13", "Open 4"]


async def test_the_same_draws_the_same_images_and_other_draws_other_noise(screen_url, http):
    await http.post(f"{screen_url}/open/9")
    async with robot_at(screen_url) as a, robot_at(screen_url, http=http) as b:
        first = [await a.capture(np.random.default_rng(seed)) for seed in (5, 6)]
        second = [await b.capture(np.random.default_rng(seed)) for seed in (5, 6)]
    assert all(np.array_equal(x, y) for x, y in zip(first, second))
    assert not np.array_equal(first[0], first[1])
    assert not http.is_closed, "a shared client is not the robot's to close"


async def test_over_http_and_on_the_core_screen_the_robot_films_the_same(screen_url, http):
    """The frames' source is a plain callable: the screen's client, or the screen's core."""
    core = CoreScreen(Display.of(SCENE))
    robot = SimulatedPepper(core.frame_png)
    await core.command("Open 11")
    await http.post(f"{screen_url}/open/11")
    async with robot_at(screen_url) as remote:
        assert np.array_equal(await robot.capture(np.random.default_rng(3)),
                              await remote.capture(np.random.default_rng(3)))
    assert robot.last_frame_number == core.monitor.shown.frame == 1
    assert np.array_equal(await SimulatedPepper(core.frame_png, camera=None).capture(), SCENE.images[11])


async def test_camera_model_is_used(screen_url):
    async with robot_at(screen_url, camera=CameraModel(width=320, height=240)) as robot:
        assert (await robot.capture(np.random.default_rng(0))).shape == (240, 320)


async def test_a_bgr_camera_films_what_the_gray_one_does_in_colour(screen_url, http):
    await http.post(f"{screen_url}/open/6")
    async with robot_at(screen_url, http=http) as gray, \
            robot_at(screen_url, http=http, camera=CameraModel(color="bgr")) as bgr:
        y, image = await gray.capture(np.random.default_rng(2)), await bgr.capture(np.random.default_rng(2))
    assert image.shape == (480, 640, 3)
    # the same draws: the same picture, but for sensor noise drawn per channel
    assert int((to_bipolar(y) != to_bipolar(image)).sum()) <= 16


def test_decoded_frames_are_read_only_and_shared():
    png = Display.of(SCENE).png(3)
    frame = FRAMES.decode(png)
    assert not frame.flags.writeable and np.array_equal(frame, SCENE.images[3])
    assert FRAMES.decode(bytes(png)) is frame
    small = FrameCache(kept=2)
    first = small.decode(Display.of(SCENE).png(0))
    for cell in (1, 2):
        small.decode(Display.of(SCENE).png(cell))
    assert small.decode(Display.of(SCENE).png(0)) is not first  # the oldest was dropped


async def test_no_screen_service_is_a_robot_error_naming_the_url():
    url = f"http://127.0.0.1:{free_port()}"
    async with robot_at(url) as robot:
        with pytest.raises(RobotError, match=f"{url}/frame.png"):
            await robot.capture()


async def test_an_error_answer_is_a_robot_error(screen_url):
    async with robot_at(f"{screen_url}/nowhere") as robot:
        with pytest.raises(RobotError, match="404") as info:
            await robot.capture()
        assert f"{screen_url}/nowhere/frame.png" in str(info.value)


async def test_a_closed_robot_refuses(screen_url):
    async with robot_at(screen_url) as robot:
        pass
    await robot.close()  # idempotent
    with pytest.raises(RobotError, match="closed"):
        await robot.capture()
    with pytest.raises(RobotError, match="closed"):
        await robot.say("Open 1")


def broken_screen() -> FastAPI:
    """A fault: a 'screen' whose frame is not an image (or has no frame number)."""
    app = FastAPI()

    @app.get("/bad/frame.png")
    async def bad() -> Response:
        return Response(b"this is not a png", media_type="image/png", headers={"X-Frame-Number": "3"})

    @app.get("/unnumbered/frame.png")
    async def unnumbered() -> Response:
        return Response(b"\x89PNG\r\n\x1a\n", media_type="image/png")

    return app


async def test_a_frame_that_is_not_an_image_is_a_robot_error():
    with running_server(broken_screen()) as url:
        async with robot_at(f"{url}/bad") as robot:
            with pytest.raises(RobotError, match="not a PNG, JPEG or PNM") as info:
                await robot.capture()
            assert f"{url}/bad/frame.png" in str(info.value)
        async with robot_at(f"{url}/unnumbered") as robot:
            with pytest.raises(RobotError, match="without a frame number"):
                await robot.capture()
