"""The visual scene: stored patterns, the 4x5 grid of cells, scene folders.

A :class:`Scene` holds the stored patterns (``memory``: name -> uint8 gray image, in a
fixed order) and one gray image per grid cell. Each cell says what it shows: a clean
copy of a stored pattern (``stored``), or a version of one made ``noisy`` (salt and
pepper, optionally on a gray background; an optional ``level`` says ``light`` or
``heavy``) or ``occluded`` (white boxes painted over it); ``params`` record how the
variant was made.

The built-in scene (:func:`default_scene`) is drawn here from geometry and seeded noise
alone, so it is the same on every machine, and it is laid out as the study's scene was:
each icon as a clean copy, under light pixel noise on white, under heavy pixel noise, and
under small white boxes, each kind in the cells where the study had it. It is drawn to
have the study's structure where the energy comes from (measured on the study's images,
docs/calibration.md; none of them is shipped or read here):

- Its memory: under the study's order-2 memory only one icon is a fixed point (the wheel,
  bold and nearly orthogonal to the rest, as the study's globe is); the other four overlap
  one another as the study's cart, person, web and wifi sign do (each one's overlaps with
  the others sum to 1330-1570 of N = 1024, above the N - P at which the units where it
  alone is ink pull it off itself), so a clean copy costs recall work, a few hundred fed
  directly, as the study's do, and keeps doing so under a slight zoom (a margin of 0-3%).
  Each is still a fixed point of the order-3 memory.
- Its strokes: the spiral's are the study's web's, 17 pixels of 512 (one 32x32 bit).
- Its noise and boxes: at the study's densities (see ``LIGHT_NOISE``).

Scene folders (DESIGN):

    DIR/memory/<name>.png    the stored patterns; memory order = names sorted
    DIR/cells/<id>.png       one image per cell, ids 0..rows*cols-1
    DIR/layout.json          {"rows": 4, "cols": 5, "cells": [{"id": 0, "kind": "stored",
                              "pattern": "house"}, {"id": 2, "kind": "noisy",
                              "pattern": "moon", "level": "heavy", "noise": 0.5,
                              "channels": 3, "grain": 1, "seed": 2023}, ...]}

A cell's params are written as extra keys beside ``id``, ``kind`` and ``pattern`` (not
nested), and every key other than those three is read back as a param.
"""

from __future__ import annotations

import functools
import hashlib
import json
import operator
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from domain.errors import Invalid, NotFound
from domain.imaging import ImageError, decode_image, encode_png

KINDS = ("stored", "noisy", "occluded")
#: What a noisy cell's optional ``level`` may say (folders without it load as well).
NOISE_LEVELS = ("light", "heavy")

#: Side of the built-in pattern images.
PATTERN_SIDE = 512
#: Noise grain (pixels) when a layout gives none: single pixels, as in the study's scene.
DEFAULT_GRAIN = 1

# Caps for images read from scene folders: far above any sensible pattern, far below
# what would exhaust memory across a few dozen cells.
SCENE_MAX_SIDE = 4096
SCENE_MAX_PIXELS = 4096 * 4096
_MAX_FILE_BYTES = 64 * 1024 * 1024
_MAX_LAYOUT_BYTES = 1024 * 1024

_RESERVED_KEYS = ("id", "kind", "pattern")
_NAME_RE = re.compile(r"^[A-Za-z0-9_-]+(\.[A-Za-z0-9_-]+)*$")
_MAX_NAME = 64


class SceneError(Invalid):
    """A scene (or scene folder) that is inconsistent or cannot be read."""


@dataclass(frozen=True)
class Cell:
    id: int
    kind: str
    pattern: str
    params: dict = field(default_factory=dict)


def valid_pattern_name(name: object) -> bool:
    """A plain file stem: letters, digits, ``_``, ``-``, inner dots; no path parts."""
    return isinstance(name, str) and len(name) <= _MAX_NAME and bool(_NAME_RE.match(name))


