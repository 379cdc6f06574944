"""``trustlab robot-sim``: a simulated Pepper served as real NAOqi services over ``qi``.

A ``qi`` session listens standalone on ``tcp://host:port`` (it is its own service
directory, as NAOqi on the robot is) and registers

- ``ALTextToSpeech``: ``say(text)``; the last utterances are kept (``lastUtterances()``,
  a simulator extension) and logged;
- ``ALVideoDevice``: ``subscribeCamera(name, cameraIndex, resolution, colorSpace, fps)``
  -> handle, ``getImageRemote(handle)`` -> ALImage, ``unsubscribe(handle)`` -> bool,
  ``getSubscribers()``. As on NAOqi a name can be subscribed six times at once: the
  handle is the name with the lowest free suffix ``_0`` .. ``_5``; a seventh is refused.

The ALImage is NAOqi's 12-field array ``[width, height, layers, colorSpace, ts_sec,
ts_usec, data, cameraId, leftAngle, topAngle, rightAngle, bottomAngle]``. Its return
signature is declared with ``data`` as a raw buffer (``'r'``): returned through a dynamic
value, libqi-python would send the bytes as a string and mangle them.

The camera films the screen service's ``GET /frame.png`` through the same
:class:`~clients.pepper.camera.CameraModel` as the in-process simulated robot, so
``--robot tcp://127.0.0.1:9559`` exercises the real-robot client on the same pictures.
Each subscription films in its own colour space: kYuv (0) in gray, one layer (the Y
that NAOqi's kYuvColorSpace gives), kBGR (13) in BGR and kRGB (11) in BGR swapped to
RGB, three layers. Every film draws from one generator in the same order whatever its
colour, so a kYuv and a kBGR film of the same draws show the same picture (the kYuv
one is its luma, but for the sensor noise, drawn per channel).
Run it with ``python -m clients.pepper.robot_sim`` or through the CLI, in a process of
its own (see :func:`run`).
"""

from __future__ import annotations

import collections
import dataclasses
import logging
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Callable

import cv2
import httpx
import numpy as np

from clients.pepper.camera import HFOV_DEG, VFOV_DEG, CameraModel
from clients.pepper.sim import FRAMES
from domain.imaging import ImageError

try:
    import qi
except ImportError as exc:  # pragma: no cover - qi is in the dev and robot extras
    raise ImportError("trustlab robot-sim needs the 'qi' package: pip install 'trustlab[robot]'") from exc

log = logging.getLogger("trustlab.robot.sim")

DEFAULT_PORT = 9559
#: how many times one name may be subscribed at once (NAOqi's limit)
MAX_SUBSCRIPTIONS_PER_NAME = 6
UTTERANCES_KEPT = 100

#: NAOqi resolution ids -> (width, height)
RESOLUTIONS = {8: (40, 30), 7: (80, 60), 0: (160, 120), 1: (320, 240), 2: (640, 480), 3: (1280, 960)}
K_YUV, K_RGB, K_BGR = 0, 11, 13
#: NAOqi colour space ids simulated here -> number of layers
COLOR_SPACES = {K_YUV: 1, K_RGB: 3, K_BGR: 3}  # kYuv (Y only), kRGB, kBGR
TOP_CAMERA = 0

#: the ALImage signature: 6 ints, the raw buffer, the camera id, 4 angles
ALIMAGE_SIGNATURE = "(iiiiiiriffff)"

FrameSource = Callable[[], np.ndarray]


class ScreenFrames:
    """The monitor frame, fetched from ``{screen_url}/frame.png`` over one pooled client
    (each picture decoded once: :data:`clients.pepper.sim.FRAMES`)."""

    def __init__(self, screen_url: str, *, timeout: float = 5.0) -> None:
        self.url = f"{screen_url.rstrip('/')}/frame.png"
        self._http = httpx.Client(timeout=timeout)

    def __call__(self) -> np.ndarray:
        try:
            response = self._http.get(self.url)
        except httpx.TransportError as exc:
            raise RuntimeError(
                f"the camera cannot see the monitor: no screen service answers at {self.url} ({exc!r})"
            ) from exc
        if response.status_code != 200:
            raise RuntimeError(f"the screen service answered {response.status_code} to GET {self.url}")
        try:
            return FRAMES.decode(response.content)
        except ImageError as exc:
            raise RuntimeError(f"GET {self.url} did not return a usable image: {exc.message}") from exc

    def close(self) -> None:
        self._http.close()


@dataclasses.dataclass(frozen=True)
class _Subscription:
    camera: int
    resolution: int
    color_space: int
    fps: int
    #: the camera model at this resolution, filming in this colour space's colour
    model: CameraModel


class TextToSpeech:
    """ALTextToSpeech: speaking is logging; the last utterances are kept."""

    def __init__(self) -> None:
        self._said: collections.deque[str] = collections.deque(maxlen=UTTERANCES_KEPT)

    @qi.bind(qi.Void, [qi.String])
    def say(self, text):
        self._said.append(text)
        log.info("robot says %r", text)

    @qi.bind(qi.List(qi.String), [])
    def lastUtterances(self):  # noqa: N802 - NAOqi's naming
        return list(self._said)


