"""The numbered grid picture."""

import numpy as np
import pytest

from services.common.scene import default_scene
from services.screen.render import BORDER, LABEL, TILE, fit_tile, grid_size, render_grid, tile_origin


def test_grid_places_every_cell_in_its_numbered_tile():
    scene = default_scene()
    grid = render_grid(scene.images, scene.rows, scene.cols)
    assert grid.dtype == np.uint8 and grid.shape == grid_size(4, 5)
    for cell, img in enumerate(scene.images):
        y, x = tile_origin(cell, scene.cols)
        assert np.array_equal(grid[y : y + TILE, x : x + TILE], fit_tile(img))
        label = grid[y - LABEL : y, x : x + TILE]
        assert (label < 100).any(), f"cell {cell} has no number drawn"
    labels = {grid[y - LABEL : y, x : x + TILE].tobytes() for y, x in (tile_origin(c, 5) for c in range(20))}
    assert len(labels) == 20  # every number differs
    # borders: the outer frame and the line between the first two columns are black
    assert not grid[:BORDER].any() and not grid[:, :BORDER].any()
    assert not grid[:, BORDER + TILE : 2 * BORDER + TILE].any()


def test_tiles_keep_the_aspect_of_a_cell_image():
    img = np.zeros((10, 20), dtype=np.uint8)
    tile = fit_tile(img)
    assert tile.shape == (TILE, TILE)
    assert (tile[: TILE // 4] == 255).all() and (tile[TILE // 2] == 0).all()


def test_refuses_a_wrong_number_of_images():
    with pytest.raises(ValueError, match="19 cell images for a 4x5 grid"):
        render_grid(default_scene().images[:19], 4, 5)
