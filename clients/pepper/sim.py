"""The simulated Pepper: speaks into a log and films the monitor's frame.

The frames come from a plain callable the agent hands it (:data:`FrameSource`): the screen
service's client over HTTP (``ScreenClient.frame_png``), or the screen's core in one
process. Its camera films in gray by default (uint8 (H, W), the luma a real Pepper's
camera gives in kYuvColorSpace); ``camera=CameraModel(color="bgr")`` films BGR (H, W, 3).
"""

from __future__ import annotations

import collections
import logging
import threading
from collections.abc import Awaitable, Callable

import numpy as np

from clients.pepper.camera import CameraModel
from clients.pepper.robot import RobotError
from domain.imaging import ImageError, decode_image

log = logging.getLogger("trustlab.robot.sim")

#: utterances kept for inspection (the newest last)
UTTERANCES_KEPT = 100
#: decoded frames kept (one per cell of a scene, with room to spare)
FRAMES_KEPT = 64

#: what the monitor shows now: its PNG and its frame number (``ScreenClient.frame_png``'s answer)
FrameSource = Callable[[], Awaitable[tuple[bytes, int]]]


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
    """A :class:`~clients.pepper.robot.Robot` whose camera films the frames of ``frames``.

    Each film draws from the generator ``capture`` is handed (its step's camera draws), so
    one sequence of frames and draws gives the same images. ``camera=None`` films nothing:
    the image is the monitor's frame itself. ``where`` names the monitor in error messages
    (e.g. its URL).
    """

    def __init__(self, frames: FrameSource, *, camera: CameraModel | None = CameraModel(),
                 where: str = "the monitor") -> None:
        self.frames = frames
        self.camera = camera
        self.where = where
        self.utterances: collections.deque[str] = collections.deque(maxlen=UTTERANCES_KEPT)
        #: the screen's frame number of the last capture (None before the first)
        self.last_frame_number: int | None = None
        self._closed = False

    async def say(self, text: str) -> None:
        self._check_open()
        self.utterances.append(text)
        log.info("robot says %r", text)

    async def capture(self, rng: np.random.Generator | None = None) -> np.ndarray:
        """A film of the monitor's frame with the draws of ``rng`` (a fresh, unseeded one if None)."""
        self._check_open()
        try:
            png, number = await self.frames()
        except (KeyError, ValueError) as exc:  # e.g. the frame-number header missing or garbled
            raise RobotError(f"{self.where} answered without a frame number: {exc!r}") from exc
        except Exception as exc:  # noqa: BLE001 - whatever the source, the camera cannot see
            raise RobotError(f"the camera cannot see the monitor at {self.where}: {exc}") from exc
        self.last_frame_number = number
        # filmed on the event loop: handing it to a thread measured ~8% slower over a whole
        # experiment (the GIL hand-offs cost more than the overlap gains; bench_protocol)
        return self.film(png, np.random.default_rng() if rng is None else rng)

    def film(self, png: bytes, rng: np.random.Generator) -> np.ndarray:
        """The camera's image of the monitor showing ``png``."""
        try:
            frame = FRAMES.decode(png)
        except ImageError as exc:
            raise RobotError(f"{self.where} did not show a usable image: {exc.message}") from exc
        return frame if self.camera is None else self.camera.film(frame, rng)

    async def close(self) -> None:
        self._closed = True

    def _check_open(self) -> None:
        if self._closed:
            raise RobotError("this simulated robot was closed")
