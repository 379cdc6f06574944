"""The simulated robot's camera: what Pepper's top camera sees when it looks at the monitor.

:meth:`CameraModel.film` films the monitor frame (the screen service's ``/frame.png``) as
light: the panel turns the frame's levels into luminance (its gamma and black level), the
picture lands on the sensor reduced by area (each sensor pixel integrates the light on it)
inside a dark bezel in front of a dimmer room, seen from the robot's pose (a homography
``K R K^-1`` of the camera's rotation, plus its distance), blurred by the focus, exposed and
encoded by the camera's gamma; the sensor's noise is added to the output levels and the
film optionally JPEG-compressed. Every draw comes from the ``rng`` handed in, in one fixed
order whatever the colour, so one seed gives one film, and a gray and a BGR film of the same
draws show the same picture. The noise makes repeated perceptions of one cell differ a
little, as on the robot.

Every parameter is physical (the robot's pose and distance, the lens, the focus, exposure,
sensor noise, the monitor's gamma and black): none is keyed to a cell, a grid position or a
pattern. The defaults are the study's set-up: the picture where the study's fixed crop
(rows 232:452, columns 238:464 of 640x480) was chosen to frame it, the robot standing
still through a run (:meth:`CameraModel.for_run` draws where it stands, within a pixel, and
the room's light, steady here), the camera's exposure and noise as ``trustlab calibrate``
fitted them to the study's recorded sessions (``trustlab/calibration/study-profile.json``).
A perception profile may film with other fields (:mod:`domain.perception`: the ``clean``
profile's camera, a centred screen, strong head jitter, light linear in the levels).

``color="gray"`` films the luma channel only, as NAOqi's kYuvColorSpace (0) gives it: the
luma of the three encoded channels, each exposed with its white balance and tint.
``color="bgr"`` films kBGR.

Speed (``bench/bench_camera.py``; its figures in docs/performance.md): the frame's luminance
reduced to its size on the sensor is kept per read-only frame and size; the room is kept
encoded per exposure; a call renders in light only the bezel's box and the blur's reach
around it, and adds a randomly shifted window of a fixed noise bank in the same pass that
saturates the output to uint8 (``addWeighted``) instead of drawing fresh noise. All draws are
one ``rng.random`` call.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import threading
from typing import Annotated, Any, Literal, get_args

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

# The room's light as the camera saw it at the study's exposure (uint8 levels of the old
# uint8 model, made luminances by :func:`_luminance_of_level`): the plastic bezel, the wall.
_BEZEL_LEVEL = 22.0
#: the exposure the room's levels were seen at
_ROOM_EXPOSURE = 1.4
# Warm indoor light as the camera's fixed white balance sees it (B, G, R gains).
_WHITE_BALANCE = (0.93, 1.0, 1.06)
# How luma weighs B, G, R (ITU-R BT.601, as cv2.COLOR_BGR2GRAY and a camera's Y).
_LUMA = (0.114, 0.587, 0.299)
# Extra room around the noise bank so a random shift gives a fresh noise window.
_NOISE_PAD = 61
# The noise bank holds uint8 levels around this bias (room for +-127, ~3 sigma of 40).
_NOISE_BIAS = 128
_MAX_NOISE_SIGMA = 40.0
#: the largest image Pepper's cameras give (k4VGA): also bounds what one simulated film costs
MAX_WIDTH, MAX_HEIGHT = 2560, 1920
_NOISE_BANK_SEED = 20210823
# Sub-pixel bits for drawing the bezel polygon.
_SHIFT = 4
# Below this sigma the blur would not change a pixel.
_MIN_BLUR = 0.05
# Bytes of screens kept, each a frame's luminance reduced to its size on one camera's image (a
# scene shows a handful of frames, each run's camera sees them at its own size): ~200 KB each at
# 640x480.
_SCREENS_BYTES = 32 * 2**20
# Bytes of films kept before their noise (the bezel's box in light, ~250 KB at 640x480), per
# read-only frame and draws: every cell of the runs that film at once in one process (the agent
# runs the protocol's 15 together: 300 at 20 cells), with room to spare.
_LEVELS_BYTES = 128 * 2**20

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
    #: height of the lit picture in the image at the nominal distance, as a fraction of the
    #: image height: the study's fixed crop (rows 232:452 of 480) framed it, 220/480
    screen_fraction: float = Field(220 / 480, ge=0.05, le=0.9)
    #: where the picture's centre sits in the unrotated image, as fractions (x, y) of its width
    #: and height (0.5, 0.5: straight ahead); the study's robot saw it low and to the right,
    #: at the centre of its crop (columns 238:464, rows 232:452)
    screen_center: tuple[_Fraction, _Fraction] = (351 / 640, 342 / 480)
    #: how much wider than the frame's own aspect ratio the picture appears in the image (the
    #: study's square pictures filled its 226 x 220 crop: 226/220)
    pixel_aspect: float = Field(226 / 220, gt=0.1, lt=10.0)
    #: bezel width as a fraction of the screen height
    bezel_fraction: float = 0.06
    #: the monitor: the panel's luminance is black + (1 - black) * (level / 255) ** gamma,
    #: relative to its white
    display_gamma: float = Field(2.2, ge=0.5, le=4.0)
    panel_black: float = Field(0.004, ge=0.0, lt=0.5)
    #: the camera: exposure (a luminance of 1 / exposure saturates) and the encoding gamma of
    #: its output levels, 255 * (exposure * luminance) ** (1 / gamma)
    exposure: float = Field(1.6064, gt=0.0, le=100.0)
    camera_gamma: float = Field(2.2, ge=0.5, le=4.0)
    #: the head's pose jitter per look (degrees) and the distance's (relative size of the
    #: screen; 0.08: 8 % smaller or larger)
    max_yaw_deg: float = 0.0
    max_pitch_deg: float = 0.0
    max_roll_deg: float = 0.0
    max_scale_jitter: float = Field(0.0, ge=0.0, lt=0.5)
    #: where the robot stands in one run (drawn once by :meth:`for_run`): the picture shifted by
    #: up to this many pixels each way, its size changed by up to this fraction
    run_shift_px: float = Field(1.972, ge=0.0, le=50.0)
    run_scale_jitter: float = Field(0.005, ge=0.0, lt=0.5)
    #: focus blur, a Gaussian's sigma in pixels, drawn per look
    blur_sigma: tuple[Annotated[float, Field(ge=0.0)], float] = (0.3, 0.3)
    #: multiplicative light change per look (on the luminance); each channel also gets a small
    #: white-balance tint
    gain: tuple[Annotated[float, Field(gt=0.0)], float] = (1.0, 1.0)
    max_tint: float = 0.0
    #: added to the output levels per look (the sensor's black level)
    offset: Range = (0.0, 0.0)
    #: the room's lighting of one run (a session), drawn once by :meth:`for_run`: it scales
    #: ``gain`` and shifts ``offset``, which then vary look by look around it
    run_gain: tuple[Annotated[float, Field(gt=0.0)], float] = (1.0, 1.0)
    run_offset: Range = (0.0, 0.0)
    #: the sensor's noise, sigma in output levels
    noise_sigma: float = Field(3.1, ge=0.0, le=_MAX_NOISE_SIGMA)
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
        """This camera in one run's room: its lighting and where the robot stands drawn once
        from ``rng`` (five uniform draws: the run's gain, its offset, the picture's shift
        across and down, its size), looks then varying around them."""
        g, o, dx, dy, ds = rng.random(5).tolist()
        gain, offset = _between(g, *self.run_gain), _between(o, *self.run_offset)
        shift = self.run_shift_px
        cx = self.screen_center[0] + _between(dx, -shift, shift) / self.width
        cy = self.screen_center[1] + _between(dy, -shift, shift) / self.height
        size = 1.0 + _between(ds, -self.run_scale_jitter, self.run_scale_jitter)
        return dataclasses.replace(
            self, gain=(self.gain[0] * gain, self.gain[1] * gain),
            offset=(self.offset[0] + offset, self.offset[1] + offset), run_gain=(1.0, 1.0), run_offset=(0.0, 0.0),
            screen_center=(min(max(cx, 0.0), 1.0), min(max(cy, 0.0), 1.0)),
            screen_fraction=min(max(self.screen_fraction * size, 0.05), 0.9), run_shift_px=0.0, run_scale_jitter=0.0)

    @property
    def focal(self) -> tuple[float, float]:
        """(fx, fy) in pixels from the field of view."""
        return _focal(self.width, self.height, self.hfov_deg, self.vfov_deg)

    def film(self, frame: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The camera image of the monitor showing ``frame``: uint8 gray (height, width) for
        ``color="gray"``, uint8 BGR (height, width, 3) for ``color="bgr"``.

        ``frame`` is a uint8 gray (H, W) or BGR (H, W, 3) image of any size; its aspect ratio
        is kept on the screen (times ``pixel_aspect``). Light is added and blurred as light is:
        the panel's levels become luminances (its gamma and black), the picture is reduced to
        its size on the sensor by area (each pixel integrates the light on it), placed, blurred
        and exposed, then encoded by the camera's gamma, and the sensor's noise is added to the
        output levels. A
        read-only frame is taken to stay as it is: its reduced luminance is kept for the next
        film of it.
        """
        if not isinstance(frame, np.ndarray) or frame.dtype != np.uint8:
            raise ValueError("frame must be a uint8 numpy image")
        gray = self.color == "gray"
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
            self.exposure * light * balance * (1.0 + _between(v, -self.max_tint, self.max_tint))
            for balance, v in zip(_WHITE_BALANCE, u[5:8])
        ]
        offset = _between(u[9], *self.offset)
        shift_y, shift_x = int(u[10] * _NOISE_PAD), int(u[11] * _NOISE_PAD)

        draws = (yaw, pitch, roll, scale, sigma, tuple(gains))
        (x0, y0, x1, y1), parts = self._lit_box(frame, gray, draws)
        # the room around the box is the same in every look of these gains: kept encoded
        room = _encoded_room(self.width, self.height, draws[-1], self.camera_gamma, gray)
        bank = _noise_bank(self.width, self.height, self.noise_sigma, len(parts))
        window = (slice(shift_y, shift_y + self.height), slice(shift_x, shift_x + self.width))
        lit = []
        for level, part, plane in zip(room, parts, bank):  # levels + noise, pixel by pixel
            noise, bias = plane[window], offset - _NOISE_BIAS
            out = cv2.addWeighted(level, 1.0, noise, 1.0, bias, dtype=cv2.CV_8U)
            cv2.addWeighted(part, 1.0, noise[y0:y1, x0:x1], 1.0, bias, dst=out[y0:y1, x0:x1], dtype=cv2.CV_8U)
            lit.append(out)
        image = lit[0] if len(lit) == 1 else cv2.merge(lit)
        if self.jpeg_quality is not None:
            _, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality])
            image = cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE if gray else cv2.IMREAD_COLOR)
        return image

    def _lit_box(self, frame: np.ndarray, gray: bool, draws: tuple) -> tuple[tuple[int, int, int, int],
                                                                              tuple[np.ndarray, ...]]:
        """The box (x0, y0, x1, y1) that the bezel and the blur's reach cover in the film, and its
        output levels before the sensor's noise (float32, read-only, one plane per output
        channel) for these draws of pose, distance, blur and exposure; kept for a read-only
        frame, since a camera that holds still under steady light films a cell the same way
        every look but for the noise."""
        key = (id(frame), gray, self, draws) if not frame.flags.writeable else None
        kept = _LEVELS.get(key) if key is not None else None
        if kept is not None:
            return kept
        yaw, pitch, roll, scale, sigma, gains = draws
        fw, fh = self._nominal_size(frame)
        screen = _screen_luminance(frame, gray, self.display_gamma, self.panel_black, fw, fh)
        pose = self._pose_homography(yaw, pitch, roll)
        quad, bezel = self._outlines(fw, fh, scale, pose)

        # Only the bezel's box (and the blur's reach) is rendered in light; the room around it
        # is smooth.
        one_channel = screen.ndim == 2
        room = _room_luminance(self.width, self.height, one_channel)
        size = round(6 * sigma + 1) | 1 if sigma > _MIN_BLUR else 1
        x0, y0, x1, y1 = _box(bezel, size // 2 + 2, room)
        patch = room[y0:y1, x0:x1].copy()
        to_patch = np.array([[1, 0, -x0], [0, 1, -y0], [0, 0, 1]], dtype=np.float64)
        bezel_light = float(_luminance_of_level(_BEZEL_LEVEL))
        rim = _fixed(bezel - (x0, y0))
        cv2.fillConvexPoly(patch, rim, (bezel_light,) * 3, lineType=cv2.LINE_AA, shift=_SHIFT)
        _warp_into(patch, screen, to_patch @ pose @ self._placement(fw, fh, scale), quad - (x0, y0), rim,
                   bezel_light)
        if sigma > _MIN_BLUR:
            kernel = cv2.getGaussianKernel(size, sigma)
            cv2.sepFilter2D(patch, -1, kernel, kernel, dst=patch, borderType=cv2.BORDER_REPLICATE)
        planes = (patch,) * 3 if one_channel else cv2.split(patch)
        encoded = [_encode(plane, gain, self.camera_gamma) for plane, gain in zip(planes, gains)]
        if gray:  # the camera's Y: the luma of its encoded channels (kYuvColorSpace)
            encoded = [sum(w * part for w, part in zip(_LUMA, encoded))]
        for part in encoded:
            part.setflags(write=False)
        lit_box = (x0, y0, x1, y1), tuple(encoded)
        if key is not None:
            _LEVELS.put(key, frame, lit_box, sum(part.nbytes for part in encoded))
        return lit_box

    def _nominal_size(self, frame: np.ndarray) -> tuple[int, int]:
        """The pixels (width, height) the picture covers on the sensor at the nominal distance:
        what the frame is reduced to, by area, before it is placed."""
        if not isinstance(frame, np.ndarray) or frame.ndim < 2:
            raise ValueError("frame must be a uint8 numpy image")
        h = self.screen_fraction * self.height
        aspect = frame.shape[1] / max(frame.shape[0], 1) * self.pixel_aspect
        return max(round(h * aspect), 2), max(round(h), 2)

    # -- geometry ---------------------------------------------------------------------

    def _pose_homography(self, yaw: float, pitch: float, roll: float) -> np.ndarray:
        """Image-to-image map of a pure camera rotation: ``K R K^-1``."""
        k, k_inv = _intrinsics(self.width, self.height, self.hfov_deg, self.vfov_deg)
        r, _ = cv2.Rodrigues(np.radians([pitch, yaw, roll]))
        return k @ r @ k_inv

    def _screen_size(self, fw: int, fh: int, scale: float) -> tuple[float, float]:
        """The picture's size in the image at this look's distance (``fw`` x ``fh``: its
        nominal size, in whole pixels, which the reduced frame has)."""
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
    image: np.ndarray, screen: np.ndarray, h: np.ndarray, quad: np.ndarray, rim: np.ndarray, bezel: float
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
        borderValue=(bezel,) * 3,
    )
    if not inside:
        # the screen grown by its soft edge (1.5 px)
        out = quad - quad.mean(axis=0)
        grown = quad + 1.5 * np.sqrt(2) * out / np.linalg.norm(out, axis=1, keepdims=True)
        mask = np.zeros(roi.shape[:2], np.uint8)
        cv2.fillConvexPoly(mask, _fixed(grown - (x0, y0)), 255, shift=_SHIFT)
        cv2.copyTo(warped, mask, roi)


