"""Camera image -> 32x32 bipolar vector (DESIGN: region of interest -> grayscale ->
resize to 32x32 -> threshold -> bipolar, dark = +1, light = -1).

The region of interest is found, not assumed: the displayed pattern is the bright
screen in the camera image. :func:`find_screen` joins the bright pieces of the screen
(its white is cut up by the icon and by noise grains), fits a quadrilateral to their
outline, then places each edge to a fraction of a pixel from gray-level profiles across
it; :func:`to_bipolar` warps that quadrilateral back to a square before reducing it.
A pattern image given directly (no camera, no bezel) is bright to all four edges and
is taken whole, so it reduces exactly as a stored pattern does.

Cost: about 0.6-1 ms for a 640x480 camera frame (the search runs on a half-size copy).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import cv2
import numpy as np

from services.common.http import Invalid

if TYPE_CHECKING:
    from services.common.scene import Scene

# Screen detection: bright pieces within this fraction of the screen's size of each
# other belong to one screen (salt-and-pepper grains and the icon itself cut its white
# into pieces); the screen must cover this share of the frame and be at least this
# share white; its outline is simplified at this tolerance before fitting 4 corners.
_JOIN = 0.08
_MIN_AREA = 0.02
_MIN_WHITE = 0.2
_APPROX_EPS = 0.01
# The located screen is warped to a square this many times the output size, then
# area-averaged down, so each output bit averages 4x4 samples rather than one.
_OVERSAMPLE = 4
# A reduced image spanning fewer gray levels than this is one flat tone.
_FLAT = 24
# Unit steps away from the screen at each corner (tl, tr, br, bl).
_OUTWARD = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], dtype=np.float32)
# Sub-pixel edges: profiles per edge, how far each reaches either side of the edge
# guess (pixels), and the least dark-to-bright step (gray levels) that counts.
_PROFILES = 24
_REACH = 5.0
_MIN_STEP = 40.0
# Images at least this many pixels on their short side are searched at half size.
_HALVE_FROM = 400


@dataclass(frozen=True)
class Preprocessing:
    """How a camera image becomes a bipolar vector.

    size: side of the square grid (N = size * size).
    threshold: fixed gray level (0..255; above it is light), or None for Otsu's.
    region: (x, y, w, h) in pixels, used when no screen is located.
    locate: look for the bright screen first.
    margin: fraction of the side trimmed on each edge inside a located screen (also
        when the located screen is the whole image), not inside ``region``.
    """

    size: int = 32
    threshold: int | None = None
    region: tuple[int, int, int, int] | None = None
    locate: bool = True
    margin: float = 0.0

    def __post_init__(self) -> None:
        if isinstance(self.region, list):  # e.g. from JSON or settings
            object.__setattr__(self, "region", tuple(self.region))
        if not _is_int(self.size) or not 2 <= self.size <= 256:
            raise Invalid(f"preprocessing size must be an integer in 2..256, got {self.size!r}")
        if self.threshold is not None and not (
            _is_int(self.threshold) and 0 <= self.threshold <= 255
        ):
            raise Invalid(
                f"threshold must be None (Otsu) or an integer 0..255, got {self.threshold!r}"
            )
        if self.region is not None:
            if not isinstance(self.region, tuple) or len(self.region) != 4 or not all(
                _is_int(v) for v in self.region
            ):
                raise Invalid(f"region must be four integers (x, y, w, h), got {self.region!r}")
            x, y, w, h = self.region
            if x < 0 or y < 0 or w < 1 or h < 1:
                raise Invalid(f"region needs x, y >= 0 and w, h >= 1, got {self.region!r}")
        if not isinstance(self.margin, (int, float)) or not 0.0 <= self.margin < 0.5:
            raise Invalid(f"margin must be a fraction in [0, 0.5), got {self.margin!r}")

    @property
    def n(self) -> int:
        return self.size * self.size


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _gray(image: np.ndarray) -> np.ndarray:
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8 or image.size == 0:
        raise Invalid("image must be a non-empty uint8 array (gray or BGR)")
    if image.ndim == 2:
        return image
    if image.ndim == 3 and image.shape[2] == 1:
        return image[:, :, 0]
    if image.ndim == 3 and image.shape[2] == 3:
        return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    if image.ndim == 3 and image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_BGRA2GRAY)
    raise Invalid(f"image must be gray (H, W) or BGR (H, W, 3), got shape {image.shape}")


def _order_corners(pts: np.ndarray) -> np.ndarray:
    """(tl, tr, br, bl): clockwise on screen, starting nearest the top-left."""
    centre = pts.mean(axis=0)
    angles = np.arctan2(pts[:, 1] - centre[1], pts[:, 0] - centre[0])
    pts = pts[np.argsort(angles)]  # y points down, so ascending angle runs clockwise
    start = int(np.argmin(pts.sum(axis=1)))
    return np.roll(pts, -start, axis=0).astype(np.float32)


def _otsu(hist: np.ndarray) -> float:
    """Otsu's threshold from a 256-bin histogram (the level maximising between-class variance)."""
    levels = np.arange(256, dtype=np.float64)
    weight = np.cumsum(hist)
    mass = np.cumsum(hist * levels)
    total, total_mass = weight[-1], mass[-1]
    with np.errstate(divide="ignore", invalid="ignore"):
        between = (total_mass * weight - total * mass) ** 2 / (weight * (total - weight))
    between[~np.isfinite(between)] = -1.0
    return float(np.argmax(between))