@dataclass
class Scene:
    """A grid of cells over a set of stored patterns; checked on construction."""

    rows: int
    cols: int
    cells: list[Cell]
    memory: dict[str, np.ndarray]
    images: list[np.ndarray]

    def __post_init__(self) -> None:
        for what, value in (("rows", self.rows), ("cols", self.cols)):
            if not _is_int(value) or value < 1:
                raise SceneError(f"{what} must be a positive integer, got {value!r}")
        if not self.memory:
            raise SceneError("a scene needs at least one stored pattern")
        for name, img in self.memory.items():
            if not valid_pattern_name(name):
                raise SceneError(
                    f"pattern name {name!r} is not a plain file stem "
                    "(letters, digits, '_', '-', inner dots)"
                )
            _check_image(img, f"pattern {name!r}")
        n = self.rows * self.cols
        if len(self.cells) != n:
            raise SceneError(f"{self.rows}x{self.cols} grid needs {n} cells, got {len(self.cells)}")
        if len(self.images) != n:
            raise SceneError(f"{n} cells need {n} images, got {len(self.images)}")
        for i, (cell, img) in enumerate(zip(self.cells, self.images)):
            if not isinstance(cell, Cell) or cell.id != i:
                raise SceneError(f"cells[{i}] must be the Cell with id {i}, got {cell!r}")
            _check_cell(cell, self.memory)
            _check_image(img, f"cell {i} image")

    @property
    def n_cells(self) -> int:
        return self.rows * self.cols

    @property
    def pattern_names(self) -> list[str]:
        return list(self.memory)

    def stored_cells(self) -> list[int]:
        return [c.id for c in self.cells if c.kind == "stored"]

    def variant_cells(self) -> list[int]:
        return [c.id for c in self.cells if c.kind != "stored"]

    def cell(self, i: int) -> Cell:
        try:
            index = operator.index(i)
        except TypeError:
            index = -1
        if isinstance(i, bool) or not 0 <= index < self.n_cells:
            raise NotFound(f"no cell {i!r}: cells are numbered 0..{self.n_cells - 1}")
        return self.cells[index]

    def layout(self) -> dict:
        """The layout.json document: params as extra keys of each cell."""
        return {
            "rows": self.rows,
            "cols": self.cols,
            "cells": [
                {"id": c.id, "kind": c.kind, "pattern": c.pattern, **c.params} for c in self.cells
            ],
        }

    @property
    def fingerprint(self) -> str:
        """sha256 over the layout, the patterns (in order) and the cell images.

        Computed on each access (a few ms for the built-in scene), so it follows any change.
        """
        h = hashlib.sha256()
        h.update(json.dumps(self.layout(), sort_keys=True).encode())
        for name, img in self.memory.items():
            h.update(f"\0{name}\0{img.shape}\0".encode())
            h.update(np.ascontiguousarray(img).data)
        for img in self.images:
            h.update(f"\0{img.shape}\0".encode())
            h.update(np.ascontiguousarray(img).data)
        return h.hexdigest()


def _is_int(value: object) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def _check_image(img: object, what: str) -> None:
    if not isinstance(img, np.ndarray) or img.dtype != np.uint8 or img.ndim != 2 or img.size == 0:
        if isinstance(img, np.ndarray):
            desc = f"{img.dtype} array of shape {img.shape}"
        else:
            desc = type(img).__name__
        raise SceneError(f"{what} must be a non-empty 2-D uint8 gray image, got {desc}")


def _check_cell(cell: Cell, memory: dict[str, np.ndarray]) -> None:
    if not isinstance(cell.kind, str) or not cell.kind:
        raise SceneError(f"cell {cell.id}: kind must be a non-empty string, got {cell.kind!r}")
    if cell.pattern not in memory:
        raise SceneError(
            f"cell {cell.id} names unknown pattern {cell.pattern!r} "
            f"(stored patterns: {', '.join(memory)})"
        )
    if not isinstance(cell.params, dict):
        raise SceneError(f"cell {cell.id}: params must be a dict, got {type(cell.params).__name__}")
    clash = [k for k in cell.params if k in _RESERVED_KEYS or not isinstance(k, str)]
    if clash:
        raise SceneError(f"cell {cell.id}: params may not use the keys {clash!r}")
    level = cell.params.get("level")
    if cell.kind == "noisy" and level is not None and level not in NOISE_LEVELS:
        raise SceneError(
            f"cell {cell.id}: a noisy cell's level must be one of {', '.join(NOISE_LEVELS)} "
            f"(or left out), got {level!r}"
        )


