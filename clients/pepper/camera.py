"""The simulated robot's camera: what Pepper's top camera sees when it looks at the monitor.

:meth:`CameraModel.film` places the monitor frame (the screen service's ``/frame.png``)
as a bright screen inside a dark bezel in front of a dimmer room, seen from a small
random head pose (a homography ``K R K^-1`` of the camera's rotation, plus a distance
jitter), then blurs it, changes the lighting, adds sensor noise and optionally
JPEG-compresses it. Every draw comes from the ``rng`` handed in, so one seed gives one
film. The noise makes repeated perceptions of one cell differ a little, as on the robot.

Speed (about 1 ms at 640x480 for a gray frame, 2 ms for a BGR one): the room and the
sensor noise bank are made once and cached; a call warps only the screen's bounding
box, renders a gray frame in one channel until the per-channel lighting lookup tables
turn it into BGR, and adds a randomly shifted window of the noise bank instead of
drawing fresh noise.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import cv2
import numpy as np

#: Pepper's top camera (OV5640): 56.3 x 43.7 degrees field of view.
HFOV_DEG = 56.3
VFOV_DEG = 43.7

# How the monitor looks: plastic bezel and panel black/white levels (uint8).
_BEZEL = 22.0
_PANEL_BLACK = 28.0
_PANEL_WHITE = 235.0
# Warm indoor light as the camera's fixed white balance sees it (B, G, R gains).
_WHITE_BALANCE = np.array([0.93, 1.0, 1.06])
# Extra room around the noise bank so a random shift gives a fresh noise window.
_NOISE_PAD = 61
# The noise bank is stored as uint8 around this bias (room for +-127, ~3 sigma of 40).
_NOISE_BIAS = 128
_MAX_NOISE_SIGMA = 40.0
_NOISE_BANK_SEED = 20210823
# Sub-pixel bits for drawing the bezel polygon.
_SHIFT = 4


@dataclass(frozen=True)
class CameraModel:
    """How the simulated camera films the monitor; every jitter is drawn uniformly in +-max."""

    width: int = 640
    height: int = 480
    #: height of the screen in the image at the nominal distance, as a fraction of the image height
    screen_fraction: float = 0.55
    #: bezel width as a fraction of the screen height
    bezel_fraction: float = 0.06
    max_yaw_deg: float = 4.0
    max_pitch_deg: float = 3.0
    max_roll_deg: float = 3.0
    #: relative distance jitter (0.08: the screen appears 8 % smaller or larger)
    max_scale_jitter: float = 0.08
    blur_sigma: tuple[float, float] = (0.4, 1.2)
    #: multiplicative lighting change; each channel also gets a small white-balance tint
    gain: tuple[float, float] = (0.8, 1.1)
    max_tint: float = 0.04
    offset: tuple[float, float] = (-12.0, 12.0)
    noise_sigma: float = 4.0
    #: None: raw frames (kBGR); an int 1-100: JPEG-compress each film at that quality
    jpeg_quality: int | None = None

    def __post_init__(self) -> None:
        if self.width < 16 or self.height < 16:
            raise ValueError(f"camera image must be at least 16x16, got {self.width}x{self.height}")
        if not 0.05 <= self.screen_fraction <= 0.9:
            raise ValueError(f"screen_fraction must be in [0.05, 0.9], got {self.screen_fraction}")
        for name in ("blur_sigma", "gain", "offset"):
            low, high = getattr(self, name)
            if low > high:
                raise ValueError(f"{name} range is reversed: {low} > {high}")
        if self.blur_sigma[0] < 0 or self.gain[0] <= 0:
            raise ValueError("blur sigma must be non-negative and gain positive")
        if not 0 <= self.noise_sigma <= _MAX_NOISE_SIGMA:
            raise ValueError(f"noise_sigma must be in [0, {_MAX_NOISE_SIGMA}], got {self.noise_sigma}")
        if not 0 <= self.max_scale_jitter < 0.5:
            raise ValueError(f"max_scale_jitter must be in [0, 0.5), got {self.max_scale_jitter}")
        if self.jpeg_quality is not None and not 1 <= self.jpeg_quality <= 100:
            raise ValueError(f"jpeg_quality must be 1-100 or None, got {self.jpeg_quality}")

    @property
    def focal(self) -> tuple[float, float]:
        """(fx, fy) in pixels from the field of view."""
        fx = (self.width / 2) / math.tan(math.radians(HFOV_DEG) / 2)
        fy = (self.height / 2) / math.tan(math.radians(VFOV_DEG) / 2)
        return fx, fy

    def film(self, frame: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The camera image (uint8 BGR, height x width x 3) of the monitor showing ``frame``.

        ``frame`` is a uint8 gray (H, W) or BGR (H, W, 3) image of any size; its aspect
        ratio is kept on the screen.
        """
        screen = _screen_pixels(frame)
        yaw, pitch, roll = rng.uniform(-1.0, 1.0, 3) * (
            self.max_yaw_deg,
            self.max_pitch_deg,
            self.max_roll_deg,
        )
        scale = 1.0 + rng.uniform(-self.max_scale_jitter, self.max_scale_jitter)
        sigma = rng.uniform(*self.blur_sigma)
        tint = 1.0 + rng.uniform(-self.max_tint, self.max_tint, 3)
        gain = rng.uniform(*self.gain) * _WHITE_BALANCE * tint
        offset = rng.uniform(*self.offset)
        shift_y, shift_x = rng.integers(0, _NOISE_PAD, 2)

        pose = self._pose_homography(yaw, pitch, roll)
        place = self._placement(screen.shape[1], screen.shape[0], scale)
        bezel = self._bezel_corners(screen.shape[1], screen.shape[0], scale)

        # A gray frame is rendered in one channel (a third of the work) and only the
        # lighting curves, which differ per channel, turn it into BGR.
        gray = screen.ndim == 2
        image = _room(self.width, self.height, gray).copy()
        bezel_value = _BEZEL if gray else (_BEZEL,) * 3
        cv2.fillConvexPoly(
            image, _project(pose, bezel), bezel_value, lineType=cv2.LINE_AA, shift=_SHIFT
        )
        _warp_into(image, screen, pose @ place)
        if sigma > 0.05:
            image = cv2.GaussianBlur(image, (0, 0), sigma)
        lut = _lighting_lut(gain, offset)
        if gray:
            image = cv2.merge([cv2.LUT(image, lut[:, :, c]) for c in range(3)])
        else:
            image = cv2.LUT(image, lut)
        if self.noise_sigma > 0:
            bank = _noise_bank(self.width, self.height, self.noise_sigma)
            window = bank[shift_y : shift_y + self.height, shift_x : shift_x + self.width]
            # saturate(image + (window - bias)) in one pass
            image = cv2.addWeighted(image, 1.0, window, 1.0, -_NOISE_BIAS)
        if self.jpeg_quality is not None:
            _, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
            image = cv2.imdecode(buf, cv2.IMREAD_COLOR)
        return image

    # -- geometry ---------------------------------------------------------------------

    def _pose_homography(self, yaw: float, pitch: float, roll: float) -> np.ndarray:
        """Image-to-image map of a pure camera rotation: ``K R K^-1``."""
        fx, fy = self.focal
        k = np.array([[fx, 0, self.width / 2], [0, fy, self.height / 2], [0, 0, 1]])
        r, _ = cv2.Rodrigues(np.radians([pitch, yaw, roll]))
        return k @ r @ np.linalg.inv(k)

    def _screen_size(self, fw: int, fh: int, scale: float) -> tuple[float, float]:
        h = self.screen_fraction * self.height * scale
        return h * fw / fh, h

    def _placement(self, fw: int, fh: int, scale: float) -> np.ndarray:
        """Frame pixels -> the screen rectangle centred in the unrotated image."""
        w, h = self._screen_size(fw, fh, scale)
        sx, sy = w / fw, h / fh
        x0, y0 = (self.width - w) / 2, (self.height - h) / 2
        # pixel centres: frame pixel (0, 0) covers [0, 1), so its centre lands half a step in
        return np.array([[sx, 0, x0 + 0.5 * sx - 0.5], [0, sy, y0 + 0.5 * sy - 0.5], [0, 0, 1]])

    def _bezel_corners(self, fw: int, fh: int, scale: float) -> np.ndarray:
        w, h = self._screen_size(fw, fh, scale)
        b = self.bezel_fraction * h
        x0, y0 = (self.width - w) / 2 - b, (self.height - h) / 2 - b
        x1, y1 = x0 + w + 2 * b, y0 + h + 2.6 * b  # monitors have a deeper bottom bezel
        return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])