def _levels(gray: np.ndarray) -> list[float]:
    """Candidate brightness cuts: Otsu's, then up to two higher ones (between the darkest
    and brightest percent) for a screen on a light surround that Otsu's cut lets in.

    Cuts that would pick out exactly the same pixels as an earlier one are dropped
    (a two-tone image needs only one).
    """
    hist = cv2.calcHist([gray], [0], None, [256], [0, 256]).ravel()
    cdf = np.cumsum(hist)
    total = cdf[-1]
    lo = float(np.searchsorted(cdf, 0.01 * total))
    hi = float(np.searchsorted(cdf, 0.99 * total))
    otsu = _otsu(hist)
    levels, seen = [], set()
    for level in (otsu, lo + 0.6 * (hi - lo), lo + 0.8 * (hi - lo)):
        below = cdf[int(level)]  # pixels <= level: the same count means the same mask
        if level >= otsu and below not in seen:
            seen.add(below)
            levels.append(level)
    return levels


def _join_pieces(boxes: np.ndarray) -> list[int]:
    """Indices of the bright pieces that make up one screen, grown from the largest."""
    areas = (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])
    x0, y0, x1, y1 = boxes[int(np.argmax(areas))]
    members = np.zeros(len(boxes), dtype=bool)
    while True:
        tol = _JOIN * max(x1 - x0, y1 - y0)
        near = (
            (boxes[:, 0] <= x1 + tol) & (boxes[:, 2] >= x0 - tol)
            & (boxes[:, 1] <= y1 + tol) & (boxes[:, 3] >= y0 - tol)
        )
        if np.array_equal(near, members):
            return np.flatnonzero(members).tolist()
        members = near
        x0, y0 = boxes[members, 0].min(), boxes[members, 1].min()
        x1, y1 = boxes[members, 2].max(), boxes[members, 3].max()


def _intersect(p1: np.ndarray, p2: np.ndarray, p3: np.ndarray, p4: np.ndarray) -> np.ndarray | None:
    """Where line p1-p2 meets line p3-p4, or None when they are (nearly) parallel."""
    d1, d2 = p2 - p1, p4 - p3
    det = d1[0] * d2[1] - d1[1] * d2[0]
    if abs(det) < 1e-6 * (np.hypot(*d1) * np.hypot(*d2)):
        return None
    t = ((p3[0] - p1[0]) * d2[1] - (p3[1] - p1[1]) * d2[0]) / det
    return p1 + t * d1


def _to_quad(poly: np.ndarray) -> np.ndarray | None:
    """Reduce a convex polygon to 4 corners by extending the sides around its shortest edges.

    A screen corner cut off by a dark grain leaves a short edge; meeting the two
    neighbouring sides restores the corner where the screen's edges really meet.
    """
    poly = list(poly.astype(np.float64))
    while len(poly) > 4:
        k = len(poly)
        i = min(range(k), key=lambda j: np.hypot(*(poly[(j + 1) % k] - poly[j])))
        corner = _intersect(poly[i - 1], poly[i], poly[(i + 1) % k], poly[(i + 2) % k])
        if corner is None:
            return None
        poly[i] = corner
        del poly[(i + 1) % k]
    return np.array(poly, dtype=np.float32) if len(poly) == 4 else None


