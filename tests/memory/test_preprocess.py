from concurrent.futures import ThreadPoolExecutor

import cv2
import numpy as np
import pytest

from domain.errors import Invalid
from services.common.scene import default_scene
from services.memory.preprocess import Preprocessing, find_screen, pattern_vectors, to_bipolar

SCENE = default_scene()
N = 1024
# A camera-like pose: the screen's corners in a 640x480 frame, before a random jitter.
NOMINAL = np.array([[150, 70], [490, 62], [500, 410], [140, 402]], dtype=np.float32)


def film(img, rng, *, surround=70.0, quad=None, blur=1.0, noise=3.0, white=225.0, black=35.0):
    """A stand-in for the camera: ``img`` shown as a bright screen, seen from a slightly
    different pose inside a darker (lit from one side) surround, blurred and noisy.

    Returns the uint8 frame and the screen's true corners (its outer edges, tl tr br bl).
    """
    if quad is None:
        quad = NOMINAL + rng.uniform(-8, 8, (4, 2)).astype(np.float32)
    side = img.shape[0]
    # image content spans -0.5 .. side-0.5 in pixel-centre coordinates
    edges = np.array([[-0.5, -0.5], [side - 0.5, -0.5], [side - 0.5, side - 0.5], [-0.5, side - 0.5]], np.float32)
    matrix = cv2.getPerspectiveTransform(edges, quad)
    levels = black + img.astype(np.float32) * (white - black) / 255.0
    screen = cv2.warpPerspective(levels, matrix, (640, 480), flags=cv2.INTER_LINEAR)
    cover = cv2.warpPerspective(np.ones_like(levels), matrix, (640, 480), flags=cv2.INTER_LINEAR)
    x = np.arange(640, dtype=np.float32)[None, :]
    frame = cover * screen + (1 - cover) * (surround + 20 * x / 640)
    frame = cv2.GaussianBlur(frame, (0, 0), blur) + rng.normal(0, noise, frame.shape)
    return np.clip(np.round(frame), 0, 255).astype(np.uint8), quad


def bits_apart(a, b) -> int:
    return int((a != b).sum())


def test_a_filmed_pattern_reduces_like_the_pattern_itself():
    rng = np.random.default_rng(1)
    for name, img in SCENE.memory.items():
        direct = to_bipolar(img)
        for _ in range(3):
            frame, _ = film(img, rng)
            assert bits_apart(to_bipolar(frame), direct) < 0.03 * N, name


def test_every_cell_survives_filming():
    # noisy cells are the hard case: dark grains bite into the screen's outline
    rng = np.random.default_rng(2)
    for i, img in enumerate(SCENE.images):
        frame, _ = film(img, rng)
        assert bits_apart(to_bipolar(frame), to_bipolar(img)) < 0.03 * N, i


def test_find_screen_finds_the_corners():
    rng = np.random.default_rng(3)
    inward = np.array([[0.5, 0.5], [-0.5, 0.5], [-0.5, -0.5], [0.5, -0.5]])
    for i in (0, 4, 12, 16):  # clean and noisy borders
        frame, quad = film(SCENE.images[i], rng)
        corners = find_screen(frame)
        assert corners.shape == (4, 2) and corners.dtype == np.float32
        # corners are the outermost pixel centres: half a pixel inside the screen's edges
        assert np.abs(corners - (quad + inward)).max() < 1.0, i


def test_a_screen_cut_in_two_is_found_whole():
    img = np.full((512, 512), 255, np.uint8)
    img[:, 248:264] = 0  # a dark stripe from top to bottom: two separate white halves
    frame, quad = film(img, np.random.default_rng(8))
    corners = find_screen(frame)
    assert corners is not None and np.abs(corners - quad).max() < 2.0
    assert bits_apart(to_bipolar(frame), to_bipolar(img)) < 0.03 * N


def test_bright_surround_and_strong_pose():
    rng = np.random.default_rng(4)
    direct = to_bipolar(SCENE.memory["house"])
    frame, _ = film(SCENE.memory["house"], rng, surround=150.0)
    assert bits_apart(to_bipolar(frame), direct) < 0.03 * N
    tilted = np.array([[120, 40], [520, 90], [510, 390], [130, 450]], dtype=np.float32)
    frame, _ = film(SCENE.memory["house"], rng, quad=tilted, blur=2.0, noise=6.0)
    assert bits_apart(to_bipolar(frame), direct) < 0.03 * N


