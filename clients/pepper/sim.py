"""The simulated Pepper: speaks into a log and films the screen service's monitor frame."""

from __future__ import annotations

import collections
import logging

import httpx
import numpy as np

from clients.pepper.camera import CameraModel
from clients.pepper.robot import RobotError
from services.common.client import DEFAULT_TIMEOUT
from services.common.imaging import ImageError, decode_image

log = logging.getLogger("trustlab.robot.sim")

#: utterances kept for inspection (the newest last)
UTTERANCES_KEPT = 100
FRAME_HEADER = "X-Frame-Number"


def decode_frame(data: bytes) -> np.ndarray:
    """The monitor frame as uint8 gray (a gray PNG) or BGR; ImageError if it is not an image."""
    return decode_image(data, grayscale=is_gray_png(data))


def is_gray_png(data: bytes) -> bool:
    # IHDR colour type (byte 25): 0 gray, 4 gray + alpha; a gray frame is filmed in one channel
    return data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 25 and data[25] in (0, 4)


class SimulatedPepper:
    """A :class:`~clients.pepper.robot.Robot` whose camera films ``{screen_url}/frame.png``.

    ``http`` is shared when given (and then not closed here); otherwise the robot owns one
    pooled client. Every film draws from one generator seeded by ``seed``.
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
        self.screen_url = screen_url.rstrip("/")
        self.camera = camera
        self.rng = np.random.default_rng(seed)
        self.utterances: collections.deque[str] = collections.deque(maxlen=UTTERANCES_KEPT)
        #: the screen's frame number of the last capture (None before the first)
        self.last_frame_number: int | None = None
        self._own_http = http is None
        self._http = http or httpx.AsyncClient(timeout=timeout)
        self._closed = False

    async def say(self, text: str) -> None:
        self._check_open()
        self.utterances.append(text)
        log.info("robot says %r", text)

    async def capture(self) -> np.ndarray:
        self._check_open()
        url = f"{self.screen_url}/frame.png"
        try:
            response = await self._http.get(url)
        except httpx.TransportError as exc:
            raise RobotError(f"the camera cannot see the monitor: no screen service answers at {url} ({exc!r})") from exc
        if response.status_code != 200:
            raise RobotError(f"the screen service answered {response.status_code} to GET {url}: {response.text[:200]}")
        try:
            frame = decode_frame(response.content)
        except ImageError as exc:
            raise RobotError(f"GET {url} did not return a usable image: {exc.message}") from exc
        number = response.headers.get(FRAME_HEADER)
        self.last_frame_number = int(number) if number and number.isdigit() else None
        return self.camera.film(frame, self.rng)

    async def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self._own_http:
            await self._http.aclose()

    def _check_open(self) -> None:
        if self._closed:
            raise RobotError("this simulated robot was closed")
