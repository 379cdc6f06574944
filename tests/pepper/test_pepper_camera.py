"""The simulated camera: a monitor seen by Pepper's top camera, seeded, noisy, recognisable."""

import cv2
import numpy as np
import pytest

from clients.pepper.camera import CameraModel
from domain.perception import PERCEPTIONS
from services.common.scene import default_scene
from services.memory.preprocess import find_screen, to_bipolar

SCENE = default_scene()
CLEAN_CAMERA = dict(PERCEPTIONS["clean"].camera)
# the clean perception's camera: a centred screen, strong pose jitter (the defaults are the
# study's calibrated camera: the screen low and to the right, where the study's crop takes it)
CAMERA = CameraModel(**CLEAN_CAMERA)
BGR = CameraModel(color="bgr", **CLEAN_CAMERA)


def films(frame, n, seed=0, camera=CAMERA):
    rng = np.random.default_rng(seed)
    return [camera.film(frame, rng) for _ in range(n)]


@pytest.mark.parametrize("camera, shape", [(CAMERA, (480, 640)), (BGR, (480, 640, 3))])
def test_films_a_vga_image_of_a_monitor_in_a_room(camera, shape):
    image = camera.film(SCENE.images[1], np.random.default_rng(0))
    assert image.shape == shape and image.dtype == np.uint8
    gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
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


@pytest.mark.parametrize("camera", [CAMERA, BGR], ids=["gray", "bgr"])
def test_same_seed_same_film_and_repeated_films_differ(camera):
    a = films(SCENE.images[0], 3, seed=7, camera=camera)
    b = films(SCENE.images[0], 3, seed=7, camera=camera)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not np.array_equal(a[0], a[1]) and not np.array_equal(a[1], a[2])
    c = films(SCENE.images[0], 1, seed=8, camera=camera)[0]
    assert not np.array_equal(a[0], c)


def test_a_film_draws_twelve_numbers_whatever_its_colour():
    for camera in (CAMERA, BGR, CameraModel(noise_sigma=0, blur_sigma=(0, 0), jpeg_quality=80)):
        rng = np.random.default_rng(3)
        camera.film(SCENE.images[0], rng)
        after = rng.random()
        rng = np.random.default_rng(3)
        rng.random(12)
        assert rng.random() == after


def test_gray_is_the_luma_of_the_bgr_film_of_the_same_draws():
    for seed, cell in enumerate((0, 4, 9, 13, 19)):
        frame = SCENE.images[cell]
        quiet = CLEAN_CAMERA | dict(noise_sigma=0.0)
        gray = CameraModel(**quiet).film(frame, np.random.default_rng(seed))
        bgr = CameraModel(color="bgr", **quiet).film(frame, np.random.default_rng(seed))
        luma = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY).astype(int)
        diff = np.abs(gray.astype(int) - luma)
        clipped = (bgr == 255).any(axis=2) | (bgr == 0).any(axis=2)
        # rounding only; a channel clipped at white loses what luma would have weighed in
        assert diff[~clipped].max() <= 1 and diff.max() <= 8
        # with sensor noise (independent per channel): the same picture, a few levels apart
        gray = CAMERA.film(frame, np.random.default_rng(seed)).astype(int)
        luma = cv2.cvtColor(BGR.film(frame, np.random.default_rng(seed)), cv2.COLOR_BGR2GRAY).astype(int)
        assert np.abs(gray - luma).mean() < 5 and abs((gray - luma).mean()) < 0.5
        located = [find_screen(image.astype(np.uint8)) for image in (gray, luma)]
        np.testing.assert_allclose(*located, atol=1.0)


def test_a_bgr_frame_is_filmed_in_gray_as_its_luma():
    frame = cv2.cvtColor(SCENE.images[5], cv2.COLOR_GRAY2BGR)
    assert np.array_equal(
        CAMERA.film(frame, np.random.default_rng(1)), CAMERA.film(SCENE.images[5], np.random.default_rng(1))
    )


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
    for frame in (bgr, SCENE.images[1][:, :, None]):
        assert CAMERA.film(frame, np.random.default_rng(0)).shape == (480, 640)
        assert BGR.film(frame, np.random.default_rng(0)).shape == (480, 640, 3)


def test_a_frame_changed_in_place_is_filmed_as_it_now_is():
    frame = SCENE.images[2].copy()  # writeable: the camera keeps nothing of it
    first = CAMERA.film(frame, np.random.default_rng(4))
    frame[:] = 255 - frame
    again = CAMERA.film(frame, np.random.default_rng(4))
    assert not np.array_equal(first, again)
    assert np.array_equal(again, CAMERA.film(frame.copy(), np.random.default_rng(4)))


