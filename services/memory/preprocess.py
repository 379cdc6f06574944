"""Camera image -> 32x32 bipolar vector (DESIGN: region of interest -> grayscale ->
resize to 32x32 -> threshold -> bipolar, dark = +1, light = -1).

The region of interest is found, not assumed: the displayed pattern is the bright
screen in the camera image. :func:`find_screen` joins the bright pieces of the screen
(its white is cut up by the icon and by noise grains), fits a quadrilateral to their
hull, then places each edge to a fraction of a pixel from gray-level profiles across
it; :func:`to_bipolar` warps that quadrilateral back to a square before reducing it.
A pattern image given directly (no camera, no bezel) is bright to all four edges and
is taken whole, so it reduces exactly as a stored pattern does.

Cost (``bench/bench_preprocess.py``; its figures in docs/performance.md): the search runs
on a half-size copy with one brightness cut for nearly every image, and the edge profiles
are one compiled (numba) kernel rather than dozens of numpy calls (``kernels.edge_lines``;
its first call in a process loads it, longer when it is not yet in numba's cache). A BGR
image costs more than a gray one: its conversion to gray.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import replace
from typing import TYPE_CHECKING, Annotated, Literal

import cv2
import numpy as np
from pydantic import Field, Strict, field_validator

from domain.errors import Invalid
from domain.params import Must, params

from .kernels import edge_lines

if TYPE_CHECKING:
    from services.common.scene import Scene

Point = tuple[float, float]

# Screen detection: bright pieces within this fraction of the screen's size of each
# other belong to one screen (salt-and-pepper grains and the icon itself cut its white
# into pieces); the screen must cover this share of the frame and be at least this
# share white; its hull is simplified at this tolerance (a fraction of its perimeter)
# before fitting 4 corners: fine enough that a corner cut off by a dark grain stays a
# short edge of its own, which :func:`_to_quad` extends back into the corner.
_JOIN = 0.08
_MIN_AREA = 0.02
_MIN_WHITE = 0.2
_APPROX_EPS = 0.003
# The located screen is warped to a square this many times the output size, then
# area-averaged down, so each output bit averages 4x4 samples rather than one.
_OVERSAMPLE = 4
# A reduced image spanning fewer gray levels than this is one flat tone.
_FLAT = 24
_DARK, _LIGHT = np.int8(1), np.int8(-1)
# The final reduction to size x size.
_RESIZE = {"area": cv2.INTER_AREA, "linear": cv2.INTER_LINEAR}
# Unit steps away from the screen at each corner (tl, tr, br, bl).
_OUTWARD = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=np.float32)
# Sub-pixel edges: profiles per edge, how far each reaches either side of the edge
# guess (pixels), and the least dark-to-bright step (gray levels) that counts.
_PROFILES = 24
_REACH = 6.0
_MIN_STEP = 40.0
_ALONG = np.linspace(0.15, 0.85, _PROFILES)  # where the profiles cross each edge (0..1)
_STEPS = np.arange(_REACH, -_REACH - 0.25, -0.5)  # samples along a profile, outside to inside
# Images at least this many pixels on their short side are searched at half size;
# half-size boundary pixels reach half a half-size pixel further out than full-size ones.
_HALVE_FROM = 400
_HALF_TO_FULL = 0.5 + 0.5 * _OUTWARD


#: a pixel coordinate or count: an integer, not a float or a boolean
_Pixels = Annotated[int, Strict()]


@params
class Preprocessing:
    """How a camera image becomes a bipolar vector.

    size: side of the square grid (N = size * size).
    threshold: fixed gray level (0..255; above it is light), or None for Otsu's.
    region: (x, y, w, h) in pixels, used when no screen is located.
    locate: look for the bright screen first.
    margin: fraction of the side trimmed on each edge inside a located screen (also
        when the located screen is the whole image), not inside ``region``.
    crop: (row0, row1, col0, col1): take ``image[row0:row1, col0:col1]`` as it is, no
        search (the study's robot: rows 232:452, columns 238:464 of its 640x480 camera),
        given in a 640x480 image and scaled to the image's size; None: the screen found as above.
    resize: the reduction to size x size: ``area`` (area-averaged) or ``linear``
        (cv2.INTER_LINEAR, what the study's ``cv2.resize`` did by default: each output
        pixel interpolated between its nearest samples, grains kept; a found screen is
        then warped straight to the grid rather than oversampled and averaged).
    """

    size: _Pixels = Field(32, ge=2, le=256)
    threshold: Annotated[_Pixels | None, Must("None (Otsu) or an integer {low}..{high}")] = Field(None, ge=0, le=255)
    region: Annotated[tuple[_Pixels, _Pixels, _Pixels, _Pixels] | None, Must("four integers (x, y, w, h)")] = None
    locate: bool = True
    margin: Annotated[float, Must("a fraction in {interval}")] = Field(0.0, ge=0.0, lt=0.5)
    crop: Annotated[tuple[_Pixels, _Pixels, _Pixels, _Pixels] | None,
                    Must("four integers (row0, row1, col0, col1)")] = None
    resize: Literal["area", "linear"] = "area"

    @field_validator("region")
    @classmethod
    def _region(cls, region: tuple[int, int, int, int] | None) -> tuple[int, int, int, int] | None:
        if region is not None and (region[0] < 0 or region[1] < 0 or region[2] < 1 or region[3] < 1):
            raise ValueError(f"region needs x, y >= 0 and w, h >= 1, got {region!r}")
        return region

    @field_validator("crop")
    @classmethod
    def _crop(cls, crop: tuple[int, int, int, int] | None) -> tuple[int, int, int, int] | None:
        if crop is not None and not (0 <= crop[0] < crop[1] and 0 <= crop[2] < crop[3]):
            raise ValueError(f"crop needs 0 <= row0 < row1 and 0 <= col0 < col1, got {crop!r}")
        return crop

    @property
    def n(self) -> int:
        return self.size * self.size


def _gray(image: np.ndarray) -> np.ndarray:
    """The image as one C-contiguous uint8 gray channel (what the compiled kernels take)."""
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8 or image.size == 0:
        raise Invalid("image must be a non-empty uint8 array (gray or BGR)")
    if image.ndim == 2:
        return np.ascontiguousarray(image)
    if image.ndim == 3 and image.shape[2] == 1:
        return np.ascontiguousarray(image[:, :, 0])
    if image.ndim == 3 and image.shape[2] == 3:
        return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    if image.ndim == 3 and image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_BGRA2GRAY)
    raise Invalid(f"image must be gray (H, W) or BGR (H, W, 3), got shape {image.shape}")


def _from_top_left(quad: list[Point]) -> np.ndarray:
    """The corners as (4, 2) float32, starting with the one nearest the top-left.

    They come clockwise on screen already: OpenCV's hulls turn counter-clockwise with y
    up, which is clockwise with y down, and the simplification keeps their order.
    """
    start = min(range(4), key=lambda i: quad[i][0] + quad[i][1])
    return np.array(quad[start:] + quad[:start], dtype=np.float32)


def _masks(gray: np.ndarray) -> Iterator[np.ndarray]:
    """Bright masks at the candidate brightness cuts: Otsu's, then up to two higher ones
    (between the darkest and brightest percent) for a screen on a light surround that
    Otsu's cut lets in.

    Otsu's cut is taken from a half-size copy (its histogram is most of its cost, and a
    screen and its surround are far apart in gray). The higher cuts (and the full
    histogram they need) are made only when asked for: Otsu's cut finds nearly every
    screen. A cut that would pick out exactly the same pixels as an earlier one is
    skipped (a two-tone image needs only one).
    """
    h, w = gray.shape
    small = cv2.resize(gray, (max(w // 2, 1), max(h // 2, 1)), interpolation=cv2.INTER_AREA)
    otsu, _ = cv2.threshold(small, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
    yield cv2.threshold(gray, otsu, 255, cv2.THRESH_BINARY)[1]
    cdf = np.cumsum(cv2.calcHist([gray], [0], None, [256], [0, 256]).ravel())
    lo = float(np.searchsorted(cdf, 0.01 * cdf[-1]))
    hi = float(np.searchsorted(cdf, 0.99 * cdf[-1]))
    seen = {cdf[int(otsu)]}  # pixels <= level: the same count means the same mask
    for level in (lo + 0.6 * (hi - lo), lo + 0.8 * (hi - lo)):
        below = cdf[int(level)]
        if level >= otsu and below not in seen:
            seen.add(below)
            yield cv2.threshold(gray, level, 255, cv2.THRESH_BINARY)[1]


def _join_pieces(boxes: list[tuple[int, int, int, int]]) -> tuple[list[int], list[int]]:
    """Indices of the bright pieces (boxes x0, y0, x1, y1) that make up one screen, grown
    from the largest, and their joint box. Plain Python: a dozen boxes cost numpy more in
    calls than in work."""
    if len(boxes) == 1:
        return [0], list(boxes[0])
    areas = [(bx1 - bx0) * (by1 - by0) for bx0, by0, bx1, by1 in boxes]
    x0, y0, x1, y1 = boxes[areas.index(max(areas))]
    members = [False] * len(boxes)
    while True:
        tol = _JOIN * max(x1 - x0, y1 - y0)
        near = [bx0 <= x1 + tol and bx1 >= x0 - tol and by0 <= y1 + tol and by1 >= y0 - tol
                for bx0, by0, bx1, by1 in boxes]
        if near == members:
            return [i for i, member in enumerate(members) if member], [x0, y0, x1, y1]
        members = near
        joined = [box for box, member in zip(boxes, members) if member]
        x0, y0 = min(box[0] for box in joined), min(box[1] for box in joined)
        x1, y1 = max(box[2] for box in joined), max(box[3] for box in joined)


def _intersect(p1: Point, p2: Point, p3: Point, p4: Point) -> Point | None:
    """Where line p1-p2 meets line p3-p4, or None when they are (nearly) parallel or
    either is a point.

    Plain floats: for single points numpy's call overhead dominates.
    """
    d1x, d1y = p2[0] - p1[0], p2[1] - p1[1]
    d2x, d2y = p4[0] - p3[0], p4[1] - p3[1]
    det = d1x * d2y - d1y * d2x
    if abs(det) <= 1e-6 * math.hypot(d1x, d1y) * math.hypot(d2x, d2y):
        return None
    t = ((p3[0] - p1[0]) * d2y - (p3[1] - p1[1]) * d2x) / det
    return p1[0] + t * d1x, p1[1] + t * d1y


def _to_quad(poly: np.ndarray) -> list[Point] | None:
    """Reduce a convex polygon to 4 corners by extending the sides around its shortest edges.

    A screen corner cut off by a dark grain leaves a short edge; meeting the two
    neighbouring sides restores the corner where the screen's edges really meet.
    """
    poly = [tuple(p) for p in poly.tolist()]
    while len(poly) > 4:
        k = len(poly)
        i = min(range(k), key=lambda j: math.dist(poly[j], poly[(j + 1) % k]))
        corner = _intersect(poly[i - 1], poly[i], poly[(i + 1) % k], poly[(i + 2) % k])
        if corner is None:
            return None
        poly[i] = corner
        del poly[(i + 1) % k]
    return poly if len(poly) == 4 else None


def _locate(gray: np.ndarray) -> np.ndarray | None:
    """Screen corners (4, 2) float32 in tl, tr, br, bl order, to about a pixel, or None.

    Tries each brightness cut in turn. Bright pieces reaching all four edges of the
    frame mean the frame *is* the screen (a pattern image given directly), which is
    the answer only if no cut isolates a screen inside the frame.
    """
    h, w = gray.shape
    spans_frame = False
    for mask in _masks(gray):
        # the hull and the areas need only the outline's turning points
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        if not contours:
            continue
        boxes = [(x, y, x + bw, y + bh) for x, y, bw, bh in map(cv2.boundingRect, contours)]  # x1, y1 exclusive
        members, (x0, y0, x1, y1) = _join_pieces(boxes)
        if x0 <= 1 and y0 <= 1 and x1 >= w - 1 and y1 >= h - 1:
            spans_frame = True
            continue
        pieces = [contours[i] for i in members]
        hull = cv2.convexHull(pieces[0] if len(pieces) == 1 else np.concatenate(pieces))
        hull_area = cv2.contourArea(hull)
        white = sum(cv2.contourArea(c) for c in pieces)
        if hull_area < _MIN_AREA * h * w or white < _MIN_WHITE * hull_area:
            continue
        poly = cv2.approxPolyDP(hull, _APPROX_EPS * cv2.arcLength(hull, True), True)
        corners = _to_quad(poly.reshape(-1, 2))
        if corners is None:
            continue
        quad = _from_top_left(corners)
        if not cv2.isContourConvex(quad) or cv2.contourArea(quad) > 1.2 * hull_area:
            continue
        return quad
    return _frame(h, w) if spans_frame else None


def _frame(h: int, w: int) -> np.ndarray:
    return np.array([[0, 0], [w - 1, 0], [w - 1, h - 1], [0, h - 1]], dtype=np.float32)


def _find_quad(gray: np.ndarray) -> np.ndarray | None:
    """:func:`_locate` (on a half-size copy when the image is large: 4x less work), then
    the edges placed to a fraction of a full-size pixel by :func:`_subpixel`."""
    h, w = gray.shape
    if min(h, w) < _HALVE_FROM:
        quad = _locate(gray)
        if quad is None or _is_frame(quad, (h, w)):
            return quad
    else:
        quad = _locate(cv2.resize(gray, (w // 2, h // 2), interpolation=cv2.INTER_AREA))
        if quad is None:
            return None
        if _is_frame(quad, (h // 2, w // 2)):
            return _frame(h, w)
        quad = quad * 2.0 + _HALF_TO_FULL
    return _subpixel(gray, quad)


def _subpixel(gray: np.ndarray, quad: np.ndarray) -> np.ndarray:
    """The corners where the edges :func:`~services.memory.kernels.edge_lines` places
    meet, found twice: the second pass's profiles are centred on the first pass's edges,
    so a blurred edge's surround and screen levels are read clear of its ramp. A pass
    that would move a corner further than the profiles reach (a misfit) keeps its
    corners."""
    for _ in range(2):
        lines = edge_lines(gray, quad, _ALONG, _STEPS, _MIN_STEP).tolist()
        corners = [_intersect(*lines[k - 1], *lines[k]) for k in range(4)]
        if None in corners:
            return quad
        # the fitted lines are the edges themselves: step back to boundary-pixel centres
        refined = np.array(corners, dtype=np.float32) - 0.5 * _OUTWARD
        if np.abs(refined - quad).max() > _REACH:
            return quad
        quad = refined
    return quad


def find_screen(image: np.ndarray) -> np.ndarray | None:
    """Corners (tl, tr, br, bl) of the bright screen showing the pattern, float32 (4, 2), or None.

    Corners are the outermost pixel centres of the screen (half a pixel inside its edges);
    an image that is all screen (a pattern given directly) gives its own corner pixels.
    """
    return _find_quad(_gray(image))


def _is_frame(quad: np.ndarray, shape: tuple[int, int]) -> bool:
    h, w = shape
    return quad.tolist() == [[0, 0], [w - 1, 0], [w - 1, h - 1], [0, h - 1]]


def _crop_margin(gray: np.ndarray, margin: float) -> np.ndarray:
    if margin == 0.0:
        return gray
    h, w = gray.shape
    dy, dx = round(margin * h), round(margin * w)
    return gray[dy : h - dy, dx : w - dx]


def _warp_screen(gray: np.ndarray, quad: np.ndarray, side: int, margin: float) -> np.ndarray:
    """The screen quad warped to a side x side square, the margin already trimmed.

    Corners are boundary-pixel centres; the screen's edges lie half a pixel outside,
    and the trimmed square's edges map to the output's outer pixel edges.
    """
    full = side / (1.0 - 2.0 * margin)
    offset = -margin * full - 0.5
    far = offset + full
    dst = np.array([[offset, offset], [far, offset], [far, far], [offset, far]], dtype=np.float32)
    matrix = cv2.getPerspectiveTransform(quad + 0.5 * _OUTWARD, dst)
    return cv2.warpPerspective(
        gray, matrix, (side, side), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
    )


def _region(gray: np.ndarray, region: tuple[int, int, int, int]) -> np.ndarray:
    x, y, w, h = region
    H, W = gray.shape
    roi = gray[y : min(y + h, H), x : min(x + w, W)]
    if roi.size == 0:
        raise Invalid(f"region {region} lies outside the {W}x{H} image")
    return roi


#: the image size a fixed crop's rows and columns are given in (the study's 640x480 camera)
CROP_FRAME = (640, 480)


def _crop(gray: np.ndarray, crop: tuple[int, int, int, int]) -> np.ndarray:
    """The fixed crop, given in a 640x480 image and scaled to another size (Nao's 320x240:
    the same part of the view at half the pixels)."""
    r0, r1, c0, c1 = crop
    H, W = gray.shape
    if (W, H) != CROP_FRAME:
        sx, sy = W / CROP_FRAME[0], H / CROP_FRAME[1]
        r0, r1, c0, c1 = round(r0 * sy), round(r1 * sy), round(c0 * sx), round(c1 * sx)
    if r1 > H or c1 > W or r1 <= r0 or c1 <= c0:
        raise Invalid(f"crop rows {r0}:{r1}, columns {c0}:{c1} do not fit in the {W}x{H} image")
    return gray[r0:r1, c0:c1]


def to_bipolar(image: np.ndarray, prep: Preprocessing = Preprocessing()) -> np.ndarray:
    """Bipolar int8 vector (size * size,) of the pattern in ``image``: dark = +1, light = -1."""
    gray = _gray(image)
    quad = _find_quad(gray) if prep.locate and prep.crop is None else None
    if prep.crop is not None:
        roi = _crop(gray, prep.crop)
    elif quad is not None and not _is_frame(quad, gray.shape):
        if prep.resize == "linear":  # sampled straight at the grid, as a linear resize does
            roi = _warp_screen(gray, quad, prep.size, prep.margin)
        else:
            roi = _warp_screen(gray, quad, prep.size * _OVERSAMPLE, prep.margin)
            # halved twice: cheaper than one 4x area step (and equal to a gray level)
            roi = cv2.resize(roi, (2 * prep.size, 2 * prep.size), interpolation=cv2.INTER_AREA)
    elif quad is not None:
        roi = _crop_margin(gray, prep.margin)
    elif prep.region is not None:
        roi = _region(gray, prep.region)
    else:
        roi = gray
    small = cv2.resize(roi, (prep.size, prep.size), interpolation=_RESIZE[prep.resize])
    darkest, lightest, _, _ = cv2.minMaxLoc(small)
    if prep.threshold is not None:
        level = prep.threshold
    elif lightest - darkest < _FLAT:
        level = 127  # nothing to separate: Otsu would split the noise; judge by mid-gray
    else:
        level, _ = cv2.threshold(small, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
    return np.where(small.ravel() > level, _LIGHT, _DARK)


def pattern_vectors(
    scene: Scene, prep: Preprocessing = Preprocessing()
) -> tuple[list[str], np.ndarray]:
    """The scene's stored patterns: names (memory order) and their int8 (P, N) bipolar vectors.

    A stored pattern is an image of the pattern itself, not a camera frame: a fixed crop
    (camera coordinates) is not applied to it; the rest of ``prep`` is.
    """
    names = scene.pattern_names
    prep = replace(prep, crop=None)
    return names, np.stack([to_bipolar(scene.memory[name], prep) for name in names])
