"""A real Pepper (or ``trustlab robot-sim``) over NAOqi with ``qi``.

``say`` is ``ALTextToSpeech.say``; ``capture`` subscribes the camera once (lazily) with
``ALVideoDevice.subscribeCamera`` and then calls ``getImageRemote`` per image. The
camera is subscribed in kYuvColorSpace (0) unless told otherwise: its one layer, the
luma, is what the memory reduces an image to, and a third of kBGR's bytes on the wire;
``color_space=13`` (kBGR) or ``11`` (kRGB) gives BGR images. The
subscription is always released (``unsubscribe`` on close, and on reconnect for the
handle of the lost session): NAOqi lets one name be subscribed only six times.

qi calls are made asynchronously (``_async=True``) and their qi futures waited for on
a worker thread (:meth:`NaoqiPepper._await`), so the event loop never blocks on the
robot and no Python callback is left in qi's hands. qi does not reconnect by itself: when a call fails and the session
says it is no longer connected, the client opens a fresh ``qi.Session`` (bounded
retries, ``retry_delay`` apart) and repeats the call once; if the robot stays away the
error is :class:`~clients.pepper.robot.RobotUnavailable`.
"""

from __future__ import annotations

import asyncio
import logging
from typing import Any

import cv2
import numpy as np

from clients.pepper.robot import NAOQI_SCHEMES, RobotError, RobotUnavailable, check_robot_spec
from domain.errors import Unavailable, UpstreamError

log = logging.getLogger("trustlab.robot.naoqi")

TOP_CAMERA = 0
K_VGA = 2
K_YUV, K_RGB, K_BGR = 0, 11, 13
#: NAOqi resolution ids this client knows the size of
RESOLUTIONS = {8: (40, 30), 7: (80, 60), 0: (160, 120), 1: (320, 240), 2: (640, 480), 3: (1280, 960)}
#: colour spaces the client reads -> layers (kYuv: the Y only)
COLOR_SPACES = {K_YUV: 1, K_RGB: 3, K_BGR: 3}
# getImageRemote may answer None while the camera starts up: ask again a few times.
_EMPTY_IMAGE_RETRIES = 5
_EMPTY_IMAGE_DELAY = 0.05


class _QiCallFailed(UpstreamError):
    """A qi future finished with an error (the message is qi's); turned into a RobotError here."""


class _Disconnected(Unavailable):
    """A call failed and the session is no longer connected; turned into a RobotError here."""


def _import_qi():
    try:
        import qi
    except ImportError as exc:
        raise RobotError(
            "talking to a real Pepper needs the 'qi' package: pip install 'trustlab[robot]'"
        ) from exc
    return qi


def _qi_message(error: str) -> str:
    """qi's error text without the Python traceback ('At: ...') a Python service appends."""
    return error.split("\n\nAt:")[0].strip()


def decode_alimage(value: Any) -> np.ndarray:
    """The image in NAOqi's ALImage array: uint8 gray (height, width) for kYuv, BGR
    (height, width, 3) for kBGR and kRGB; RobotError if malformed.

    ``value[6]`` must be bytes-like (libqi-python gives a bytearray for a raw buffer); a
    ``str`` means the bytes were sent as text and mangled on the way, so it is refused.
    """
    if value is None:
        raise RobotError("ALVideoDevice.getImageRemote returned no image")
    if not isinstance(value, (list, tuple)) or len(value) < 7:
        raise RobotError(
            f"ALVideoDevice.getImageRemote returned {type(value).__name__} "
            f"{str(value)[:80]!r}, not the 12-field ALImage array"
        )
    width, height, layers, color_space, data = value[0], value[1], value[2], value[3], value[6]
    if isinstance(data, str):
        raise RobotError(
            "the ALImage pixel data (field 6) arrived as text (str), not bytes: the image "
            "was sent as a string and its non-UTF-8 bytes were mangled; the service must "
            "declare the field as a raw buffer (signature 'r')"
        )
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise RobotError(f"the ALImage pixel data (field 6) is {type(data).__name__}, not bytes")
    if not all(isinstance(v, int) and v > 0 for v in (width, height, layers)):
        raise RobotError(f"the ALImage size is not positive integers: {width}x{height}x{layers}")
    expected = width * height * layers
    if len(data) != expected:
        raise RobotError(
            f"the ALImage data holds {len(data)} bytes but a {width}x{height} image with "
            f"{layers} layer(s) needs {expected}"
        )
    if COLOR_SPACES.get(color_space) != layers:
        raise RobotError(
            f"ALImage colour space {color_space} with {layers} layer(s) is not one this client "
            "reads; subscribe with 13 (kBGR), 11 (kRGB) or 0 (kYuv)"
        )
    shape = (height, width) if layers == 1 else (height, width, layers)
    image = np.frombuffer(data, dtype=np.uint8).reshape(shape)
    if color_space == K_RGB:
        return cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    return image if image.flags.writeable else image.copy()