# -- the picture --------------------------------------------------------------------


class _Kept:
    """What was worked out for a read-only frame, by a key naming the frame by its id, up to a
    budget of bytes (the oldest dropped first). An entry holds its frame, so that the id is not
    reused meanwhile."""

    def __init__(self, budget: int) -> None:
        self.budget = budget
        self._entries: dict[tuple, tuple[np.ndarray, Any, int]] = {}
        self._bytes = 0
        self._lock = threading.Lock()

    def get(self, key: tuple) -> Any:
        kept = self._entries.get(key)
        return None if kept is None else kept[1]

    def put(self, key: tuple, frame: np.ndarray, value: Any, nbytes: int) -> None:
        with self._lock:
            if key in self._entries or nbytes > self.budget:
                return
            while self._bytes + nbytes > self.budget:
                _, _, dropped = self._entries.pop(next(iter(self._entries)))
                self._bytes -= dropped
            self._entries[key] = (frame, value, nbytes)
            self._bytes += nbytes


_SCREENS = _Kept(_SCREENS_BYTES)
_LEVELS = _Kept(_LEVELS_BYTES)


def _screen_luminance(frame: np.ndarray, gray: bool, gamma: float, black: float, width: int,
                      height: int) -> np.ndarray:
    """The frame as the panel emits it, in luminance relative to the panel's white, reduced by
    area to ``width`` x ``height`` (the pixels it covers on the sensor): float32, gray (H, W)
    for a gray frame or a gray film, else BGR; kept for a read-only frame."""
    if not isinstance(frame, np.ndarray) or frame.dtype != np.uint8:
        raise ValueError("frame must be a uint8 numpy image")
    key = (id(frame), gray, gamma, black, width, height)
    kept = _SCREENS.get(key)
    if kept is not None:
        return kept
    image = frame[:, :, 0] if frame.ndim == 3 and frame.shape[2] == 1 else frame
    if not (image.ndim == 2 or (image.ndim == 3 and image.shape[2] == 3)):
        raise ValueError(f"frame must be gray (H, W) or BGR (H, W, 3), got shape {frame.shape}")
    if min(image.shape[:2]) < 2:
        raise ValueError(f"frame is too small to show: {image.shape[1]}x{image.shape[0]}")
    if gray and image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    light = cv2.LUT(image, _panel_table(gamma, black))
    screen = cv2.resize(light, (width, height), interpolation=cv2.INTER_AREA)
    screen.setflags(write=False)
    if not frame.flags.writeable:
        _SCREENS.put(key, frame, screen, screen.nbytes)
    return screen


