"""The NAOqi client against robot-sim over the real qi protocol on loopback.

robot-sim runs in its own process (``trustlab robot-sim``) and films the
real screen service, so killing it is a robot vanishing, and restarting it a robot
coming back.
"""

import contextlib
import multiprocessing
import signal
import threading

import cv2
import httpx
import numpy as np
import pytest
import qi
from servers import free_port

from clients.pepper.camera import CameraModel
from clients.pepper.naoqi import NaoqiPepper, decode_alimage
from clients.pepper.robot import RobotError, RobotUnavailable
from services.common.scene import default_scene
from services.memory.preprocess import to_bipolar

SCENE = default_scene()
FAST = dict(connect_retries=3, retry_delay=0.05)


@contextlib.contextmanager
def qi_session(url: str):
    """A plain qi session to look at robot-sim's state the way any NAOqi client would."""
    session = qi.Session()
    session.connect(url)
    try:
        yield session
    finally:
        session.close()


async def open_cell(screen_url: str, cell: int) -> int:
    async with httpx.AsyncClient(timeout=10) as http:
        response = await http.post(f"{screen_url}/command", json={"text": f"Open {cell}"})
        response.raise_for_status()
        return response.json()["frame"]


# -- over qi ----------------------------------------------------------------------------


async def test_say_and_capture_the_monitor(robot_sim, screen_url):
    robot = NaoqiPepper(robot_sim.url)
    try:
        for cell in (11, 2):
            await robot.say(f"Open {cell}")
            await open_cell(screen_url, cell)
            image = await robot.capture()
            assert image.shape == (480, 640) and image.dtype == np.uint8  # kYuv: the luma
            distance = int((to_bipolar(image) != to_bipolar(SCENE.images[cell])).sum())
            assert distance <= 48
        with qi_session(robot_sim.url) as session:
            assert session.service("ALTextToSpeech").lastUtterances() == ["Open 11", "Open 2"]
    finally:
        await robot.close()


async def test_subscribes_once_and_always_unsubscribes_on_close(robot_sim):
    robot = NaoqiPepper(robot_sim.url)
    with qi_session(robot_sim.url) as session:
        video = session.service("ALVideoDevice")
        await robot.say("hello")
        assert video.getSubscribers() == [], "the camera is subscribed lazily"
        await robot.capture()
        await robot.capture()
        assert video.getSubscribers() == ["trustlab_0"] == [robot.handle]
        await robot.close()
        assert video.getSubscribers() == []
    with pytest.raises(RobotError, match="closed"):
        await robot.capture()


async def test_a_seventh_subscription_of_a_name_is_refused(robot_sim):
    with qi_session(robot_sim.url) as session:
        video = session.service("ALVideoDevice")
        handles = [video.subscribeCamera("lab", 0, 2, 13, 5) for _ in range(6)]
        assert handles == [f"lab_{i}" for i in range(6)]
        with pytest.raises(RuntimeError, match="already subscribed 6 times"):
            video.subscribeCamera("lab", 0, 2, 13, 5)
        robot = NaoqiPepper(robot_sim.url, name="lab")
        with pytest.raises(RobotError, match="already subscribed 6 times"):
            await robot.capture()
        await robot.close()
        assert video.unsubscribe("lab_3") is True
        assert video.unsubscribe("lab_3") is False
        robot = NaoqiPepper(robot_sim.url, name="lab")
        await robot.capture()
        assert robot.handle == "lab_3"
        await robot.close()
        assert "lab_3" not in video.getSubscribers()


async def test_other_resolutions_and_colour_spaces(robot_sim):
    # kYuv (Y only) comes back gray, kRGB and kBGR as BGR
    for color_space, shape in ((0, (240, 320)), (11, (240, 320, 3)), (13, (240, 320, 3))):
        robot = NaoqiPepper(robot_sim.url, resolution=1, color_space=color_space)
        try:
            image = await robot.capture()
        finally:
            await robot.close()
        assert image.shape == shape and image.dtype == np.uint8
    with qi_session(robot_sim.url) as session:
        video = session.service("ALVideoDevice")
        handle = video.subscribeCamera("raw", 0, 1, 0, 5)
        alimage = video.getImageRemote(handle)
        video.unsubscribe(handle)
        with pytest.raises(RuntimeError, match="camera 1 is not simulated"):
            video.subscribeCamera("raw", 1, 2, 13, 5)
    assert list(alimage[:4]) == [320, 240, 1, 0] and len(alimage) == 12
    assert isinstance(alimage[6], bytearray) and len(alimage[6]) == 320 * 240
    assert alimage[8] > 0 > alimage[10] and alimage[9] > 0 > alimage[11]  # left/top, right/bottom


async def test_kyuv_is_the_luma_of_the_kbgr_film_of_the_same_draws(start_robot_sim, screen_url):
    await open_cell(screen_url, 7)
    gray_sim, bgr_sim = start_robot_sim(), start_robot_sim()  # both --seed 0: the same draws
    gray, bgr = NaoqiPepper(gray_sim.url), NaoqiPepper(bgr_sim.url, color_space=13)
    try:
        y, image = await gray.capture(), await bgr.capture()
    finally:
        await gray.close()
        await bgr.close()
    assert y.shape == (480, 640) and image.shape == (480, 640, 3)
    luma = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY).astype(int)
    # the sensor noise is drawn per channel: the difference grows with its sigma
    assert np.abs(y.astype(int) - luma).mean() < 1.25 * max(CameraModel().noise_sigma, 4.0)
    assert int((to_bipolar(y) != to_bipolar(image)).sum()) <= 16
    with qi_session(gray_sim.url) as session:  # and on the wire: one layer for kYuv, three for kBGR
        video = session.service("ALVideoDevice")
        handles = [video.subscribeCamera("wire", 0, 0, space, 5) for space in (0, 13)]
        layers = [list(video.getImageRemote(h)[2:4]) for h in handles]
        for h in handles:
            video.unsubscribe(h)
    assert layers == [[1, 0], [3, 13]]


