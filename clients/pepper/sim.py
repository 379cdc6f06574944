"""The simulated Pepper: speaks into a log and films the screen service's monitor frame.

Its camera films in gray by default (uint8 (H, W), the luma a real Pepper's camera gives
in kYuvColorSpace); ``camera=CameraModel(color="bgr")`` films BGR (H, W, 3).
"""

from __future__ import annotations

import collections
import logging
import threading

import httpx
import numpy as np

from clients.pepper.camera import CameraModel
from clients.pepper.robot import RobotError
from services.common.client import DEFAULT_TIMEOUT, ServiceError
from services.common.imaging import ImageError, decode_image
from services.screen.client import ScreenClient

log = logging.getLogger("trustlab.robot.sim")

#: utterances kept for inspection (the newest last)
UTTERANCES_KEPT = 100
#: decoded frames kept (one per cell of a scene, with room to spare)
FRAMES_KEPT = 64


def decode_frame(data: bytes) -> np.ndarray:
    """The monitor frame as read-only uint8 gray (a gray PNG) or BGR; ImageError if it is
    not an image. Read-only, so the camera may keep its panel-levelled pixels."""
    frame = decode_image(data, grayscale=_is_gray_png(data))
    frame.setflags(write=False)
    return frame


def _is_gray_png(data: bytes) -> bool:
    # IHDR colour type (byte 25): 0 gray, 4 gray + alpha; a gray frame is filmed in one channel
    return data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 25 and data[25] in (0, 4)


class FrameCache:
    """Decoded monitor frames by their PNG bytes, the oldest dropped past ``kept``.

    The screen shows a handful of images, so each is decoded once; one cache serves every
    robot of a process (:data:`FRAMES`), so they also share the camera's kept pixels.
    """

    def __init__(self, kept: int = FRAMES_KEPT) -> None:
        self.kept = kept
        self._frames: dict[bytes, np.ndarray] = {}
        self._lock = threading.Lock()  # robot-sim films on qi's threads

    def decode(self, png: bytes) -> np.ndarray:
        """The frame of ``png`` (see :func:`decode_frame`); ImageError if it is not an image."""
        frame = self._frames.get(png)
        if frame is None:
            frame = decode_frame(png)
            with self._lock:
                if len(self._frames) >= self.kept:
                    del self._frames[next(iter(self._frames))]
                self._frames[png] = frame
        return frame


#: the frames of this process's simulated robots
FRAMES = FrameCache()


class SimulatedPepper:
    """A :class:`~clients.pepper.robot.Robot` whose camera films ``{screen_url}/frame.png``.

    ``http`` is shared when given (and then not closed here); otherwise the robot's
    :class:`ScreenClient` owns one pooled client. Every film draws from one generator
    seeded by ``seed``, so one seed and one sequence of frames give the same images.
    """

    def __init__(
        self,
        screen_url: str,
        *,
        seed: int,
        camera: CameraModel = CameraModel(),
        http: httpx.AsyncClient | None = None,
        timeout: httpx.Timeout | float = DEFAULT_TIMEOUT,
    ) -> None:
        self.screen = ScreenClient(screen_url, http=http, timeout=timeout)
        self.camera = camera
        self.rng = np.random.default_rng(seed)
        self.utterances: collections.deque[str] = collections.deque(maxlen=UTTERANCES_KEPT)
        #: the screen's frame number of the last capture (None before the first)
        self.last_frame_number: int | None = None
        self._closed = False

    def seed_camera(self, seed: int) -> None:
        """Restart the camera's noise from ``seed``: the agent does so every step, so a
        resumed session films exactly what the uninterrupted one would have."""
        self.rng = np.random.default_rng(seed)

    async def say(self, text: str) -> None:
        self._check_open()
        self.utterances.append(text)
        log.info("robot says %r", text)

    async def capture(self) -> np.ndarray:
        self._check_open()
        url = f"{self.screen.base_url}/frame.png"
        try:
            png, number = await self.screen.frame_png()
        except ServiceError as exc:
            raise RobotError(f"the camera cannot see the monitor at {url}: {exc}") from exc
        except (KeyError, ValueError) as exc:  # the frame-number header missing or garbled
            raise RobotError(f"GET {url} answered without a frame number: {exc!r}") from exc
        self.last_frame_number = number
        # filmed on the event loop: handing it to a thread measured ~8% slower over a whole
        # experiment (the GIL hand-offs cost more than the overlap gains; bench_protocol)
        return self._film(png, url)

    def _film(self, png: bytes, url: str) -> np.ndarray:
        try:
            frame = FRAMES.decode(png)
        except ImageError as exc:
            raise RobotError(f"GET {url} did not return a usable image: {exc.message}") from exc
        return self.camera.film(frame, self.rng)

    async def close(self) -> None:
        if not self._closed:
            self._closed = True
            await self.screen.aclose()

    def _check_open(self) -> None:
        if self._closed:
            raise RobotError("this simulated robot was closed")
