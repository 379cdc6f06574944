"""The simulated robot's camera: what Pepper's top camera sees when it looks at the monitor.

:meth:`CameraModel.film` places the monitor frame (the screen service's ``/frame.png``)
as a bright screen inside a dark bezel in front of a dimmer room, seen from a small
random head pose (a homography ``K R K^-1`` of the camera's rotation, plus a distance
jitter), then blurs it, changes the lighting, adds sensor noise and optionally
JPEG-compresses it. Every draw comes from the ``rng`` handed in, in one fixed order
whatever the colour, so one seed gives one film, and a gray and a BGR film of the same
draws show the same picture. The noise makes repeated perceptions of one cell differ a
little, as on the robot.

The defaults are the camera ``trustlab calibrate`` fitted to the study's recorded
sessions (``trustlab/calibration/study-profile.json``): the robot sees the screen low and
to the right, where the study's fixed crop takes it, holds its head almost still, and the
room's light changes from run to run (:meth:`CameraModel.for_run`) and a little from look
to look. A perception profile may film with other fields (:mod:`domain.perception`: the
``clean`` profile's camera, a centred screen and strong head jitter).

``color="gray"`` films the luma channel only, as NAOqi's kYuvColorSpace (0) gives it:
one lighting curve whose gain is the white balance and tint weighed as a luma
conversion weighs B, G and R. ``color="bgr"`` films kBGR: one curve per channel.

Speed (``bench/bench_camera.py``; its figures in docs/performance.md): the panel-levelled
frame is kept per read-only frame; the room and the sensor noise bank are made once; a call
warps only the screen's bounding box (with a constant border, which warps faster than a
transparent one), blurs only the screen and bezel (the room
around them is smooth), renders a gray frame in one channel, and lights each output
channel and adds a randomly shifted window of the noise bank in one pass
(``addWeighted``) instead of drawing fresh noise. All draws are one ``rng.random`` call.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import threading
from typing import Annotated, Literal, get_args

import cv2
import numpy as np
from pydantic import Field, ValidationInfo, field_validator

from domain.params import Must, params

#: Pepper's top camera (OV5640): 56.3 x 43.7 degrees field of view.
HFOV_DEG = 56.3
VFOV_DEG = 43.7
#: what a film can be: one luma channel (kYuvColorSpace) or BGR (kBGRColorSpace)
Color = Literal["gray", "bgr"]
COLORS: tuple[str, ...] = get_args(Color)

# How the monitor looks: plastic bezel and panel black/white levels (uint8).
_BEZEL = 22.0
_PANEL_BLACK = 28.0
_PANEL_WHITE = 235.0
# Warm indoor light as the camera's fixed white balance sees it (B, G, R gains).
_WHITE_BALANCE = (0.93, 1.0, 1.06)
# How luma weighs B, G, R (ITU-R BT.601, as cv2.COLOR_BGR2GRAY and a camera's Y).
_LUMA = (0.114, 0.587, 0.299)
# Extra room around the noise bank so a random shift gives a fresh noise window.
_NOISE_PAD = 61
# The noise bank is stored as uint8 around this bias (room for +-127, ~3 sigma of 40).
_NOISE_BIAS = 128
_MAX_NOISE_SIGMA = 40.0
#: the largest image Pepper's cameras give (k4VGA): also bounds what one simulated film costs
MAX_WIDTH, MAX_HEIGHT = 2560, 1920
_NOISE_BANK_SEED = 20210823
# Sub-pixel bits for drawing the bezel polygon.
_SHIFT = 4
# Below this sigma the blur would not change a pixel.
_MIN_BLUR = 0.05
# Panel-levelled frames kept (a scene shows a handful of frames; several robots share them).
_SCREENS_KEPT = 64

#: a (low, high) range of draws, low <= high (each a uniform draw between them)
Range = tuple[float, float]
_Fraction = Annotated[float, Field(ge=0.0, le=1.0)]
_Degrees = Annotated[float, Must("a field of view in {interval} degrees")]
#: the ranges whose low end must be at most their high end
_RANGES = ("blur_sigma", "gain", "offset", "run_gain", "run_offset")


@params
class CameraModel:
    """How the simulated camera films the monitor; every jitter is drawn uniformly in +-max."""

    #: the image size: at least 16x16, at most Pepper's largest (MAX_WIDTH x MAX_HEIGHT)
    width: int = Field(640, ge=16, le=MAX_WIDTH)
    height: int = Field(480, ge=16, le=MAX_HEIGHT)
    #: the lens's field of view, degrees (horizontal, vertical): Pepper's top camera by default
    hfov_deg: _Degrees = Field(HFOV_DEG, ge=1.0, lt=180.0)
    vfov_deg: _Degrees = Field(VFOV_DEG, ge=1.0, lt=180.0)
    #: height of the screen in the image at the nominal distance, as a fraction of the image height
    screen_fraction: float = Field(0.5059, ge=0.05, le=0.9)
    #: where the screen's centre sits in the unrotated image, as fractions (x, y) of its width
    #: and height (0.5, 0.5: straight ahead; the study's robot saw it low and to the right)
    screen_center: tuple[_Fraction, _Fraction] = (0.5484375, 0.7125)
    #: bezel width as a fraction of the screen height
    bezel_fraction: float = 0.06
    max_yaw_deg: float = 0.007
    max_pitch_deg: float = 0.007
    max_roll_deg: float = 0.007
    #: relative distance jitter (0.08: the screen appears 8 % smaller or larger)
    max_scale_jitter: float = Field(0.0054, ge=0.0, lt=0.5)
    blur_sigma: tuple[Annotated[float, Field(ge=0.0)], float] = (0.4, 1.2)
    #: multiplicative lighting change; each channel also gets a small white-balance tint
    gain: tuple[Annotated[float, Field(gt=0.0)], float] = (0.8598, 0.9053)
    max_tint: float = 0.04
    offset: Range = (-3.71, 3.71)
    #: the room's lighting of one run (a session), drawn once by :meth:`for_run`: it scales
    #: ``gain`` and shifts ``offset``, which then vary look by look around it
    run_gain: tuple[Annotated[float, Field(gt=0.0)], float] = (0.9792, 1.0208)
    run_offset: Range = (-18.79, 18.79)
    noise_sigma: float = Field(15.96, ge=0.0, le=_MAX_NOISE_SIGMA)
    #: None: raw frames; an int 1-100: JPEG-compress each film at that quality
    jpeg_quality: Annotated[int, Field(ge=1, le=100)] | None = None
    #: "gray": uint8 (H, W), the Y of kYuvColorSpace; "bgr": uint8 (H, W, 3), kBGRColorSpace
    color: Annotated[Color, Must("'gray' (kYuv, luma only) or 'bgr' (kBGR)")] = "gray"

    @field_validator(*_RANGES)
    @classmethod
    def _in_order(cls, pair: Range, info: ValidationInfo) -> Range:
        if pair[0] > pair[1]:
            raise ValueError(f"{info.field_name} range is reversed: {pair[0]} > {pair[1]}")
        return pair

    def for_run(self, rng: np.random.Generator) -> CameraModel:
        """This camera in one run's room: its lighting drawn once from ``rng`` (two uniform
        draws: the run's gain, then its offset), looks then varying around it."""
        g, o = rng.random(2).tolist()
        gain, offset = _between(g, *self.run_gain), _between(o, *self.run_offset)
        return dataclasses.replace(
            self, gain=(self.gain[0] * gain, self.gain[1] * gain),
            offset=(self.offset[0] + offset, self.offset[1] + offset), run_gain=(1.0, 1.0), run_offset=(0.0, 0.0))

    @property
    def focal(self) -> tuple[float, float]:
        """(fx, fy) in pixels from the field of view."""
        return _focal(self.width, self.height, self.hfov_deg, self.vfov_deg)

    def film(self, frame: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The camera image of the monitor showing ``frame``: uint8 gray (height, width) for
        ``color="gray"``, uint8 BGR (height, width, 3) for ``color="bgr"``.

        ``frame`` is a uint8 gray (H, W) or BGR (H, W, 3) image of any size; its aspect
        ratio is kept on the screen. A read-only frame is taken to stay as it is: its
        panel-levelled pixels are kept for the next film of it.
        """
        gray = self.color == "gray"
        screen = _screen_pixels(frame, gray)
        # every draw in one call (a uniform draw is low + (high - low) * u, as in
        # Generator.uniform), in this order: yaw, pitch, roll, distance, blur, the three
        # channels' tints, gain, offset, the noise window's row and column
        u = rng.random(12).tolist()
        turns = (self.max_yaw_deg, self.max_pitch_deg, self.max_roll_deg)
        yaw, pitch, roll = (_between(v, -m, m) for v, m in zip(u, turns))
        scale = 1.0 + _between(u[3], -self.max_scale_jitter, self.max_scale_jitter)
        sigma = _between(u[4], *self.blur_sigma)
        light = _between(u[8], *self.gain)
        gains = [
            light * balance * (1.0 + _between(v, -self.max_tint, self.max_tint))
            for balance, v in zip(_WHITE_BALANCE, u[5:8])
        ]
        if gray:  # one curve, weighed as the luma of the BGR film of these draws
            gains = [sum(w * g for w, g in zip(_LUMA, gains))]
        offset = _between(u[9], *self.offset)
        shift_y, shift_x = int(u[10] * _NOISE_PAD), int(u[11] * _NOISE_PAD)

        fh, fw = screen.shape[:2]
        pose = self._pose_homography(yaw, pitch, roll)
        quad, bezel = self._outlines(fw, fh, scale, pose)
        rim = _fixed(bezel)

        # A gray frame is rendered in one channel (a third of the work) up to the lighting,
        # which makes each output channel from it.
        one_channel = screen.ndim == 2
        image = _room(self.width, self.height, one_channel).copy()
        colour = _BEZEL if one_channel else (_BEZEL,) * 3
        cv2.fillConvexPoly(image, rim, colour, lineType=cv2.LINE_AA, shift=_SHIFT)
        _warp_into(image, screen, pose @ self._placement(fw, fh, scale), quad, rim)
        if sigma > _MIN_BLUR:
            _blur_around(image, bezel, sigma)
        bank = _noise_bank(self.width, self.height, self.noise_sigma, len(gains))
        window = (slice(shift_y, shift_y + self.height), slice(shift_x, shift_x + self.width))
        image = _expose(image, gains, offset, [plane[window] for plane in bank])
        if self.jpeg_quality is not None:
            _, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
            image = cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE if gray else cv2.IMREAD_COLOR)
        return image

    # -- geometry ---------------------------------------------------------------------

    def _pose_homography(self, yaw: float, pitch: float, roll: float) -> np.ndarray:
        """Image-to-image map of a pure camera rotation: ``K R K^-1``."""
        k, k_inv = _intrinsics(self.width, self.height, self.hfov_deg, self.vfov_deg)
        r, _ = cv2.Rodrigues(np.radians([pitch, yaw, roll]))
        return k @ r @ k_inv

    def _screen_size(self, fw: int, fh: int, scale: float) -> tuple[float, float]:
        h = self.screen_fraction * self.height * scale
        return h * fw / fh, h

    def _corner(self, w: float, h: float) -> tuple[float, float]:
        """The top left of a ``w`` x ``h`` screen at ``screen_center`` in the unrotated image."""
        cx, cy = self.screen_center
        return cx * self.width - w / 2, cy * self.height - h / 2

    def _placement(self, fw: int, fh: int, scale: float) -> np.ndarray:
        """Frame pixels -> the screen rectangle at ``screen_center`` in the unrotated image."""
        w, h = self._screen_size(fw, fh, scale)
        sx, sy = w / fw, h / fh
        x0, y0 = self._corner(w, h)
        # pixel centres: frame pixel (0, 0) covers [0, 1), so its centre lands half a step in
        return np.array([[sx, 0, x0 + 0.5 * sx - 0.5], [0, sy, y0 + 0.5 * sy - 0.5], [0, 0, 1]])

    def _outlines(
        self, fw: int, fh: int, scale: float, pose: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The screen's outer corners and the bezel's in the image under ``pose`` ((4, 2) each)."""
        w, h = self._screen_size(fw, fh, scale)
        b = self.bezel_fraction * h
        x0, y0 = self._corner(w, h)
        # the screen's pixels reach half a pixel out from the first and last pixel centres
        sx0, sy0, sx1, sy1 = x0 - 0.5, y0 - 0.5, x0 + w - 0.5, y0 + h - 0.5
        bx0, by0, bx1, by1 = x0 - b, y0 - b, x0 + w + b, y0 + h + 1.6 * b  # a deeper bottom bezel
        corners = np.array([sx0, sy0, sx1, sy0, sx1, sy1, sx0, sy1, bx0, by0, bx1, by0, bx1, by1, bx0, by1])
        p = cv2.perspectiveTransform(corners.reshape(8, 1, 2), pose).reshape(8, 2)
        return p[:4], p[4:]


def _between(u: float, low: float, high: float) -> float:
    """The uniform draw in [low, high) of ``u`` in [0, 1)."""
    return low + (high - low) * u


def _focal(width: int, height: int, hfov_deg: float = HFOV_DEG, vfov_deg: float = VFOV_DEG) -> tuple[float, float]:
    fx = (width / 2) / math.tan(math.radians(hfov_deg) / 2)
    fy = (height / 2) / math.tan(math.radians(vfov_deg) / 2)
    return fx, fy


@functools.lru_cache(maxsize=8)
def _intrinsics(width: int, height: int, hfov_deg: float = HFOV_DEG,
                vfov_deg: float = VFOV_DEG) -> tuple[np.ndarray, np.ndarray]:
    """The camera matrix K and its inverse."""
    fx, fy = _focal(width, height, hfov_deg, vfov_deg)
    k = np.array([[fx, 0, width / 2], [0, fy, height / 2], [0, 0, 1]])
    return k, np.linalg.inv(k)


def _fixed(points: np.ndarray) -> np.ndarray:
    """Integer polygon (fixed point, ``_SHIFT`` fractional bits) of float ``points``."""
    return np.round(points * (1 << _SHIFT)).astype(np.int32)


def _box(points: np.ndarray, margin: int, image: np.ndarray) -> tuple[int, int, int, int]:
    """(x0, y0, x1, y1): the pixels covering ``points`` and ``margin`` more, inside ``image``."""
    xs, ys = points.T.tolist()  # plain floats: numpy's reductions cost more on 4 points
    return (
        max(math.floor(min(xs)) - margin, 0),
        max(math.floor(min(ys)) - margin, 0),
        min(math.ceil(max(xs)) + margin + 1, image.shape[1]),
        min(math.ceil(max(ys)) + margin + 1, image.shape[0]),
    )


def _warp_into(
    image: np.ndarray, screen: np.ndarray, h: np.ndarray, quad: np.ndarray, rim: np.ndarray
) -> None:
    """Draw ``screen`` through homography ``h`` (its outline: ``quad``) onto ``image``, which
    already shows the bezel (polygon ``rim``, fixed point), touching only the screen's
    bounding box.

    Beyond the screen's edge the warp samples the bezel's colour: the edge blends into the
    bezel as a camera sees it, and a constant border warps faster than a transparent
    one. When the box pokes out of the bezel (a thin bezel, a strong roll), only the
    screen and its soft edge are copied in, so the room and the bezel's rim stay as drawn.
    """
    x0, y0, x1, y1 = _box(quad, 0, image)
    if x1 <= x0 or y1 <= y0:
        return
    roi = image[y0:y1, x0:x1]
    to_roi = np.array([[1, 0, -x0], [0, 1, -y0], [0, 0, 1]], dtype=np.float64) @ h
    one = 1 << _SHIFT  # a pixel in fixed point
    inside = all(
        cv2.pointPolygonTest(rim, (x * one, y * one), True) > one
        for x, y in ((x0, y0), (x1, y0), (x1, y1), (x0, y1))
    )
    warped = cv2.warpPerspective(
        screen,
        to_roi,
        (x1 - x0, y1 - y0),
        dst=roi if inside else None,
        flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=(_BEZEL,) * 3,
    )
    if not inside:
        # the screen grown by its soft edge (1.5 px)
        out = quad - quad.mean(axis=0)
        grown = quad + 1.5 * np.sqrt(2) * out / np.linalg.norm(out, axis=1, keepdims=True)
        mask = np.zeros(roi.shape[:2], np.uint8)
        cv2.fillConvexPoly(mask, _fixed(grown - (x0, y0)), 255, shift=_SHIFT)
        cv2.copyTo(warped, mask, roi)


def _blur_around(image: np.ndarray, polygon: np.ndarray, sigma: float) -> None:
    """Gaussian-blur ``image`` in place inside ``polygon``'s bounding box and the kernel's
    reach around it.

    Outside lies only the room, whose light changes by a fraction of a level per pixel:
    blurring it would change nothing, and the box's mirrored border stays as smooth. The
    kernel is GaussianBlur's for uint8 (3 sigma each side); a separable float filter runs
    it faster than GaussianBlur's fixed-point one.
    """
    size = round(6 * sigma + 1) | 1
    x0, y0, x1, y1 = _box(polygon, size // 2 + 1, image)
    if x1 > x0 and y1 > y0:
        roi = image[y0:y1, x0:x1]
        kernel = cv2.getGaussianKernel(size, sigma)
        cv2.sepFilter2D(roi, -1, kernel, kernel, dst=roi)  # in place: the same pixels, no copy back


def _expose(image: np.ndarray, gains: list[float], offset: float, noise: list[np.ndarray]) -> np.ndarray:
    """Each output channel ``saturate(v * gain_c + offset + noise_c)`` in one pass.

    ``image`` has one channel (made into ``len(gains)`` channels) or one per gain;
    ``noise`` holds one plane per gain, around ``_NOISE_BIAS``.
    """
    if len(gains) == 1 and image.ndim == 2:  # lit in place: the film's own buffer, no second image
        return cv2.addWeighted(image, gains[0], noise[0], 1.0, offset - _NOISE_BIAS, dst=image)
    planes = (image,) * len(gains) if image.ndim == 2 else cv2.split(image)
    lit = [
        cv2.addWeighted(plane, gain, bank, 1.0, offset - _NOISE_BIAS)
        for plane, gain, bank in zip(planes, gains, noise)
    ]
    return lit[0] if len(lit) == 1 else cv2.merge(lit)


# -- the picture --------------------------------------------------------------------


_SCREENS: dict[tuple[int, bool], tuple[np.ndarray, np.ndarray]] = {}
_SCREENS_LOCK = threading.Lock()


def _screen_pixels(frame: np.ndarray, gray: bool) -> np.ndarray:
    """The frame as the panel emits it, with the panel's black and white levels: gray
    (H, W) for a gray frame or a gray film, else BGR; kept for a read-only frame."""
    if not isinstance(frame, np.ndarray) or frame.dtype != np.uint8:
        raise ValueError("frame must be a uint8 numpy image")
    key = (id(frame), gray)
    kept = _SCREENS.get(key)
    if kept is not None:  # the entry holds the frame, so its id is not reused meanwhile
        return kept[1]
    image = frame[:, :, 0] if frame.ndim == 3 and frame.shape[2] == 1 else frame
    if not (image.ndim == 2 or (image.ndim == 3 and image.shape[2] == 3)):
        raise ValueError(f"frame must be gray (H, W) or BGR (H, W, 3), got shape {frame.shape}")
    if min(image.shape[:2]) < 2:
        raise ValueError(f"frame is too small to show: {image.shape[1]}x{image.shape[0]}")
    if gray and image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    screen = cv2.LUT(image, _PANEL_LUT)
    screen.setflags(write=False)
    if not frame.flags.writeable:
        with _SCREENS_LOCK:
            if len(_SCREENS) >= _SCREENS_KEPT:
                del _SCREENS[next(iter(_SCREENS))]
            _SCREENS[key] = (frame, screen)
    return screen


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
def _noise_bank(width: int, height: int, sigma: float, channels: int) -> np.ndarray:
    """Gaussian sensor noise a little larger than the image, one plane per channel, as
    uint8 around ``_NOISE_BIAS`` (all ``_NOISE_BIAS`` for no noise).

    Drawing fresh normal noise for every value of every film would cost more than the rest
    of the film; a randomly shifted window of one fixed bank gives a different noise image
    per film for no extra pass.
    The bank is a constant of the model (the sensor's noise texture, like the room's
    picture), not a draw of any run: a film's randomness, its window's offset included,
    is all in the ``rng`` handed to :meth:`CameraModel.film`.
    """
    rng = np.random.default_rng(_NOISE_BANK_SEED)
    shape = (channels, height + _NOISE_PAD, width + _NOISE_PAD)
    bank = np.clip(np.round(rng.normal(_NOISE_BIAS, sigma, shape)), 0, 255).astype(np.uint8)
    bank.setflags(write=False)
    return bank
