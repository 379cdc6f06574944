"""The compiled sub-pixel edge fit (kernels.edge_lines) pinned to its numpy reference."""

import numpy as np
import pytest

from clients.pepper.camera import CameraModel
from clients.pepper.sim import decode_frame
from services.common.scene import default_scene
from services.memory import kernels, reference
from services.memory.preprocess import _ALONG, _MIN_STEP, _STEPS, find_screen
from services.screen.display import Display

SCENE = default_scene()
FRAMES = [decode_frame(Display.of(SCENE).png(cell)) for cell in range(SCENE.n_cells)]
TOL = 1e-6  # pixels: both work in float64 (a float32 step in either would show at ~3e-5)
# the service's profiles, and another set: the kernel takes them as they are given
PROFILE_SETS = [
    (_ALONG, _STEPS, _MIN_STEP),
    (np.linspace(0.1, 0.9, 11), np.arange(4.0, -4.1, -0.25), 25.0),
]


def both(gray, quad, along=_ALONG, steps=_STEPS, min_step=_MIN_STEP):
    fast = kernels.edge_lines(gray, quad, along, steps, min_step)
    slow = reference.edge_lines(gray, quad, along, steps, min_step)
    return fast, slow


def films(seeds):
    camera = CameraModel()  # gray, as the robot films by default
    for cell, frame in enumerate(FRAMES):
        for seed in range(seeds):
            yield camera.film(frame, np.random.default_rng(7000 + 100 * cell + seed))


@pytest.mark.parametrize("profiles", PROFILE_SETS, ids=["service", "other"])
def test_kernel_equals_reference_on_camera_films(profiles):
    rng = np.random.default_rng(1)
    checked = 0
    for image in films(seeds=4):
        quad = find_screen(image)
        assert quad is not None
        # the located screen, and guesses a few pixels off it (as the first pass sees them)
        for guess in [quad] + [quad + rng.uniform(-3, 3, (4, 2)).astype(np.float32) for _ in range(3)]:
            fast, slow = both(image, guess, *profiles)
            np.testing.assert_allclose(fast, slow, rtol=0, atol=TOL)
            checked += 1
    assert checked == 4 * 4 * SCENE.n_cells


def test_the_fits_move_the_guess():
    """The comparison above is not between two guesses: real films place the edges."""
    image = next(films(seeds=1))
    quad = find_screen(image) + np.float32(2.0)
    fast, slow = both(image, quad)
    starts = fast[:, 0]
    assert np.abs(starts - quad).max() > 1.0
    np.testing.assert_allclose(fast, slow, rtol=0, atol=TOL)


def test_an_edge_partly_outside_the_image():
    image = next(films(seeds=1))
    h, w = image.shape
    quad = find_screen(image).copy()
    quad[1] = [w + 40.0, -30.0]  # top-right corner beyond the frame: its edges leave it
    quad[2, 0] = w - 2.0  # the right edge runs along the image's border
    fast, slow = both(image, quad)
    np.testing.assert_allclose(fast, slow, rtol=0, atol=TOL)


@pytest.mark.parametrize("level", [0, 128, 255])
def test_a_flat_image_keeps_the_guess(level):
    image = np.full((120, 160), level, dtype=np.uint8)
    quad = np.array([[20, 15], [140, 12], [142, 100], [18, 104]], dtype=np.float32)
    fast, slow = both(image, quad)
    np.testing.assert_allclose(fast, slow, rtol=0, atol=TOL)
    # no good profile: each line half a pixel outward of its edge, parallel to it
    axis = np.roll(quad, -1, axis=0) - quad
    out = np.stack([axis[:, 1], -axis[:, 0]], axis=1) / np.hypot(*axis.T)[:, None]
    np.testing.assert_allclose(fast[:, 0], quad + 0.5 * out, atol=1e-5)
    np.testing.assert_allclose(fast[:, 1], np.roll(quad, -1, axis=0) + 0.5 * out, atol=1e-5)


def test_an_edge_of_no_length_keeps_its_guess():
    image = next(films(seeds=1))
    quad = find_screen(image).copy()
    quad[1] = quad[0]
    fast, slow = both(image, quad)
    np.testing.assert_allclose(fast, slow, rtol=0, atol=TOL)
    np.testing.assert_allclose(fast[0], [quad[0], quad[0]], atol=1e-5)