async def test_reconnects_when_the_robot_comes_back(robot_sim):
    robot = NaoqiPepper(robot_sim.url, **FAST)
    try:
        await robot.capture()
        robot_sim.kill()
        robot_sim.start()  # a new process: the old session and subscription are gone
        image = await robot.capture()
        assert image.shape == (480, 640)
        await robot.say("back again")
        with qi_session(robot_sim.url) as session:
            assert session.service("ALVideoDevice").getSubscribers() == [robot.handle]
            assert session.service("ALTextToSpeech").lastUtterances() == ["back again"]
    finally:
        await robot.close()


async def test_a_robot_gone_for_good_is_unavailable_after_bounded_retries(robot_sim):
    robot = NaoqiPepper(robot_sim.url, **FAST)
    try:
        await robot.capture()
        robot_sim.kill()
        with pytest.raises(RobotUnavailable, match=f"no robot at {robot_sim.url}") as info:
            await robot.capture()
        assert "tried 3 times" in str(info.value)
        with pytest.raises(RobotUnavailable):
            await robot.say("anyone?")
    finally:
        await robot.close()  # nothing to unsubscribe from, and no error


async def test_no_robot_at_the_address():
    url = f"tcp://127.0.0.1:{free_port()}"
    robot = NaoqiPepper(url, **FAST)
    with pytest.raises(RobotUnavailable, match=f"no robot at {url}.*refused"):
        await robot.say("hello")
    await robot.close()


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_robot_sim_stops_cleanly(robot_sim, sig):
    assert robot_sim.stop(sig) == 0, robot_sim.log_path.read_text()


class _MangledVideo:
    """A fault: an ALVideoDevice that returns the ALImage without declaring the buffer."""

    def subscribeCamera(self, name, camera, resolution, color_space, fps):  # noqa: N802
        return f"{name}_0"

    def getImageRemote(self, handle):  # noqa: N802
        return [2, 1, 3, 13, 0, 0, bytes(range(250, 256)), 0, 0.5, 0.4, -0.5, -0.4]

    def unsubscribe(self, handle):
        return True


class _Silent:
    def say(self, text):
        pass


def _serve_mangled(url: str, ready) -> None:
    """In a child process (qi servers are kept out of the test process)."""
    server = qi.Session()
    server.listenStandalone(url)
    server.registerService("ALTextToSpeech", _Silent())
    server.registerService("ALVideoDevice", _MangledVideo())
    ready.set()
    threading.Event().wait()


async def test_image_bytes_sent_as_a_string_are_refused():
    url = f"tcp://127.0.0.1:{free_port()}"
    context = multiprocessing.get_context("spawn")
    ready = context.Event()
    server = context.Process(target=_serve_mangled, args=(url, ready), daemon=True)
    server.start()
    try:
        assert ready.wait(30), "the fault-injecting server did not start"
        robot = NaoqiPepper(url, **FAST)
        with pytest.raises(RobotError, match="arrived as text"):
            await robot.capture()
        await robot.close()
    finally:
        server.kill()
        server.join()


async def test_robot_sim_without_a_screen_says_so(start_robot_sim):
    screen = f"http://127.0.0.1:{free_port()}"
    sim = start_robot_sim(screen)
    robot = NaoqiPepper(sim.url, **FAST)
    try:
        with pytest.raises(RobotError, match=f"no screen service answers at {screen}/frame.png"):
            await robot.capture()
        await robot.say("the robot still speaks")
    finally:
        await robot.close()


# -- the ALImage decoder ------------------------------------------------------------------


def alimage(width=4, height=2, layers=3, color_space=13, data=None):
    data = bytearray(range(width * height * layers)) if data is None else data
    return [width, height, layers, color_space, 1, 2, data, 0, 0.5, 0.4, -0.5, -0.4]


def test_decodes_bgr_bytes_in_row_order():
    image = decode_alimage(alimage())
    assert image.shape == (2, 4, 3) and image.dtype == np.uint8
    assert image[1, 0].tolist() == [12, 13, 14]
    readonly = decode_alimage(alimage(data=bytes(range(24))))
    assert readonly.flags.writeable and readonly[1, 0].tolist() == [12, 13, 14]


def test_decodes_rgb_to_bgr_and_y_to_gray():
    assert decode_alimage(alimage(color_space=11))[0, 0].tolist() == [2, 1, 0]
    gray = decode_alimage(alimage(layers=1, color_space=0))
    assert gray.shape == (2, 4) and gray[1, 1] == 5
    readonly = decode_alimage(alimage(layers=1, color_space=0, data=bytes(range(8))))
    assert readonly.flags.writeable and readonly[1].tolist() == [4, 5, 6, 7]


@pytest.mark.parametrize(
    "value, message",
    [
        (alimage(data="\x00\x01" * 12), "arrived as text"),
        (alimage(data=bytearray(23)), "holds 23 bytes but a 4x2 image with 3 layer"),
        (alimage(data=[0] * 24), "is list, not bytes"),
        (alimage(width=0, data=bytearray()), "not positive"),
        (alimage(color_space=9), "colour space 9"),
        (alimage(layers=1, color_space=13, data=bytearray(8)), "colour space 13 with 1 layer"),
        (None, "no image"),
        ([640, 480], "not the 12-field ALImage"),
        ("image", "not the 12-field ALImage"),
    ],
)
def test_refuses_malformed_alimages(value, message):
    with pytest.raises(RobotError, match=message):
        decode_alimage(value)
