"""The monitor's grid picture: every cell's image in a numbered tile, tiles framed by borders.

Like the study's monitor: rows x cols tiles, each with its id (0 at the top left, row by
row) in a label band above the pattern, black borders between and around the tiles.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

TILE = 160  # pixels of a cell's pattern, a side
LABEL = 34  # height of the band holding the cell's number
BORDER = 6  # black lines between and around tiles
LABEL_GRAY = 225
FONT = cv2.FONT_HERSHEY_SIMPLEX


def grid_size(rows: int, cols: int) -> tuple[int, int]:
    """(height, width) in pixels of the grid picture."""
    return rows * (LABEL + TILE + BORDER) + BORDER, cols * (TILE + BORDER) + BORDER


def tile_origin(cell: int, cols: int) -> tuple[int, int]:
    """(y, x) of the top-left pixel of ``cell``'s pattern area in the grid picture."""
    row, col = divmod(cell, cols)
    return row * (LABEL + TILE + BORDER) + BORDER + LABEL, col * (TILE + BORDER) + BORDER


def fit_tile(img: np.ndarray) -> np.ndarray:
    """``img`` scaled to fit a TILE x TILE square (aspect kept, centred on white)."""
    h, w = img.shape[:2]
    scale = TILE / max(h, w)
    size = (max(1, round(w * scale)), max(1, round(h * scale)))
    # nearest keeps a small pattern's pixels crisp; area averaging avoids aliasing a big one
    interpolation = cv2.INTER_NEAREST if scale >= 1 else cv2.INTER_AREA
    scaled = cv2.resize(img, size, interpolation=interpolation)
    tile = np.full((TILE, TILE), 255, dtype=np.uint8)
    y, x = (TILE - scaled.shape[0]) // 2, (TILE - scaled.shape[1]) // 2
    tile[y : y + scaled.shape[0], x : x + scaled.shape[1]] = scaled
    return tile


def render_grid(images: Sequence[np.ndarray], rows: int, cols: int) -> np.ndarray:
    """The grid picture (uint8 gray) of ``rows * cols`` gray cell images."""
    if len(images) != rows * cols:
        raise ValueError(f"{len(images)} cell images for a {rows}x{cols} grid")
    canvas = np.zeros(grid_size(rows, cols), dtype=np.uint8)
    for cell, img in enumerate(images):
        y, x = tile_origin(cell, cols)
        canvas[y - LABEL : y, x : x + TILE] = LABEL_GRAY
        _put_number(canvas, cell, y - LABEL, x)
        canvas[y : y + TILE, x : x + TILE] = fit_tile(img)
    return canvas


def _put_number(canvas: np.ndarray, cell: int, top: int, left: int) -> None:
    text = str(cell)
    scale, thickness = 0.9, 2
    (w, h), _ = cv2.getTextSize(text, FONT, scale, thickness)
    origin = (left + (TILE - w) // 2, top + (LABEL + h) // 2)
    cv2.putText(canvas, text, origin, FONT, scale, 0, thickness, cv2.LINE_AA)