class VideoDevice:
    """ALVideoDevice with one simulated top camera filming the monitor.

    ``camera`` is the model of every subscription but for its size and colour, which
    come from the subscription's resolution and colour space.
    """

    def __init__(self, frame_source: FrameSource, camera: CameraModel, seed: int) -> None:
        self._frames = frame_source
        self._camera = camera
        self._rng = np.random.default_rng(seed)
        self._subscriptions: dict[str, _Subscription] = {}

    @qi.bind(qi.String, [qi.String, qi.Int32, qi.Int32, qi.Int32, qi.Int32])
    def subscribeCamera(self, name, cameraIndex, resolution, colorSpace, fps):  # noqa: N802,N803
        if not name:
            raise ValueError("subscribeCamera: the subscriber name is empty")
        if cameraIndex != TOP_CAMERA:
            raise ValueError(f"subscribeCamera: camera {cameraIndex} is not simulated; use 0 (top)")
        if resolution not in RESOLUTIONS:
            raise ValueError(
                f"subscribeCamera: unknown resolution {resolution}; use one of {sorted(RESOLUTIONS)}"
            )
        if colorSpace not in COLOR_SPACES:
            raise ValueError(
                f"subscribeCamera: colour space {colorSpace} is not simulated; "
                "use 0 (kYuv), 11 (kRGB) or 13 (kBGR)"
            )
        if not 1 <= fps <= 30:
            raise ValueError(f"subscribeCamera: fps must be 1..30, got {fps}")
        width, height = RESOLUTIONS[resolution]
        model = dataclasses.replace(
            self._camera, width=width, height=height, color="gray" if colorSpace == K_YUV else "bgr"
        )
        for n in range(MAX_SUBSCRIPTIONS_PER_NAME):
            handle = f"{name}_{n}"
            if handle not in self._subscriptions:
                self._subscriptions[handle] = _Subscription(cameraIndex, resolution, colorSpace, fps, model)
                log.info("camera subscribed: %s", handle)
                return handle
        raise RuntimeError(
            f"subscribeCamera: {name!r} is already subscribed {MAX_SUBSCRIPTIONS_PER_NAME} times "
            f"({name}_0 .. {name}_{MAX_SUBSCRIPTIONS_PER_NAME - 1}); unsubscribe one first"
        )

    @qi.bind(qi.Bool, [qi.String])
    def unsubscribe(self, handle):
        found = self._subscriptions.pop(handle, None) is not None
        if found:
            log.info("camera unsubscribed: %s", handle)
        return found

    @qi.bind(qi.List(qi.String), [])
    def getSubscribers(self):  # noqa: N802
        return sorted(self._subscriptions)

    @qi.bind(ALIMAGE_SIGNATURE, [qi.String])
    def getImageRemote(self, handle):  # noqa: N802
        sub = self._subscriptions.get(handle)
        if sub is None:
            raise RuntimeError(f"getImageRemote: no subscriber {handle!r}; call subscribeCamera first")
        image = sub.model.film(self._frames(), self._rng)
        if sub.color_space == K_RGB:
            image = cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
        now = time.time()
        sec = int(now)
        half_h, half_v = math.radians(HFOV_DEG) / 2, math.radians(VFOV_DEG) / 2
        return [
            sub.model.width,
            sub.model.height,
            COLOR_SPACES[sub.color_space],
            sub.color_space,
            sec,
            int((now - sec) * 1e6),
            image.tobytes(),
            sub.camera,
            half_h,
            half_v,
            -half_h,
            -half_v,
        ]


def run(
    screen_url: str,
    port: int = DEFAULT_PORT,
    seed: int = 0,
    host: str = "127.0.0.1",
    *,
    camera: CameraModel = CameraModel(),
) -> None:
    """Serve the simulated Pepper on ``tcp://host:port``, filming the frames of the screen service
at ``screen_url`` (``trustlab robot-sim``: TRUSTLAB_SCREEN_URL, else the screen's port in
services.common.serve), until Ctrl-C or SIGTERM.

    Call it from the main thread of a process of its own. After a signal it closes
    everything and ends the process itself with status 0: without a ``qi.Application``,
    libqi-python 3.1.5's threads outlive the session and now and then abort the
    interpreter's normal exit ("terminate called without an active exception", about
    one exit in a hundred here).
    """
    if threading.current_thread() is not threading.main_thread():
        raise RuntimeError("robot-sim's run() must be called from the main thread (it stops on signals)")
    url = f"tcp://{host}:{port}"
    frames = ScreenFrames(screen_url)
    qi.logging.setLevel(qi.logging.WARNING)
    session = qi.Session()
    stop = threading.Event()
    restore = _stop_on_signals(stop)
    try:
        try:
            session.listenStandalone(url)
        except RuntimeError as exc:
            raise OSError(f"robot-sim cannot listen on {url}: {exc}") from exc
        session.registerService("ALTextToSpeech", TextToSpeech())
        session.registerService("ALVideoDevice", VideoDevice(frames, camera, seed))
        print(f"robot-sim: ALTextToSpeech and ALVideoDevice on {url}; the camera films {frames.url}",
              flush=True)
        while not stop.wait(0.2):
            pass
    finally:
        restore()
        session.close()
        frames.close()
    log.info("robot-sim stopped")
    logging.shutdown()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


def _stop_on_signals(stop: threading.Event) -> Callable[[], None]:
    """Set ``stop`` on SIGINT/SIGTERM; returns a function restoring the old handlers."""
    previous = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    for sig in previous:
        signal.signal(sig, lambda *_: stop.set())

    def restore() -> None:
        for sig, old in previous.items():
            signal.signal(sig, old)

    return restore