def test_without_a_bezel_the_room_stays_room_round_a_rolled_screen():
    # the screen's bounding box then reaches past the bezel: only the screen is drawn there
    camera = CameraModel(bezel_fraction=0.0, noise_sigma=0, blur_sigma=(0, 0), gain=(1, 1), offset=(0, 0),
                         max_tint=0)
    white = np.full((300, 300), 255, np.uint8)
    perimeter = 4 * camera.screen_fraction * camera.height * (1 + camera.max_scale_jitter)
    for seed in range(6):
        image = camera.film(white, np.random.default_rng(seed))
        assert (image < 40).sum() < 2 * perimeter  # a dark rim of 1-2 px, no bezel-dark corners


@pytest.mark.parametrize("color, shape", [("gray", (240, 320)), ("bgr", (240, 320, 3))])
def test_jpeg_and_other_sizes(color, shape):
    small = CameraModel(width=320, height=240, jpeg_quality=60, color=color)
    image = small.film(SCENE.images[11], np.random.default_rng(0))
    assert image.shape == shape and image.dtype == np.uint8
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
    [dict(width=8), dict(width=2561), dict(height=100_000), dict(screen_fraction=0.95), dict(blur_sigma=(2.0, 1.0)), dict(gain=(0.0, 1.0)),
     dict(jpeg_quality=0), dict(noise_sigma=80.0), dict(max_scale_jitter=0.6), dict(color="rgb")],
)
def test_refuses_nonsense_settings(kwargs):
    with pytest.raises(ValueError):
        CameraModel(**kwargs)


def test_refuses_an_unknown_colour_saying_which_it_knows():
    with pytest.raises(ValueError, match="'gray'.*'bgr'.*got 'yuv'"):
        CameraModel(color="yuv")


def test_every_cell_of_a_protocols_runs_is_kept_and_filmed_as_a_fresh_copy_would_be(monkeypatch):
    # the agent films the protocol's 15 runs together, each run's camera every cell: all of
    # them kept, and a look worked out from what was kept the bytes of one worked out afresh
    from clients.pepper import camera as module
    from clients.pepper.profiles import profile

    kept = module._Kept(module._LEVELS_BYTES)
    monkeypatch.setattr(module, "_LEVELS", kept)  # (empty: what other tests filmed aside)
    frames = [image.copy() for image in SCENE.images]
    for frame in frames:
        frame.setflags(write=False)
    cameras = [profile("sim").camera.for_run(np.random.default_rng(run)) for run in range(15)]
    for camera in cameras:
        for frame in frames:
            camera.film(frame, np.random.default_rng(0))
    assert len(kept._entries) == len(cameras) * len(frames)
    for k, camera in enumerate(cameras):
        for frame in frames[k % 4 :: 5]:
            again = camera.film(frame, np.random.default_rng(k + 1))
            fresh = camera.film(frame.copy(), np.random.default_rng(k + 1))  # writeable: nothing kept
            assert np.array_equal(again, fresh)
    assert len(kept._entries) == len(cameras) * len(frames) and kept._bytes <= kept.budget


def test_what_is_kept_stays_within_its_bytes_the_oldest_dropped_first():
    from clients.pepper.camera import _Kept

    kept = _Kept(100)
    frames = [np.zeros(1, np.uint8) for _ in range(4)]
    for k, frame in enumerate(frames):
        kept.put((k,), frame, f"value {k}", 40)
    assert [kept.get((k,)) for k in range(4)] == [None, None, "value 2", "value 3"]
    kept.put(("big",), frames[0], "too big", 101)  # larger than the budget: not kept, nothing dropped
    assert kept.get(("big",)) is None and kept.get((3,)) == "value 3" and kept._bytes == 80


@pytest.mark.parametrize("color", ["gray", "bgr"])
def test_the_noise_bank_adds_as_its_uint8_levels_would(color):
    # the bank is held in float32 so that addWeighted adds it without converting it each
    # film: the films are those of the uint8 bank it holds, bit for bit
    from clients.pepper import camera as module

    camera = CameraModel(color=color)
    bank = module._noise_bank(camera.width, camera.height, camera.noise_sigma, 3 if color == "bgr" else 1)
    assert bank.dtype == np.float32 and np.array_equal(bank, bank.astype(np.uint8))
    rng = np.random.default_rng(7)
    for _ in range(20):
        level = (rng.random((camera.height, camera.width)) * 300 - 20).astype(np.float32)
        bias = float(rng.uniform(-30, 30)) - module._NOISE_BIAS
        y, x = rng.integers(0, module._NOISE_PAD, 2)
        noise = bank[0][y : y + camera.height, x : x + camera.width]
        held = cv2.addWeighted(level, 1.0, noise, 1.0, bias, dtype=cv2.CV_8U)
        as_uint8 = cv2.addWeighted(level, 1.0, noise.astype(np.uint8), 1.0, bias, dtype=cv2.CV_8U)
        assert np.array_equal(held, as_uint8)