def _project(h: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Integer polygon (fixed point, ``_SHIFT`` fractional bits) of ``points`` under ``h``."""
    p = cv2.perspectiveTransform(points.reshape(-1, 1, 2).astype(np.float64), h).reshape(-1, 2)
    return np.round(p * (1 << _SHIFT)).astype(np.int32)


def _warp_into(image: np.ndarray, screen: np.ndarray, h: np.ndarray) -> None:
    """Draw ``screen`` through homography ``h`` onto ``image``, touching only its bounding box."""
    fh, fw = screen.shape[:2]
    corners = np.array([[-0.5, -0.5], [fw - 0.5, -0.5], [fw - 0.5, fh - 0.5], [-0.5, fh - 0.5]])
    p = cv2.perspectiveTransform(corners.reshape(-1, 1, 2), h).reshape(-1, 2)
    x0, y0 = np.maximum(np.floor(p.min(axis=0)).astype(int), 0)
    x1, y1 = np.minimum(np.ceil(p.max(axis=0)).astype(int) + 1, (image.shape[1], image.shape[0]))
    if x1 <= x0 or y1 <= y0:
        return
    roi = image[y0:y1, x0:x1]
    to_roi = np.array([[1, 0, -x0], [0, 1, -y0], [0, 0, 1]], dtype=np.float64) @ h
    cv2.warpPerspective(
        screen,
        to_roi,
        (x1 - x0, y1 - y0),
        dst=roi,
        flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_TRANSPARENT,
    )


# -- the picture --------------------------------------------------------------------


def _screen_pixels(frame: np.ndarray) -> np.ndarray:
    """The frame as the panel emits it (gray or BGR), with the panel's black and white levels."""
    if not isinstance(frame, np.ndarray) or frame.dtype != np.uint8:
        raise ValueError("frame must be a uint8 numpy image")
    if frame.ndim == 3 and frame.shape[2] == 1:
        frame = frame[:, :, 0]
    if not (frame.ndim == 2 or (frame.ndim == 3 and frame.shape[2] == 3)):
        raise ValueError(f"frame must be gray (H, W) or BGR (H, W, 3), got shape {frame.shape}")
    if min(frame.shape[:2]) < 2:
        raise ValueError(f"frame is too small to show: {frame.shape[1]}x{frame.shape[0]}")
    return cv2.LUT(frame, _PANEL_LUT)


_PANEL_LUT = np.round(np.linspace(_PANEL_BLACK, _PANEL_WHITE, 256)).astype(np.uint8)


@functools.lru_cache(maxsize=8)
def _room(width: int, height: int, gray: bool) -> np.ndarray:
    """A dim, smoothly lit room wall (brighter towards the top left); read-only."""
    y, x = np.mgrid[0:height, 0:width].astype(np.float32)
    light = 92 - 28 * (y / height) - 14 * (x / width)
    vignette = 1 - 0.25 * (((x - width / 2) / width) ** 2 + ((y - height / 2) / height) ** 2)
    room = np.clip(np.round(light * vignette), 0, 255).astype(np.uint8)
    if not gray:
        room = cv2.cvtColor(room, cv2.COLOR_GRAY2BGR)
    room.setflags(write=False)
    return room


@functools.lru_cache(maxsize=8)
def _noise_bank(width: int, height: int, sigma: float) -> np.ndarray:
    """Gaussian sensor noise a little larger than the image, as uint8 around ``_NOISE_BIAS``.

    Drawing fresh normal noise for 921,600 values costs ~10 ms; a randomly shifted
    window of one fixed bank gives a different noise image per film for one addition.
    """
    rng = np.random.default_rng(_NOISE_BANK_SEED)
    shape = (height + _NOISE_PAD, width + _NOISE_PAD, 3)
    bank = np.clip(np.round(rng.normal(_NOISE_BIAS, sigma, shape)), 0, 255).astype(np.uint8)
    bank.setflags(write=False)
    return bank


def _lighting_lut(gain: np.ndarray, offset: float) -> np.ndarray:
    """One 256-entry curve per channel: ``v * gain_c + offset``, saturated."""
    v = np.arange(256, dtype=np.float64)[:, None] * gain[None, :] + offset
    return np.clip(np.round(v), 0, 255).astype(np.uint8).reshape(1, 256, 3)