def test_color_and_gray_inputs_agree():
    frame, _ = film(SCENE.images[7], np.random.default_rng(5))
    bgr = cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)
    before = bgr.copy()
    assert np.array_equal(to_bipolar(bgr), to_bipolar(frame))
    assert np.array_equal(to_bipolar(frame[:, :, None]), to_bipolar(frame))
    assert np.array_equal(bgr, before)  # input untouched


def test_a_pattern_given_directly_is_taken_whole():
    for img in SCENE.images:
        corners = find_screen(img)
        assert corners.tolist() == [[0, 0], [511, 0], [511, 511], [0, 511]]
        assert np.array_equal(to_bipolar(img), to_bipolar(img, Preprocessing(locate=False)))


def test_reduction_is_area_average_then_otsu_dark_positive():
    img = np.full((64, 64), 255, np.uint8)
    img[16:48, 16:48] = 0  # a dark square over the middle quarter
    v = to_bipolar(img, Preprocessing(locate=False)).reshape(32, 32)
    assert v.dtype == np.int8 and set(np.unique(v)) == {-1, 1}
    assert (v[8:24, 8:24] == 1).all() and (v == 1).sum() == 256
    grey = img.copy()
    grey[grey == 0] = 100
    assert (to_bipolar(grey, Preprocessing(threshold=99)) == -1).all()
    assert (to_bipolar(grey, Preprocessing(threshold=100)) == 1).sum() == 256
    assert to_bipolar(img, Preprocessing(size=16)).shape == (256,)


def test_fixed_region_fallback():
    pattern = SCENE.memory["heart"]
    frame = np.full((480, 640), 60, np.uint8)
    frame[80:400, 160:480] = cv2.resize(pattern, (320, 320), interpolation=cv2.INTER_AREA)
    region = Preprocessing(locate=False, region=(160, 80, 320, 320))
    assert bits_apart(to_bipolar(frame, region), to_bipolar(pattern)) < 0.03 * N
    assert bits_apart(to_bipolar(frame, Preprocessing(locate=False)), to_bipolar(pattern)) > 0.1 * N

    # locate on, but nothing big enough to be the screen: the region is used
    big = np.full((960, 1280), 30, np.uint8)
    small = cv2.resize(pattern, (128, 128), interpolation=cv2.INTER_AREA)
    big[100:228, 100:228] = small
    assert find_screen(big) is None
    assert np.array_equal(to_bipolar(big, Preprocessing(region=(100, 100, 128, 128))), to_bipolar(small))
    # a region reaching past the image is clipped; one wholly outside is refused
    assert to_bipolar(big, Preprocessing(region=(1200, 900, 500, 500))).shape == (N,)
    with pytest.raises(Invalid, match="outside the 1280x960 image"):
        to_bipolar(big, Preprocessing(region=(2000, 0, 10, 10)))


def test_frames_without_a_screen_still_give_a_vector():
    rng = np.random.default_rng(6)
    texture = np.clip(rng.normal(50, 15, (480, 640)), 0, 255).astype(np.uint8)
    blob = np.full((480, 640), 40, np.uint8)
    blob[200:230, 300:330] = 230  # bright, but far too small for a screen
    assert find_screen(blob) is None
    for frame in (texture, blob):
        v = to_bipolar(frame)
        assert v.shape == (N,) and v.dtype == np.int8 and set(np.unique(v)) <= {-1, 1}
    assert (to_bipolar(np.zeros((480, 640), np.uint8)) == 1).all()  # all dark
    assert (to_bipolar(np.full((480, 640), 250, np.uint8)) == -1).all()  # all light


def test_margin_trims_inside_the_screen_alike_for_both():
    rng = np.random.default_rng(7)
    prep = Preprocessing(margin=0.1)
    img = SCENE.memory["wheel"]
    frame, _ = film(img, rng)
    assert bits_apart(to_bipolar(frame, prep), to_bipolar(img, prep)) < 0.03 * N
    assert bits_apart(to_bipolar(img, prep), to_bipolar(img)) > 0.1 * N


def test_pattern_vectors():
    names, vectors = pattern_vectors(SCENE)
    assert names == SCENE.pattern_names
    assert vectors.shape == (5, N) and vectors.dtype == np.int8
    for name, v in zip(names, vectors):
        assert np.array_equal(v, to_bipolar(SCENE.memory[name]))
    _, small = pattern_vectors(SCENE, Preprocessing(size=16))
    assert small.shape == (5, 256)


