"""The simulated camera: a monitor seen by Pepper's top camera, seeded, noisy, recognisable."""

import cv2
import numpy as np
import pytest

from clients.pepper.camera import CameraModel
from services.common.scene import default_scene
from services.memory.preprocess import find_screen, to_bipolar

SCENE = default_scene()
CAMERA = CameraModel()


def films(frame, n, seed=0, camera=CAMERA):
    rng = np.random.default_rng(seed)
    return [camera.film(frame, rng) for _ in range(n)]


def test_films_a_vga_bgr_image_of_a_monitor_in_a_room():
    image = CAMERA.film(SCENE.images[1], np.random.default_rng(0))
    assert image.shape == (480, 640, 3) and image.dtype == np.uint8
    gray = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    corners = find_screen(image)
    assert corners is not None, "the bright screen must be findable"
    x0, y0 = corners.min(axis=0).astype(int)
    x1, y1 = corners.max(axis=0).astype(int)
    # the screen sits inside the image with room around it, and the room is dimmer than
    # the screen's white
    assert 40 < x0 and x1 < 600 and 30 < y0 and y1 < 450
    room = np.concatenate([gray[:20].ravel(), gray[-20:].ravel()])
    screen = gray[y0:y1, x0:x1]
    assert np.median(room) < 110 < np.percentile(screen, 90)
    # and just outside the screen is the dark bezel
    assert np.median(gray[(y0 + y1) // 2, x0 - 12 : x0 - 4]) < 50


def test_same_seed_same_film_and_repeated_films_differ():
    a = films(SCENE.images[0], 3, seed=7)
    b = films(SCENE.images[0], 3, seed=7)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not np.array_equal(a[0], a[1]) and not np.array_equal(a[1], a[2])
    c = films(SCENE.images[0], 1, seed=8)[0]
    assert not np.array_equal(a[0], c)


@pytest.mark.parametrize("cell", range(SCENE.n_cells))
def test_filmed_pattern_reduces_to_nearly_the_frames_vector(cell):
    frame = SCENE.images[cell]
    reference = to_bipolar(frame)
    distances = [int((to_bipolar(image) != reference).sum()) for image in films(frame, 8, seed=cell)]
    # a few bits at the pattern's edges, never a different picture (N = 1024)
    assert max(distances) <= 48, distances
    assert np.mean(distances) <= 16, distances


def test_repeated_perceptions_of_a_cell_differ_a_little():
    frame = SCENE.images[9]
    vectors = [to_bipolar(image) for image in films(frame, 12, seed=3)]
    distinct = {v.tobytes() for v in vectors}
    assert len(distinct) > 1, "sensory noise must make some perceptions differ"


def test_filmed_stored_pattern_is_nearest_its_own_pattern():
    stored = {name: to_bipolar(img) for name, img in SCENE.memory.items()}
    for cell in SCENE.stored_cells():
        name = SCENE.cells[cell].pattern
        for image in films(SCENE.images[cell], 3, seed=100 + cell):
            v = to_bipolar(image)
            nearest = min(stored, key=lambda n: int((stored[n] != v).sum()))
            assert nearest == name


def test_any_frame_size_gray_or_bgr_keeps_the_aspect_ratio():
    wide = np.full((120, 360), 255, np.uint8)
    still = CameraModel(
        screen_fraction=0.2, max_yaw_deg=0, max_pitch_deg=0, max_roll_deg=0, max_scale_jitter=0
    )
    image = still.film(wide, np.random.default_rng(0))
    corners = find_screen(image)
    w = corners[:, 0].max() - corners[:, 0].min()
    h = corners[:, 1].max() - corners[:, 1].min()
    assert w / h == pytest.approx(3.0, rel=0.05)
    bgr = cv2.cvtColor(SCENE.images[1], cv2.COLOR_GRAY2BGR)
    assert CAMERA.film(bgr, np.random.default_rng(0)).shape == (480, 640, 3)
    assert CAMERA.film(SCENE.images[1][:, :, None], np.random.default_rng(0)).shape == (480, 640, 3)


def test_jpeg_and_other_sizes():
    small = CameraModel(width=320, height=240, jpeg_quality=60)
    image = small.film(SCENE.images[11], np.random.default_rng(0))
    assert image.shape == (240, 320, 3) and image.dtype == np.uint8
    assert int((to_bipolar(image) != to_bipolar(SCENE.images[11])).sum()) <= 60


@pytest.mark.parametrize(
    "frame, message",
    [
        (np.zeros((10, 10), np.float32), "uint8"),
        (np.zeros((10, 10, 4), np.uint8), "gray"),
        (np.zeros((1, 10), np.uint8), "too small"),
        ([[0, 1], [1, 0]], "uint8"),
    ],
)
def test_refuses_what_is_not_an_image(frame, message):
    with pytest.raises(ValueError, match=message):
        CAMERA.film(frame, np.random.default_rng(0))


@pytest.mark.parametrize(
    "kwargs",
    [dict(width=8), dict(screen_fraction=0.95), dict(blur_sigma=(2.0, 1.0)), dict(gain=(0.0, 1.0)),
     dict(jpeg_quality=0), dict(noise_sigma=80.0), dict(max_scale_jitter=0.6)],
)
def test_refuses_nonsense_settings(kwargs):
    with pytest.raises(ValueError):
        CameraModel(**kwargs)
