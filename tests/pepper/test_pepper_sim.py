"""The simulated Pepper against the real screen service over loopback HTTP."""

import httpx
import numpy as np
import pytest
from fastapi import FastAPI, Response

from clients.pepper.camera import CameraModel
from clients.pepper.robot import RobotError
from clients.pepper.sim import FRAMES, FrameCache, SimulatedPepper
from servers import free_port, running_server
from services.common.scene import default_scene
from services.memory.preprocess import to_bipolar
from services.screen.display import Display

SCENE = default_scene()


@pytest.fixture
async def http():
    async with httpx.AsyncClient(timeout=10) as client:
        yield client


async def test_capture_films_the_cell_the_screen_shows(screen_url, http):
    robot = SimulatedPepper(screen_url, seed=1)
    try:
        for cell in (13, 4):
            await robot.say(f"Open {cell}")
            opened = (await http.post(f"{screen_url}/command", json={"text": f"Open {cell}"})).json()
            image = await robot.capture()
            assert image.shape == (480, 640) and image.dtype == np.uint8  # gray, as kYuv
            assert robot.last_frame_number == opened["frame"]
            distance = int((to_bipolar(image) != to_bipolar(SCENE.images[cell])).sum())
            assert distance <= 48
        assert list(robot.utterances) == ["Open 13", "Open 4"]
    finally:
        await robot.close()


async def test_same_seed_same_images_and_the_noise_differs_between_captures(screen_url, http):
    await http.post(f"{screen_url}/open/9")
    a, b = SimulatedPepper(screen_url, seed=5), SimulatedPepper(screen_url, seed=5, http=http)
    try:
        first = [await a.capture(), await a.capture()]
        second = [await b.capture(), await b.capture()]
    finally:
        await a.close()
        await b.close()
    assert all(np.array_equal(x, y) for x, y in zip(first, second))
    assert not np.array_equal(first[0], first[1])
    assert not http.is_closed, "a shared client is not the robot's to close"


async def test_camera_model_is_used(screen_url):
    robot = SimulatedPepper(screen_url, seed=0, camera=CameraModel(width=320, height=240))
    try:
        assert (await robot.capture()).shape == (240, 320)
    finally:
        await robot.close()


async def test_a_bgr_camera_films_what_the_gray_one_does_in_colour(screen_url, http):
    await http.post(f"{screen_url}/open/6")
    gray = SimulatedPepper(screen_url, seed=2, http=http)
    bgr = SimulatedPepper(screen_url, seed=2, http=http, camera=CameraModel(color="bgr"))
    try:
        y, image = await gray.capture(), await bgr.capture()
    finally:
        await gray.close()
        await bgr.close()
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
    robot = SimulatedPepper(url, seed=0)
    try:
        with pytest.raises(RobotError, match=f"{url}/frame.png"):
            await robot.capture()
    finally:
        await robot.close()


async def test_an_error_answer_is_a_robot_error(screen_url):
    robot = SimulatedPepper(f"{screen_url}/nowhere", seed=0)
    try:
        with pytest.raises(RobotError, match="404") as info:
            await robot.capture()
        assert f"{screen_url}/nowhere/frame.png" in str(info.value)
    finally:
        await robot.close()


async def test_a_closed_robot_refuses(screen_url):
    robot = SimulatedPepper(screen_url, seed=0)
    await robot.close()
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
        robot = SimulatedPepper(f"{url}/bad", seed=0)
        try:
            with pytest.raises(RobotError, match="not a PNG, JPEG or PNM") as info:
                await robot.capture()
            assert f"{url}/bad/frame.png" in str(info.value)
        finally:
            await robot.close()
        robot = SimulatedPepper(f"{url}/unnumbered", seed=0)
        try:
            with pytest.raises(RobotError, match="without a frame number"):
                await robot.capture()
        finally:
            await robot.close()