@functools.lru_cache(maxsize=16)
def _panel_table(gamma: float, black: float) -> np.ndarray:
    """Each panel level's luminance (float32, 256 entries), relative to the panel's white."""
    table = (black + (1.0 - black) * (np.arange(256) / 255.0) ** gamma).astype(np.float32)
    table.setflags(write=False)
    return table


def _luminance_of_level(level: float | np.ndarray) -> np.ndarray:
    """The luminance that the study's exposure and a gamma of 2.2 film as ``level``: how the
    room's fixed light is stated."""
    return (np.asarray(level, dtype=np.float64) / 255.0) ** 2.2 / _ROOM_EXPOSURE


def _encode(light: np.ndarray, gain: float, gamma: float) -> np.ndarray:
    """Output levels (float32, 0-255) of ``light`` exposed by ``gain``, encoded by ``gamma``."""
    lit = cv2.multiply(light, gain)
    np.clip(lit, 0.0, 1.0, out=lit)
    cv2.pow(lit, 1.0 / gamma, dst=lit)
    return cv2.multiply(lit, 255.0, dst=lit)


@functools.lru_cache(maxsize=8)
def _room_luminance(width: int, height: int, gray: bool) -> np.ndarray:
    """A dim, smoothly lit room wall (brighter towards the top left), in luminance; read-only."""
    y, x = np.mgrid[0:height, 0:width].astype(np.float32)
    level = 92 - 28 * (y / height) - 14 * (x / width)
    vignette = 1 - 0.25 * (((x - width / 2) / width) ** 2 + ((y - height / 2) / height) ** 2)
    room = _luminance_of_level(np.clip(level * vignette, 0, 255)).astype(np.float32)
    if not gray:
        room = cv2.cvtColor(room, cv2.COLOR_GRAY2BGR)
    room.setflags(write=False)
    return room