def _refine(quad: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Corners where lines fitted to the screen's four edges meet.

    Each edge is fitted to the outline points along its middle part (the corners may
    be rounded by blur or cut by a dark grain), keeping the outermost ones: dark grains
    only ever bite into the screen, never stick out of it.
    """
    ends = np.roll(quad, -1, axis=0)
    length = np.hypot(*(ends - quad).T)
    if (length < 4).any():
        return quad
    along = (ends - quad) / length[:, None]
    outward = np.stack([along[:, 1], -along[:, 0]], axis=1)  # for clockwise corners
    rel = points[None, :, :] - quad[:, None, :]
    t = np.einsum("kmd,kd->km", rel, along)
    s = np.einsum("kmd,kd->km", rel, outward)
    span = length[:, None]
    near = (t > 0.1 * span) & (t < 0.9 * span) & (np.abs(s) < 0.03 * span)
    lines = []
    for k in range(4):
        on_edge = points[near[k]]
        if len(on_edge) < 8:
            return quad
        for _ in range(2):
            vx, vy, cx, cy = cv2.fitLine(on_edge, cv2.DIST_L2, 0, 0.01, 0.01).ravel()
            # signed distance from the fitted line, > 0 on the outside of the screen
            sign = 1.0 if vy * outward[k, 0] - vx * outward[k, 1] >= 0 else -1.0
            beyond = sign * ((on_edge[:, 0] - cx) * vy - (on_edge[:, 1] - cy) * vx)
            outer = beyond > -1.0
            if outer.all() or outer.sum() < 8:
                break
            on_edge = on_edge[outer]
        lines.append((np.array([cx, cy]), np.array([cx + vx, cy + vy])))
    corners = []
    for k in range(4):
        corner = _intersect(*lines[k - 1], *lines[k])
        if corner is None:
            return quad
        corners.append(corner)
    refined = np.array(corners, dtype=np.float32)
    # a refinement that moves a corner far is a misfit: keep the polygon's corners
    if np.abs(refined - quad).max() > 0.05 * np.hypot(*(quad[2] - quad[0])):
        return quad
    return refined


def _locate(gray: np.ndarray) -> np.ndarray | None:
    """Screen corners (4, 2) float32 in tl, tr, br, bl order, or None.

    Tries each brightness cut in turn. Bright pieces reaching all four edges of the
    frame mean the frame *is* the screen (a pattern image given directly), which is
    the answer only if no cut isolates a screen inside the frame.
    """
    h, w = gray.shape
    spans_frame = False
    for level in _levels(gray):
        _, mask = cv2.threshold(gray, level, 255, cv2.THRESH_BINARY)
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
        if not contours:
            continue
        boxes = np.array([cv2.boundingRect(c) for c in contours])
        boxes[:, 2:] += boxes[:, :2]  # x0, y0, x1, y1 (exclusive)
        members = _join_pieces(boxes)
        x0, y0 = boxes[members, :2].min(axis=0)
        x1, y1 = boxes[members, 2:].max(axis=0)
        if x0 <= 1 and y0 <= 1 and x1 >= w - 1 and y1 >= h - 1:
            spans_frame = True
            continue
        points = np.concatenate([contours[i] for i in members])
        hull = cv2.convexHull(points)
        hull_area = cv2.contourArea(hull)
        white = sum(cv2.contourArea(contours[i]) for i in members)
        if hull_area < _MIN_AREA * h * w or white < _MIN_WHITE * hull_area:
            continue
        poly = cv2.approxPolyDP(hull, _APPROX_EPS * cv2.arcLength(hull, True), True)
        quad = _to_quad(poly.reshape(-1, 2))
        if quad is None or not cv2.isContourConvex(quad) or cv2.contourArea(quad) > 1.2 * hull_area:
            continue
        quad = _order_corners(quad)
        return _refine(quad, points.reshape(-1, 2).astype(np.float32))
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
        # half-size boundary pixels reach half a half-size pixel further out than full-size ones
        quad = quad * 2.0 + 0.5 + 0.5 * _OUTWARD
    return _subpixel(gray, quad)


def _subpixel(gray: np.ndarray, quad: np.ndarray) -> np.ndarray:
    """The corners, with each edge re-fitted where the gray level crosses half-way from
    the surround to the screen along short profiles across it.

    Profiles that do not cross from dark outside to bright inside (a dark grain at the
    screen's edge, a reflection) are left out; an edge with too few good profiles keeps
    its corners.
    """
    ends = np.roll(quad, -1, axis=0)
    along = ends - quad
    length = np.hypot(*along.T)
    outward = np.stack([along[:, 1], -along[:, 0]], axis=1) / length[:, None]
    t = np.linspace(0.15, 0.85, _PROFILES)
    steps = np.arange(_REACH, -_REACH - 0.25, -0.5)  # from outside to inside
    starts = quad[:, None, :] + t[None, :, None] * along[:, None, :]  # (4, P, 2)
    samples = starts[:, :, None, :] + steps[None, None, :, None] * outward[:, None, None, :]
    flat = samples.reshape(-1, len(steps), 2).astype(np.float32)
    values = cv2.remap(
        gray, flat[..., 0], flat[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
    ).astype(np.float32)
    outside, inside = values[:, :3].mean(axis=1), values[:, -3:].mean(axis=1)
    middle = (outside + inside) / 2
    above = values >= middle[:, None]
    j = np.argmax(above, axis=1)
    good = (inside - outside > _MIN_STEP) & (j > 0)
    j = np.maximum(j, 1)
    rows = np.arange(len(values))
    v0, v1 = values[rows, j - 1], values[rows, j]
    frac = (middle - v0) / np.maximum(v1 - v0, 1e-3)
    crossing = steps[j - 1] - 0.5 * frac  # signed distance outward from the edge guess
    points = starts.reshape(-1, 2) + crossing[:, None] * np.repeat(outward, _PROFILES, axis=0)
    lines = []
    for k in range(4):
        side = slice(k * _PROFILES, (k + 1) * _PROFILES)
        edge = points[side][good[side]].astype(np.float32)
        if len(edge) < _PROFILES // 2:
            return quad
        vx, vy, cx, cy = cv2.fitLine(edge, cv2.DIST_HUBER, 0, 0.01, 0.01).ravel()
        lines.append((np.array([cx, cy]), np.array([cx + vx, cy + vy])))
    corners = [_intersect(*lines[k - 1], *lines[k]) for k in range(4)]
    if any(c is None for c in corners):
        return quad
    # the fitted lines are the edges themselves: step back to boundary-pixel centres
    refined = np.array(corners, dtype=np.float32) - 0.5 * _OUTWARD
    if np.abs(refined - quad).max() > _REACH:
        return quad
    return refined


def find_screen(image: np.ndarray) -> np.ndarray | None:
    """Corners (tl, tr, br, bl) of the bright screen showing the pattern, float32 (4, 2), or None.

    Corners are the outermost pixel centres of the screen (half a pixel inside its edges);
    an image that is all screen (a pattern given directly) gives its own corner pixels.
    """
    return _find_quad(_gray(image))


def _is_frame(quad: np.ndarray, shape: tuple[int, int]) -> bool:
    return bool(np.array_equal(quad, _frame(*shape)))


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


def to_bipolar(image: np.ndarray, prep: Preprocessing = Preprocessing()) -> np.ndarray:
    """Bipolar int8 vector (size * size,) of the pattern in ``image``: dark = +1, light = -1."""
    gray = _gray(image)
    quad = _find_quad(gray) if prep.locate else None
    if quad is not None and not _is_frame(quad, gray.shape):
        roi = _warp_screen(gray, quad, prep.size * _OVERSAMPLE, prep.margin)
    elif quad is not None:
        roi = _crop_margin(gray, prep.margin)
    elif prep.region is not None:
        roi = _region(gray, prep.region)
    else:
        roi = gray
    small = cv2.resize(roi, (prep.size, prep.size), interpolation=cv2.INTER_AREA)
    if prep.threshold is not None:
        level = prep.threshold
    elif int(small.max()) - int(small.min()) < _FLAT:
        level = 127  # nothing to separate: Otsu would split the noise; judge by mid-gray
    else:
        level, _ = cv2.threshold(small, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
    return np.where(small.ravel() > level, -1, 1).astype(np.int8)


def pattern_vectors(
    scene: Scene, prep: Preprocessing = Preprocessing()
) -> tuple[list[str], np.ndarray]:
    """The scene's stored patterns: names (memory order) and their int8 (P, N) bipolar vectors."""
    names = scene.pattern_names
    return names, np.stack([to_bipolar(scene.memory[name], prep) for name in names])