# --- variants ---------------------------------------------------------------------------


def salt_and_pepper(
    img: np.ndarray, rate: float, rng: np.random.Generator, grain: int = DEFAULT_GRAIN,
    channels: int = 1,
) -> np.ndarray:
    """A copy of ``img`` with salt-and-pepper noise in square grains of ``grain`` pixels.

    Each grain is hit with probability ``rate`` and then turns white or black with equal
    odds, so about ``rate / 2`` of the grains change colour. With ``channels=3`` the noise
    is drawn on the red, green and blue channels of the gray image one by one, as the
    study's noisy images were, and the result read back as gray (ITU-R 601 luma, what a
    gray decode of those images gives): a grain turns one of eight grays (0, 29, 76, 105,
    149, 178, 225, 255), and dense noise on white averages to gray (rate 0.5: about 191).
    The built-in scene uses single pixels, as the study's scene did; coarser grains
    (aligned to the image corner) are for scenes whose noise should survive area-averaged
    preprocessing as whole bits.
    """
    if not 0.0 <= rate <= 1.0:
        raise Invalid(f"noise rate must be within 0..1, got {rate!r}")
    if not _is_int(grain) or grain < 1:
        raise Invalid(f"noise grain must be a positive integer (pixels), got {grain!r}")
    if channels not in (1, 3) or not _is_int(channels):
        raise Invalid(f"noise channels must be 1 (gray) or 3 (red, green, blue), got {channels!r}")
    h, w = img.shape[:2]
    blocks = (-(-h // grain), -(-w // grain))

    def expand(mask: np.ndarray) -> np.ndarray:
        if grain == 1:
            return mask
        return np.repeat(np.repeat(mask, grain, axis=0), grain, axis=1)[:h, :w]

    def noisy(plane: np.ndarray) -> np.ndarray:
        hit = rng.random(blocks) < rate
        salt = rng.random(blocks) < 0.5
        out = plane.copy()
        out[expand(hit & salt)] = 255
        out[expand(hit & ~salt)] = 0
        return out

    if channels == 1:
        return noisy(img)
    red, green, blue = (noisy(img).astype(np.uint32) for _ in range(3))
    return ((299 * red + 587 * green + 114 * blue) // 1000).astype(np.uint8)


def on_background(img: np.ndarray, level: int) -> np.ndarray:
    """A copy of ``img`` with white turned to gray ``level`` (black stays black, gray
    scales between): the study's heavy noise lies on a gray background."""
    if not _is_int(level) or not 0 <= level <= 255:
        raise Invalid(f"background must be a gray level, an integer 0..255, got {level!r}")
    if level == 255:
        return img.copy()
    return ((img.astype(np.uint16) * level + 127) // 255).astype(np.uint8)


def _box_pixels(box, h: int, w: int) -> tuple[slice, slice]:
    try:
        x0, y0, x1, y1 = (float(v) for v in box)
    except (TypeError, ValueError):
        raise Invalid(f"occlusion box must be four numbers [x0, y0, x1, y1], got {box!r}") from None
    if not (0.0 <= x0 < x1 <= 1.0 and 0.0 <= y0 < y1 <= 1.0):
        raise Invalid(
            f"occlusion box must satisfy 0 <= x0 < x1 <= 1 and 0 <= y0 < y1 <= 1, got {box!r}"
        )
    return slice(round(y0 * h), round(y1 * h)), slice(round(x0 * w), round(x1 * w))


def occlude(img: np.ndarray, *boxes) -> np.ndarray:
    """A copy of ``img`` with each box [x0, y0, x1, y1] (fractions of the size) painted white."""
    if not boxes:
        raise Invalid("occlusion needs at least one box [x0, y0, x1, y1]")
    h, w = img.shape[:2]
    regions = [_box_pixels(box, h, w) for box in boxes]
    out = img.copy()
    for rows, cols in regions:
        out[rows, cols] = 255
    return out


def make_variant(source: np.ndarray, kind: str, params: dict) -> np.ndarray:
    """The image a ``stored``/``noisy``/``occluded`` cell shows, made from its source pattern.

    ``noisy`` needs ``noise`` (rate) and ``seed``, and takes ``grain`` (pixels, default 1),
    ``channels`` (1: gray noise, the default; 3: per colour channel, read back as gray) and
    ``background`` (the gray the white turns to first, default 255); ``occluded``
    needs ``box`` (one) or ``boxes`` (a list).
    """
    if kind == "stored":
        return source.copy()
    if kind not in ("noisy", "occluded"):
        raise Invalid(f"cannot make a variant of kind {kind!r} (known: {', '.join(KINDS)})")
    if kind == "noisy":
        missing = [k for k in ("noise", "seed") if k not in params]
        if missing:
            raise Invalid(f"a noisy variant needs the params noise, seed; missing {', '.join(missing)}")
        rng = np.random.default_rng(params["seed"])
        base = on_background(source, params.get("background", 255))
        return salt_and_pepper(base, params["noise"], rng, params.get("grain", DEFAULT_GRAIN),
                               params.get("channels", 1))
    if "boxes" in params:
        boxes = params["boxes"]
        if not isinstance(boxes, list) or not boxes:
            raise Invalid(f"occlusion boxes must be a non-empty list of [x0, y0, x1, y1], got {boxes!r}")
        return occlude(source, *boxes)
    if "box" not in params:
        raise Invalid("an occluded variant needs the param box or boxes; missing both")
    return occlude(source, params["box"])


def category(cell) -> str:
    """What a cell shows, for grouping energies: ``stored``, ``light-noise``,
    ``heavy-noise``, ``noisy`` (no level given), ``occluded``, or another kind's name.

    Takes anything with ``kind`` and ``params`` (a :class:`Cell`, the screen's CellInfo).
    """
    if cell.kind == "noisy" and cell.params.get("level") in NOISE_LEVELS:
        return f"{cell.params['level']}-noise"
    return cell.kind


def session_scene(layout) -> dict:
    """What a session records of the scene it looks at: its shape, stored cells,
    fingerprint and each cell's :func:`category` (a Layout or the screen's answer)."""
    return {"rows": layout.rows, "cols": layout.cols, "stored_cells": list(layout.stored_cells),
            "fingerprint": layout.fingerprint, "cell_kinds": [category(c) for c in layout.cells]}


# --- the built-in scene -----------------------------------------------------------------


def _grid(side: int) -> tuple[np.ndarray, np.ndarray]:
    """Pixel-centre coordinates scaled to [-1, 1] (x right, y down)."""
    c = (np.arange(side) + 0.5 - side / 2) / (side / 2)
    return np.meshgrid(c, c)


def _heart(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    # the classic heart curve (x^2 + y^2 - 1)^3 = x^2 y^3, y up
    a, b = x / 0.6, -(y + 0.05) / 0.6
    return (a**2 + b**2 - 1) ** 3 - a**2 * b**3 <= 0


def _house(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    # straight edges on multiples of 1/16 (the 32x32 grid), so they fall between bits
    roof = (y <= -0.125) & (y >= -0.75 + (0.625 / 0.75) * np.abs(x))
    body = (np.abs(x) <= 0.625) & (y >= -0.125) & (y <= 0.75)
    door = (np.abs(x) <= 0.1875) & (y >= 0.1875)
    windows = (np.abs(x) >= 0.3125) & (np.abs(x) <= 0.5) & (y >= 0.0625) & (y <= 0.25)
    return (roof | body) & ~door & ~windows


def _moon(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return (np.hypot(x - 0.1, y) < 0.8) & (np.hypot(x - 0.45, y + 0.1) > 0.66)


#: The spiral's stroke, in units of the half side: the study's web measured at 512x512
#: (twice the distance to the nearest white on the web's ridges: 17 px, one 32x32 bit).
_STROKE = 17 / 256
_SPIRAL_PITCH = 0.18  # between turns
_SPIRAL_INNER, _SPIRAL_OUTER = 0.06, 0.86


def _spiral(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    # an Archimedean spiral r = inner + pitch * turns, a stroke of _STROKE across it
    r = np.hypot(x, y)
    turns = (np.arctan2(y, x) / (2 * np.pi)) % 1.0
    offset = (r - _SPIRAL_INNER - _SPIRAL_PITCH * turns) % _SPIRAL_PITCH
    near = np.minimum(offset, _SPIRAL_PITCH - offset)
    # the radial gap to the nearest turn, shrunk by the turn's slope to the distance across it
    across = near * np.cos(np.arctan2(_SPIRAL_PITCH / (2 * np.pi), np.maximum(r, 1e-6)))
    return (across < _STROKE / 2) & (r > _SPIRAL_INNER) & (r < _SPIRAL_OUTER)


def _wheel(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    # a rim, a hub and six spokes, bold as the study's globe (its strokes ~52 px)
    r = np.hypot(x, y)
    theta = np.arctan2(y, x)
    spoke = (np.abs(r * np.sin((theta + np.pi / 6) % (np.pi / 3) - np.pi / 6)) < 0.13) & (r < 0.7)
    return ((r > 0.58) & (r < 0.93)) | (r < 0.3) | spoke


#: The built-in patterns in memory order (sorted, as scene folders load).
_SHAPES = {"heart": _heart, "house": _house, "moon": _moon, "spiral": _spiral, "wheel": _wheel}

#: Base of the per-cell seeds (noise, box placement): cell ``i`` uses ``DEFAULT_SEED + i``.
DEFAULT_SEED = 2021

#: How the built-in scene degrades an icon, the study's four ways, at the study's densities
#: (measured on its displayed images, docs/calibration.md): salt-and-pepper noise drawn on
#: each colour channel of the white-backed icon (``channels`` 3, read back as gray), light
#: at rate 0.15 (14% of the pixels change by more than 40 gray levels, 21% in some channel;
#: the white averages 236) and heavy at rate 0.5 (44% change; the white averages 191, the
#: ink 64: the study's gray); and four white boxes of 64 x 38 pixels (of 512) centred on
#: the icon's ink.
LIGHT_NOISE = {"level": "light", "noise": 0.15, "channels": 3}
HEAVY_NOISE = {"level": "heavy", "noise": 0.5, "channels": 3}
OCCLUSION_BOXES = 4
#: (width, height) of an occlusion box, fractions of the side (64 x 38 pixels of 512)
OCCLUSION_SIZE = (0.125, 0.074)

# The built-in layout: each icon once clean, once under light noise, once under heavy
# noise, once occluded, every kind in the cell where the study's scene had it (clean
# copies at 0, 1, 9, 11, 13; heavy noise at 2, 5, 10, 12, 18; light noise at 7, 8, 14,
# 17, 19; occlusion at 3, 4, 6, 15, 16), each icon in the cells of the study's icon it
# stands for: house for the cart, wheel for the globe (the one fixed point of each
# memory), moon for the wifi sign, spiral for the web (the thin strokes), heart for the
# person.
_DEFAULT_CELLS: dict[int, tuple[str, str]] = {
    0: ("stored", "house"),
    1: ("stored", "wheel"),
    2: ("heavy", "moon"),
    3: ("occluded", "moon"),
    4: ("occluded", "house"),
    5: ("heavy", "house"),
    6: ("occluded", "wheel"),
    7: ("light", "wheel"),
    8: ("light", "moon"),
    9: ("stored", "heart"),
    10: ("heavy", "heart"),
    11: ("stored", "spiral"),
    12: ("heavy", "wheel"),
    13: ("stored", "moon"),
    14: ("light", "spiral"),
    15: ("occluded", "heart"),
    16: ("occluded", "spiral"),
    17: ("light", "house"),
    18: ("heavy", "spiral"),
    19: ("light", "heart"),
}


def draw_pattern(name: str, side: int = PATTERN_SIDE) -> np.ndarray:
    """A built-in pattern: a black icon on white, ``side`` x ``side`` uint8."""
    if name not in _SHAPES:
        raise NotFound(f"no built-in pattern {name!r} (known: {', '.join(_SHAPES)})")
    img = np.full((side, side), 255, dtype=np.uint8)
    img[_SHAPES[name](*_grid(side))] = 0
    return img


def _boxes_over_ink(img: np.ndarray, rng: np.random.Generator) -> list[list[float]]:
    """``OCCLUSION_BOXES`` boxes of ``OCCLUSION_SIZE`` (whole pixels) that do not overlap,
    each centred on an ink pixel drawn from ``rng`` (kept inside the image), as fractions
    rounded to 1/1000 (which round back to the same pixels)."""
    h, w = img.shape
    ys, xs = np.nonzero(img == 0)
    bw, bh = round(OCCLUSION_SIZE[0] * w), round(OCCLUSION_SIZE[1] * h)
    boxes: list[list[float]] = []
    for k in rng.permutation(len(xs)):
        x0 = min(max(int(xs[k]) - bw // 2, 0), w - bw)
        y0 = min(max(int(ys[k]) - bh // 2, 0), h - bh)
        box = [round(x0 / w, 3), round(y0 / h, 3), round((x0 + bw) / w, 3), round((y0 + bh) / h, 3)]
        if all(box[2] <= b[0] or b[2] <= box[0] or box[3] <= b[1] or b[3] <= box[1] for b in boxes):
            boxes.append(box)
            if len(boxes) == OCCLUSION_BOXES:
                break
    return boxes


def _default_cell(i: int, memory: dict[str, np.ndarray]) -> Cell:
    way, pattern = _DEFAULT_CELLS[i]
    if way == "stored":
        return Cell(i, "stored", pattern, {})
    if way == "occluded":
        rng = np.random.default_rng(DEFAULT_SEED + i)
        return Cell(i, "occluded", pattern, {"boxes": _boxes_over_ink(memory[pattern], rng)})
    noise = LIGHT_NOISE if way == "light" else HEAVY_NOISE
    return Cell(i, "noisy", pattern, {**noise, "grain": 1, "seed": DEFAULT_SEED + i})


@functools.lru_cache(maxsize=1)
def _default_parts() -> tuple[tuple[Cell, ...], dict[str, np.ndarray], tuple[np.ndarray, ...]]:
    memory = {name: draw_pattern(name) for name in _SHAPES}
    cells = [_default_cell(i, memory) for i in sorted(_DEFAULT_CELLS)]
    images = [make_variant(memory[c.pattern], c.kind, c.params) for c in cells]
    for img in (*memory.values(), *images):
        img.flags.writeable = False  # shared by every caller: keep the cache intact
    return tuple(cells), memory, tuple(images)


def default_scene() -> Scene:
    """The built-in 4x5 scene (drawn once, then shared; its arrays are read-only)."""
    cells, memory, images = _default_parts()
    return Scene(4, 5, list(cells), dict(memory), list(images))


# --- scene folders ----------------------------------------------------------------------


def load_scene(path: str | Path) -> Scene:
    """Read and check a scene folder; raise :class:`SceneError` naming the file at fault."""
    root = Path(path)
    if not root.is_dir():
        raise SceneError(f"{root}: not a scene folder (no such directory)")
    rows, cols, entries = _read_layout(root)
    memory = _read_memory(root)
    cells = [
        Cell(i, e["kind"], e["pattern"], {k: v for k, v in e.items() if k not in _RESERVED_KEYS})
        for i, e in enumerate(entries)
    ]
    images = _read_cells(root, len(cells))
    try:
        return Scene(rows, cols, cells, memory, images)
    except SceneError as exc:  # files are checked above: what is left is the layout
        raise SceneError(f"{root}/layout.json: {exc.message}") from None


def _read_bytes(file: Path, root: Path, limit: int) -> bytes:
    rel = file.relative_to(root)
    if not file.exists():
        raise SceneError(f"{root}: missing {rel}")
    if not file.is_file():  # a FIFO or a device would block or never end
        raise SceneError(f"{root}/{rel}: not a regular file")
    if not file.resolve().is_relative_to(root.resolve()):  # a symlink (of it or a folder) leads out
        raise SceneError(f"{root}/{rel}: points outside the scene folder (to {file.resolve()})")
    try:
        size = file.stat().st_size
        if size > limit:
            raise SceneError(f"{root}/{rel}: file too large ({size} bytes; limit {limit})")
        return file.read_bytes()
    except OSError as exc:
        raise SceneError(f"{root}/{rel}: unreadable ({exc.strerror or exc})") from None


def _read_image(file: Path, root: Path) -> np.ndarray:
    data = _read_bytes(file, root, _MAX_FILE_BYTES)
    try:
        return decode_image(
            data, grayscale=True, max_side=SCENE_MAX_SIDE, max_pixels=SCENE_MAX_PIXELS
        )
    except ImageError as exc:
        raise SceneError(f"{root}/{file.relative_to(root)}: {exc.message}") from None


def _read_layout(root: Path) -> tuple[int, int, list[dict]]:
    where = f"{root}/layout.json"
    raw = _read_bytes(root / "layout.json", root, _MAX_LAYOUT_BYTES)
    try:
        doc = json.loads(raw)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise SceneError(f"{where}: invalid JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise SceneError(f"{where}: must be a JSON object with rows, cols and cells")
    missing = [k for k in ("rows", "cols", "cells") if k not in doc]
    if missing:
        raise SceneError(f"{where}: missing {', '.join(missing)}")
    rows, cols, cells = doc["rows"], doc["cols"], doc["cells"]
    for what, value in (("rows", rows), ("cols", cols)):
        if not _is_int(value) or value < 1:
            raise SceneError(f"{where}: {what} must be a positive integer, got {value!r}")
    if not isinstance(cells, list):
        raise SceneError(f"{where}: cells must be a list")
    n = rows * cols
    if len(cells) != n:
        raise SceneError(
            f"{where}: a {rows}x{cols} grid needs {n} cells, the layout lists {len(cells)}"
        )
    by_id: dict[int, dict] = {}
    for k, entry in enumerate(cells):
        if not isinstance(entry, dict):
            raise SceneError(f"{where}: cells[{k}] must be an object")
        cid = entry.get("id")
        if not _is_int(cid):
            raise SceneError(f"{where}: cells[{k}] needs an integer id, got {cid!r}")
        if not 0 <= cid < n:
            raise SceneError(f"{where}: cell id {cid} out of range (ids are 0..{n - 1})")
        if cid in by_id:
            raise SceneError(f"{where}: cell id {cid} appears twice")
        for key in ("kind", "pattern"):
            if not isinstance(entry.get(key), str) or not entry[key]:
                raise SceneError(f"{where}: cell {cid} needs a non-empty string {key!r}")
        by_id[cid] = entry
    # n distinct ids in 0..n-1 cover it exactly, so there are no gaps
    return rows, cols, [by_id[i] for i in range(n)]


def _read_memory(root: Path) -> dict[str, np.ndarray]:
    folder = root / "memory"
    if not folder.is_dir():
        raise SceneError(f"{root}: missing memory/ folder")
    memory = {}
    for file in sorted(folder.iterdir()):
        if file.name.startswith("."):
            continue
        if file.suffix != ".png" or not file.is_file():
            raise SceneError(f"{root}/memory/{file.name}: memory/ may only hold <name>.png files")
        if not valid_pattern_name(file.stem):
            raise SceneError(
                f"{root}/memory/{file.name}: pattern name {file.stem!r} is not a plain file stem "
                "(letters, digits, '_', '-', inner dots)"
            )
        memory[file.stem] = _read_image(file, root)
    if not memory:
        raise SceneError(f"{root}/memory: no stored patterns (<name>.png files)")
    return memory


def _read_cells(root: Path, n: int) -> list[np.ndarray]:
    folder = root / "cells"
    if not folder.is_dir():
        raise SceneError(f"{root}: missing cells/ folder")
    expected = {f"{i}.png" for i in range(n)}
    for file in folder.iterdir():
        if not file.name.startswith(".") and file.name not in expected:
            raise SceneError(
                f"{root}/cells/{file.name}: not a cell of the layout (cells/0.png..{n - 1}.png)"
            )
    return [_read_image(folder / f"{i}.png", root) for i in range(n)]


def save_scene(scene: Scene, path: str | Path) -> None:
    """Write ``scene`` as a scene folder at ``path`` (which must not exist or be empty)."""
    root = Path(path)
    if root.exists() and (not root.is_dir() or any(root.iterdir())):
        raise SceneError(f"{root}: exists and is not an empty folder; refusing to overwrite")
    (root / "memory").mkdir(parents=True, exist_ok=True)
    (root / "cells").mkdir(exist_ok=True)
    for name, img in scene.memory.items():
        (root / "memory" / f"{name}.png").write_bytes(encode_png(img))
    for i, img in enumerate(scene.images):
        (root / "cells" / f"{i}.png").write_bytes(encode_png(img))
    (root / "layout.json").write_text(json.dumps(scene.layout(), indent=2) + "\n")