@functools.lru_cache(maxsize=8)
def _encoded_room(width: int, height: int, gains: tuple[float, ...], gamma: float,
                  gray: bool) -> tuple[np.ndarray, ...]:
    """The room's output levels (float32, B, G, R or their luma) under one exposure of its
    three channels: the same in every look of it."""
    room = _room_luminance(width, height, True)
    planes = [_encode(room, gain, gamma) for gain in gains]
    if gray:
        planes = [sum(w * plane for w, plane in zip(_LUMA, planes))]
    for plane in planes:
        plane.setflags(write=False)
    return tuple(planes)


@functools.lru_cache(maxsize=8)
def _noise_bank(width: int, height: int, sigma: float, channels: int) -> np.ndarray:
    """Gaussian sensor noise a little larger than the image, one plane per channel, as
    uint8 levels around ``_NOISE_BIAS`` (all ``_NOISE_BIAS`` for no noise), held as float32:
    ``addWeighted`` adds it to the float32 levels in their type, where a uint8 bank would be
    converted on every film (the same sums, in half the time: docs/performance.md).

    Drawing fresh normal noise for every value of every film would cost more than the rest
    of the film; a randomly shifted window of one fixed bank gives a different noise image
    per film for no extra pass.
    The bank is a constant of the model (the sensor's noise texture, like the room's
    picture), not a draw of any run: a film's randomness, its window's offset included,
    is all in the ``rng`` handed to :meth:`CameraModel.film`.
    """
    rng = np.random.default_rng(_NOISE_BANK_SEED)
    shape = (channels, height + _NOISE_PAD, width + _NOISE_PAD)
    bank = np.clip(np.round(rng.normal(_NOISE_BIAS, sigma, shape)), 0, 255).astype(np.uint8).astype(np.float32)
    bank.setflags(write=False)
    return bank