@pytest.mark.parametrize(
    "kwargs, words",
    [
        ({"size": 1}, "size must be an integer in 2..256"),
        ({"size": 32.0}, "size must be an integer"),
        ({"threshold": 256}, "threshold must be None (Otsu) or an integer 0..255"),
        ({"region": (0, 0, 10)}, "region must be four integers"),
        ({"region": (0, 0, 0, 10)}, "w, h >= 1"),
        ({"region": (-1, 0, 5, 5)}, "x, y >= 0"),
        ({"margin": 0.5}, "margin must be a fraction in [0, 0.5)"),
    ],
)
def test_preprocessing_checks_its_settings(kwargs, words):
    with pytest.raises(Invalid) as info:
        Preprocessing(**kwargs)
    assert words in info.value.message


def test_region_from_json_list_is_accepted():
    assert Preprocessing(region=[1, 2, 3, 4]).region == (1, 2, 3, 4)


@pytest.mark.parametrize(
    "image",
    [np.zeros((10, 10), np.float32), np.zeros((10, 10, 2), np.uint8), np.zeros((0, 5), np.uint8), [[0, 1]]],
)
def test_to_bipolar_refuses_non_images(image):
    with pytest.raises(Invalid, match="image must be"):
        to_bipolar(image)


# Corners are the outermost pixel centres: half a pixel inside the screen's edges.
INWARD = np.array([[0.5, 0.5], [-0.5, 0.5], [-0.5, -0.5], [0.5, -0.5]])


def corner_error(frame, quad) -> float:
    return float(np.abs(find_screen(frame) - (quad + INWARD)).max())


def test_corners_to_a_fraction_of_a_pixel_over_many_films():
    rng = np.random.default_rng(10)
    errors = [corner_error(*film(img, rng)) for img in SCENE.images for _ in range(3)]
    assert np.median(errors) < 0.4 and max(errors) < 1.0, (np.median(errors), max(errors))


def test_corners_cut_off_by_dark_grains_are_restored():
    # a dark grain in each corner of the pattern bites a corner off the bright screen
    img = np.full((512, 512), 255, np.uint8)
    for ys, xs in ((slice(0, 24), slice(0, 24)), (slice(0, 16), slice(-16, None)),
                   (slice(-24, None), slice(-24, None)), (slice(-16, None), slice(0, 16))):
        img[ys, xs] = 0
    rng = np.random.default_rng(11)
    for _ in range(5):
        assert corner_error(*film(img, rng)) < 1.0


def test_blur_tilt_and_no_tilt_keep_the_corners_within_a_pixel():
    rng = np.random.default_rng(12)
    tilted = np.array([[120, 40], [520, 90], [510, 390], [130, 450]], dtype=np.float32)
    square = np.array([[150, 70], [490, 70], [490, 410], [150, 410]], dtype=np.float32)
    for i in (1, 4, 16):
        assert corner_error(*film(SCENE.images[i], rng, quad=tilted, blur=2.0, noise=6.0)) < 1.0
        # edges along the pixel rows and columns: their outlines are a few turning points only
        assert corner_error(*film(SCENE.images[i], rng, quad=square)) < 1.0


def test_an_edge_beyond_the_frame_leaves_the_others_placed():
    # the screen's bottom is out of view: its sides still run where they are, down to the
    # frame's last row
    quad = np.array([[150, 200], [490, 192], [500, 540], [140, 532]], dtype=np.float32)
    frame, quad = film(SCENE.images[1], np.random.default_rng(13), quad=quad)
    corners = find_screen(frame)
    assert np.abs(corners[:2] - (quad[:2] + INWARD[:2])).max() < 1.0
    assert np.abs(corners[2:, 1] - 479).max() < 0.5

    def x_at(y, p, q):  # where the line through p and q crosses row y
        return p[0] + (q[0] - p[0]) * (y - p[1]) / (q[1] - p[1])

    assert abs(corners[2, 0] - (x_at(479, quad[1], quad[2]) - 0.5)) < 1.0  # right side
    assert abs(corners[3, 0] - (x_at(479, quad[0], quad[3]) + 0.5)) < 1.0  # left side


def test_calls_from_several_threads_agree_with_one_thread():
    rng = np.random.default_rng(14)
    frames = [film(img, rng)[0] for img in SCENE.images[:8]]
    alone = [to_bipolar(f) for f in frames]
    with ThreadPoolExecutor(4) as pool:
        together = list(pool.map(to_bipolar, frames * 3))
    assert all(np.array_equal(v, alone[i % 8]) for i, v in enumerate(together))