class _Authenticator:
    """NAOqi 2.9 login: libqi asks the factory for one of these per connection."""

    def __init__(self, user: str, password: str) -> None:
        self._data = {"user": user, "token": password}

    def initialAuthData(self) -> dict:  # noqa: N802 - the name libqi calls
        return dict(self._data)


class _AuthenticatorFactory:
    def __init__(self, user: str, password: str) -> None:
        self._user, self._password = user, password

    def newAuthenticator(self) -> _Authenticator:  # noqa: N802
        return _Authenticator(self._user, self._password)


class NaoqiPepper:
    """A :class:`~clients.pepper.robot.Robot` over NAOqi at ``url`` (``tcp://`` or ``tcps://``).

    Nothing connects before the first call. ``user``/``password`` log in to NAOqi 2.9
    (``tcps://HOST:9503``). ``color_space``: 0 (kYuv, the default) captures gray
    (H, W), 13 (kBGR) or 11 (kRGB) captures BGR (H, W, 3). ``call_timeout`` bounds each
    qi call, ``connect_timeout`` each connection attempt.
    """

    def __init__(
        self,
        url: str,
        *,
        user: str | None = None,
        password: str | None = None,
        camera: int = TOP_CAMERA,
        resolution: int = K_VGA,
        color_space: int = K_YUV,
        fps: int = 5,
        name: str = "trustlab",
        connect_retries: int = 5,
        retry_delay: float = 0.5,
        connect_timeout: float = 5.0,
        call_timeout: float = 10.0,
    ) -> None:
        url = check_robot_spec(url)
        if url.split("://")[0] not in NAOQI_SCHEMES:
            raise ValueError(f"NaoqiPepper needs a tcp:// or tcps:// URL, got {url!r}")
        if resolution not in RESOLUTIONS:
            raise ValueError(f"unknown NAOqi resolution {resolution}; use one of {sorted(RESOLUTIONS)}")
        if color_space not in COLOR_SPACES:
            raise ValueError(
                f"colour space {color_space} is not supported; use 13 (kBGR), 11 (kRGB) or 0 (kYuv)"
            )
        if connect_retries < 1:
            raise ValueError("connect_retries must be at least 1")
        if (user is None) != (password is None):
            raise ValueError("give both a user and a password for a NAOqi login, or neither")
        self.url = url
        self._qi = _import_qi()
        self._auth = _AuthenticatorFactory(user, password) if user is not None else None
        self._subscription = (name, camera, resolution, color_space, fps)
        self.connect_retries = connect_retries
        self.retry_delay = retry_delay
        self.connect_timeout = connect_timeout
        self.call_timeout = call_timeout
        self._session = None
        self._services: dict[str, Any] = {}
        #: the camera handle of the current session (None until the first capture)
        self.handle: str | None = None
        # a handle of a lost session, released once a new session is up
        self._stale_handle: str | None = None
        self._lock = asyncio.Lock()
        self._closed = False

    # -- the Robot interface --------------------------------------------------------------

    async def say(self, text: str) -> None:
        await self._with_reconnect(lambda: self._call("ALTextToSpeech", "say", str(text)))

    async def capture(self, rng: np.random.Generator | None = None) -> np.ndarray:
        """The camera's next image; ``rng`` (a simulated camera's draws) is ignored."""
        return decode_alimage(await self._with_reconnect(self._grab))

    async def close(self) -> None:
        async with self._lock:
            if self._closed:
                return
            self._closed = True
            if self._session is not None and self.handle is not None:
                try:
                    await self._call("ALVideoDevice", "unsubscribe", self.handle)
                except (RobotError, _Disconnected) as exc:
                    log.warning("could not unsubscribe camera %s on %s: %s", self.handle, self.url, exc)
            self.handle = None
            self._drop_session()

    # -- internals ------------------------------------------------------------------------

    async def _grab(self) -> Any:
        if self.handle is None:
            self.handle = await self._subscribe()
        for _ in range(_EMPTY_IMAGE_RETRIES):
            value = await self._call("ALVideoDevice", "getImageRemote", self.handle)
            if value is not None:
                return value
            await asyncio.sleep(_EMPTY_IMAGE_DELAY)
        raise RobotError(
            f"ALVideoDevice on {self.url} gave no image for {self.handle!r} "
            f"after {_EMPTY_IMAGE_RETRIES} tries"
        )

    async def _subscribe(self) -> str:
        if self._stale_handle is not None:
            try:  # the old session's subscription, if the robot still holds it
                await self._call("ALVideoDevice", "unsubscribe", self._stale_handle)
            except RobotError as exc:
                log.warning("could not release stale camera %s on %s: %s", self._stale_handle, self.url, exc)
            self._stale_handle = None
        handle = await self._call("ALVideoDevice", "subscribeCamera", *self._subscription)
        if not handle:
            raise RobotError(
                f"ALVideoDevice on {self.url} refused the camera subscription {self._subscription[0]!r}"
            )
        log.info("subscribed camera on %s as %s", self.url, handle)
        return handle

    async def _with_reconnect(self, operation):
        """Run ``operation`` on a live session; on a dropped connection, reconnect and run it once more."""
        async with self._lock:
            if self._closed:
                raise RobotError(f"the robot client for {self.url} was closed")
            for attempt in range(2):
                if self._session is None:
                    await self._connect()
                try:
                    return await operation()
                except _Disconnected as exc:
                    log.warning("lost the connection to %s (%s); reconnecting", self.url, exc)
                    self._drop_session()
                    if attempt:
                        raise RobotUnavailable(
                            f"no robot at {self.url}: the connection dropped again ({exc})"
                        ) from None

    async def _connect(self) -> None:
        last = "no attempt"
        for attempt in range(1, self.connect_retries + 1):
            session = self._qi.Session()
            if self._auth is not None:
                session.setClientAuthenticatorFactory(self._auth)
            try:
                await self._await(session.connect(self.url, _async=True), "connect", self.connect_timeout)
                services = {}
                for name in ("ALTextToSpeech", "ALVideoDevice"):
                    services[name] = await self._await(session.service(name, _async=True), f"service {name}")
            except (_QiCallFailed, RobotError) as exc:
                last = str(exc)
                session.close()
                log.info("connecting to %s failed (attempt %d of %d): %s",
                         self.url, attempt, self.connect_retries, last)
                if attempt < self.connect_retries:
                    await asyncio.sleep(self.retry_delay)
                continue
            self._session, self._services = session, services
            log.info("connected to %s", self.url)
            return
        raise RobotUnavailable(
            f"no robot at {self.url}: {last} (tried {self.connect_retries} times, "
            f"{self.retry_delay:g} s apart); is the robot on and reachable, or `trustlab robot-sim` running?"
        )

    def _drop_session(self) -> None:
        if self.handle is not None:
            self._stale_handle = self.handle
            self.handle = None
        if self._session is not None:
            try:
                self._session.close()
            except RuntimeError as exc:  # closing a dead session can complain; it is gone either way
                log.debug("closing the qi session for %s: %s", self.url, exc)
        self._session, self._services = None, {}

    async def _call(self, service: str, method: str, *args: Any) -> Any:
        """``service.method(*args)`` on the robot; _Disconnected if the session dropped, else RobotError."""
        what = f"{service}.{method}"
        try:
            future = getattr(self._services[service], method)(*args, _async=True)
            return await self._await(future, what)
        except _QiCallFailed as exc:
            if not self._session.isConnected():
                raise _Disconnected(str(exc)) from None
            raise RobotError(f"{what} failed on {self.url}: {exc}") from None
        except RuntimeError as exc:  # raised synchronously by the proxy (e.g. socket already closed)
            if not self._session.isConnected():
                raise _Disconnected(_qi_message(str(exc))) from None
            raise RobotError(f"{what} failed on {self.url}: {_qi_message(str(exc))}") from None

    async def _await(self, future: Any, what: str, timeout: float | None = None) -> Any:
        """The value of a qi future, waited for on a worker thread; _QiCallFailed on error.

        No Python callback is handed to qi (``addCallback``): qi may release such a
        callable on one of its threads while the interpreter exits, which aborts it.
        """
        timeout = self.call_timeout if timeout is None else timeout
        try:
            return await asyncio.to_thread(_wait_for, future, timeout, f"{what} on {self.url}")
        except asyncio.CancelledError:
            future.cancel()
            raise


def _wait_for(future: Any, timeout: float, what: str) -> Any:
    """Block (off the event loop; qi releases the GIL) until ``future`` is done or ``timeout``."""
    future.wait(max(1, int(timeout * 1000)))
    if not future.isFinished():
        future.cancel()
        raise RobotError(f"{what} did not answer within {timeout:g} s")
    if future.hasError():
        raise _QiCallFailed(_qi_message(future.error()))
    if future.isCanceled():
        raise _QiCallFailed("the call was cancelled")
    return future.value()
