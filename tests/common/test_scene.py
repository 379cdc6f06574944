import json
import shutil
from dataclasses import replace

import cv2
import numpy as np
import pytest
from servers import edit_layout

from domain.errors import Invalid, NotFound
from domain.imaging import encode_png
from services.common import scene as scene_mod
from services.common.http import status_of
from services.common.scene import (
    KINDS,
    NOISE_LEVELS,
    Cell,
    Scene,
    SceneError,
    category,
    default_scene,
    load_scene,
    make_variant,
    occlude,
    on_background,
    salt_and_pepper,
    save_scene,
)
from services.memory.hopfield import HopfieldMemory
from services.memory.preprocess import Preprocessing, pattern_vectors, to_bipolar

N = 1024


@pytest.fixture(scope="module")
def scene() -> Scene:
    return default_scene()


@pytest.fixture(scope="module")
def vectors(scene) -> np.ndarray:
    return pattern_vectors(scene)[1].astype(np.int64)


# --- the built-in scene -----------------------------------------------------------------


def test_default_scene_is_deterministic(scene):
    again = default_scene()
    assert again.fingerprint == scene.fingerprint
    scene_mod._default_parts.cache_clear()  # draw it all again from scratch
    redrawn = default_scene()
    assert redrawn.fingerprint == scene.fingerprint
    assert all(np.array_equal(a, b) for a, b in zip(redrawn.images, scene.images))
    assert all(np.array_equal(redrawn.memory[k], scene.memory[k]) for k in scene.memory)


def test_default_scene_bytes_are_pinned(scene):
    # the layout, patterns and every cell's pixels, seeded noise included: a change to the
    # drawing (or to numpy's seeded streams) shows here, and the scene's recorded runs with it
    assert scene.fingerprint == "7cc7060b704a4eed14c173b4ff843ffef4821073e410e464b04229f025e44f6a"


def test_default_scene_is_shared_read_only(scene):
    with pytest.raises(ValueError):
        scene.images[0][0, 0] = 7
    default_scene().cells.clear()  # each caller gets its own containers
    assert default_scene().n_cells == 20


def test_fingerprint_follows_changes(scene):
    images = [img.copy() for img in scene.images]
    images[5][0, 0] = 255 - images[5][0, 0]
    changed = Scene(4, 5, list(scene.cells), dict(scene.memory), images)
    assert changed.fingerprint != scene.fingerprint
    cells = list(scene.cells)
    cells[5] = Cell(5, "noisy", "moon", {**cells[5].params, "noise": 0.21})
    assert Scene(4, 5, cells, dict(scene.memory), list(scene.images)).fingerprint != scene.fingerprint


def test_patterns_are_black_icons_on_white(scene):
    assert scene.pattern_names == ["heart", "house", "moon", "spiral", "wheel"]
    for name, img in scene.memory.items():
        assert img.shape == (512, 512) and img.dtype == np.uint8
        assert set(np.unique(img)) == {0, 255}
        assert 0.15 < (img == 0).mean() < 0.6, name
        # a white border at least one grain wide: the screen outline stays whole on camera
        border = np.concatenate([img[:16].ravel(), img[-16:].ravel(), img[:, :16].ravel(), img[:, -16:].ravel()])
        assert (border == 255).all(), name


def test_layout_follows_design(scene):
    assert (scene.rows, scene.cols, scene.n_cells) == (4, 5, 20)
    assert scene.stored_cells() == [0, 1, 9, 11, 13]
    assert sorted(scene.cell(i).pattern for i in scene.stored_cells()) == scene.pattern_names
    assert scene.variant_cells() == [i for i in range(20) if i not in (0, 1, 9, 11, 13)]
    assert {c.kind for c in scene.cells} == set(KINDS)
    assert [c.id for c in scene.cells] == list(range(20))
    per_pattern = {name: sum(c.pattern == name for c in scene.cells) for name in scene.pattern_names}
    assert set(per_pattern.values()) == {4}  # one clean copy and three variants each


def test_layout_document(scene):
    doc = scene.layout()
    assert json.loads(json.dumps(doc)) == doc
    assert set(doc) == {"rows", "cols", "cells"}
    assert doc["cells"][0] == {"id": 0, "kind": "stored", "pattern": "house"}
    noisy = doc["cells"][2]
    assert noisy["kind"] == "noisy" and noisy["level"] == "heavy"
    assert set(noisy) == {"id", "kind", "pattern", "level", "noise", "channels", "grain", "seed"}
    occluded = doc["cells"][3]
    assert set(occluded) == {"id", "kind", "pattern", "boxes"} and len(occluded["boxes"]) == 4
    assert all(isinstance(v, float) for box in occluded["boxes"] for v in box)


# the study's scene: which cell showed which way of an icon (its recordings' per-cell energies)
STUDY_WAYS = {
    "stored": {0, 1, 9, 11, 13},
    "heavy-noise": {2, 5, 10, 12, 18},
    "light-noise": {7, 8, 14, 17, 19},
    "occluded": {3, 4, 6, 15, 16},
}


def test_each_icon_is_shown_the_study_four_ways_in_the_study_cells(scene):
    ways = {}
    for cell in scene.cells:
        ways.setdefault(category(cell), set()).add(cell.id)
    assert ways == STUDY_WAYS
    for name in scene.pattern_names:
        assert sorted(category(c) for c in scene.cells if c.pattern == name) == sorted(STUDY_WAYS), name


def test_every_cell_is_made_from_its_stored_pattern(scene):
    for cell, img in zip(scene.cells, scene.images):
        assert img.shape == (512, 512) and img.dtype == np.uint8
        source = scene.memory[cell.pattern]
        assert np.array_equal(img, make_variant(source, cell.kind, cell.params)), cell
        if cell.kind == "stored":
            assert np.array_equal(img, source)
        else:
            assert not np.array_equal(img, source), cell


def test_noise_is_drawn_per_colour_channel_at_the_study_rates(scene):
    # the study's noisy images: salt and pepper on each of red, green and blue of the white-backed
    # icon, read as gray, at rate ~0.15 (light) and ~0.5 (heavy): measured on its displayed images,
    # the white averages 235-236 and 190.6-191.2, the ink 19-20 and 63-64
    light = [c for c in scene.cells if category(c) == "light-noise"]
    heavy = [c for c in scene.cells if category(c) == "heavy-noise"]
    for cells, rate, white, ink_mean in ((light, 0.15, 235.6, 19.3), (heavy, 0.5, 190.9, 63.7)):
        assert all(c.params["noise"] == rate and c.params["channels"] == 3 and c.params["grain"] == 1
                   and "background" not in c.params for c in cells)
        for cell in cells:
            img, ink = scene.images[cell.id], scene.memory[cell.pattern] == 0
            assert set(np.unique(img)) <= {0, 29, 76, 105, 149, 178, 225, 255}
            assert abs(img[~ink].mean() - white) < 1.0, (cell.id, img[~ink].mean())
            assert abs(img[ink].mean() - ink_mean) < 1.0, (cell.id, img[ink].mean())


def test_occlusions_are_small_white_boxes_over_the_ink(scene):
    for cell in scene.cells:
        if cell.kind != "occluded":
            continue
        source, img = scene.memory[cell.pattern], scene.images[cell.id]
        boxes = cell.params["boxes"]
        assert len(boxes) == 4  # the study's: four boxes of 64 x 38 pixels of 512, none overlapping
        covered = np.zeros(source.shape, dtype=bool)
        for x0, y0, x1, y1 in boxes:
            rows, cols = slice(round(y0 * 512), round(y1 * 512)), slice(round(x0 * 512), round(x1 * 512))
            assert (cols.stop - cols.start, rows.stop - rows.start) == (64, 38), (cell.id, boxes)
            assert not covered[rows, cols].any(), (cell.id, boxes)
            assert (img[rows, cols] == 255).all()
            assert (source[rows, cols] == 0).mean() > 0.2, (cell.id, boxes)  # over the icon
            covered[rows, cols] = True
        assert np.array_equal(img[~covered], source[~covered])


def test_patterns_are_well_separated(vectors):
    overlaps = vectors @ vectors.T
    assert (np.diag(overlaps) == N).all()
    off = np.abs(overlaps[~np.eye(len(vectors), dtype=bool)])
    assert off.max() <= 0.5 * N, off.max()


def test_patterns_are_fixed_points_of_order_3_dynamics(vectors):
    for q, xi in enumerate(vectors):
        m = vectors @ xi  # overlaps m_p = xi^p . S with S = xi^q
        h = (vectors * (m**2)[:, None]).sum(axis=0)  # h_i = sum_p xi_i^p m_p^2
        assert np.array_equal(np.where(h >= 0, 1, -1), xi), q


STUDY_PREP = Preprocessing(threshold=125, resize="linear")  # the study's: a displayed image taken whole


@pytest.mark.parametrize("margin", [0.0, 0.005, 0.01, 0.02])
def test_only_the_wheel_is_a_fixed_point_of_order_2(scene, margin):
    # as the study's globe is the only one of its icons: each other icon's overlaps with the rest sum
    # above N - P (the units where it alone is ink pull it off itself), so a clean copy costs recall
    # work; with room to spare, so a slight zoom (a margin inside the screen) keeps it so
    names, vectors = pattern_vectors(scene, replace(STUDY_PREP, margin=margin))
    memory = HopfieldMemory(vectors, order=2, names=names)
    assert dict(zip(names, memory.fixed_points().tolist())) == {
        "heart": False, "house": False, "moon": False, "spiral": False, "wheel": True}
    overlaps = memory.overlap_matrix()
    sums = overlaps.sum(axis=1) - np.diag(overlaps)
    assert all(sums[q] > N - 5 + 100 for q in range(5) if names[q] != "wheel"), sums
    assert sums[names.index("wheel")] < N - 5 - 300, sums  # well clear of it: a fixed point


def test_the_spiral_has_the_study_web_stroke(scene):
    # the study's web, its thinnest strokes: 17 pixels of 512 across (twice the distance to the
    # nearest white on its ridges), one bit of 32x32; the spiral's are drawn as wide
    ink = (scene.memory["spiral"] == 0).astype(np.uint8)
    distance = cv2.distanceTransform(ink, cv2.DIST_L2, 5)
    ridge = (distance > 0) & (distance >= cv2.dilate(distance, np.ones((3, 3), np.uint8)))
    assert 16 <= np.median(2 * distance[ridge]) <= 18
    # at 32x32 most of its dark runs are a single bit wide
    bits = (to_bipolar(scene.memory["spiral"], STUDY_PREP) == 1).reshape(32, 32)
    runs = [len(run) for row in (*bits, *bits.T) for run in "".join("1" if b else "0" for b in row).split("0") if run]
    assert np.mean(np.array(runs) == 1) > 0.6


def test_noisy_cells_differ_from_their_source_by_their_rate_pixel_by_pixel(scene):
    for i in scene.variant_cells():
        cell = scene.cell(i)
        if cell.kind != "noisy":
            continue
        base = on_background(scene.memory[cell.pattern], cell.params.get("background", 255))
        changed = scene.images[i] != base
        # each channel is hit with probability rate, then turns white or black at even odds: a
        # pixel of a black-and-white icon keeps its gray only where no channel changed colour
        rate = cell.params["noise"]
        p = 1 - (1 - rate / 2) ** cell.params.get("channels", 1)
        n = changed.size
        assert abs(changed.sum() - p * n) <= 5 * np.sqrt(n * p * (1 - p)), (i, changed.mean(), p)
        # single pixels, not blocks: a changed pixel's right neighbour changed about as
        # often as any pixel did (in 16-pixel grains it would have 15 times in 16)
        right = changed[:, 1:][changed[:, :-1]].mean()
        assert right < changed.mean() + 0.05, (i, right, changed.mean())


def test_area_averaged_preprocessing_washes_pixel_noise_out(scene):
    # why the study's robot paid for noise and the area-averaging pipeline does not:
    # averaging 16x16 pixels per bit leaves light pixel noise on white without a trace
    for cell in scene.cells:
        if category(cell) == "light-noise":
            flipped = int((to_bipolar(scene.images[cell.id]) != to_bipolar(scene.memory[cell.pattern])).sum())
            assert flipped <= 0.01 * N, (cell.id, flipped)


def test_noise_bits_grow_with_the_rate(scene):
    source = scene.memory["heart"]
    clean = to_bipolar(source)
    flipped = []
    for rate in (0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35):
        noisy = salt_and_pepper(source, rate, np.random.default_rng(11), grain=16)
        flipped.append(int((to_bipolar(noisy) != clean).sum()))
    assert flipped == sorted(flipped) and flipped[0] < flipped[-1] / 3
    assert abs(flipped[-1] - 0.175 * N) < 50


def test_occluded_cells_lose_the_ink_under_their_boxes(scene):
    for i in scene.variant_cells():
        cell = scene.cell(i)
        if cell.kind != "occluded":
            continue
        source = scene.memory[cell.pattern]
        whitened = (source == 0) & (scene.images[i] == 255)
        expected = whitened.sum() / 256  # ink pixels per 16x16 bit
        flipped = int((to_bipolar(scene.images[i]) != to_bipolar(source)).sum())
        assert abs(flipped - expected) <= 0.25 * expected + 6, (i, flipped, expected)
        assert flipped >= 0.01 * N


def test_cell_images_differ_among_themselves(scene):
    assert len({img.tobytes() for img in scene.images}) == scene.n_cells


def test_cell_lookup(scene):
    assert scene.cell(13) == Cell(13, "stored", "moon", {})
    assert scene.cell(np.int64(2)).kind == "noisy"
    for bad in (20, -1, "3", True, 2.0):
        with pytest.raises(NotFound, match="cells are numbered 0..19"):
            scene.cell(bad)


# --- variants ---------------------------------------------------------------------------


def test_salt_and_pepper_is_pure_grained_and_seeded(scene):
    source = scene.memory["house"]
    before = source.copy()
    a = salt_and_pepper(source, 0.3, np.random.default_rng(5), grain=16)
    b = salt_and_pepper(source, 0.3, np.random.default_rng(5), grain=16)
    c = salt_and_pepper(source, 0.3, np.random.default_rng(6), grain=16)
    assert np.array_equal(source, before)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    changed = (a != source).reshape(32, 16, 32, 16).transpose(0, 2, 1, 3).reshape(32, 32, 256)
    # a grain changes as a whole, or (where the noise matched the colour already there) not at all
    solid_blocks = (source.reshape(32, 16, 32, 16).transpose(0, 2, 1, 3).reshape(32, 32, 256).std(axis=2) == 0)
    assert (changed[solid_blocks].all(axis=1) | ~changed[solid_blocks].any(axis=1)).all()
    assert np.array_equal(salt_and_pepper(source, 0.0, np.random.default_rng(1)), source)
    full = salt_and_pepper(source, 1.0, np.random.default_rng(1), grain=8)
    assert set(np.unique(full)) == {0, 255} and 0.4 < (full == 0).mean() < 0.6
    with pytest.raises(Invalid, match="within 0..1"):
        salt_and_pepper(source, 1.5, np.random.default_rng(1))
    with pytest.raises(Invalid, match="grain"):
        salt_and_pepper(source, 0.1, np.random.default_rng(1), grain=0)


def test_colour_noise_reads_back_as_gray(scene):
    source = scene.memory["house"]
    a = salt_and_pepper(source, 0.5, np.random.default_rng(5), channels=3)
    assert np.array_equal(a, salt_and_pepper(source, 0.5, np.random.default_rng(5), channels=3))
    assert set(np.unique(a)) == {0, 29, 76, 105, 149, 178, 225, 255}  # the 8 colours' luma
    # each channel keeps its colour with probability 1 - rate / 2: on white, 255 * 0.75 on average
    assert abs(a[source == 255].mean() - 191.25) < 1.0
    gray = np.full((64, 64), 120, np.uint8)  # a gray pixel is gray in every channel: untouched stays
    assert np.array_equal(salt_and_pepper(gray, 0.0, np.random.default_rng(1), channels=3), gray)
    for bad in (2, 0, True, 3.0):
        with pytest.raises(Invalid, match="channels"):
            salt_and_pepper(source, 0.1, np.random.default_rng(1), channels=bad)


def test_pixel_noise_is_the_default_grain(scene):
    source = scene.memory["house"]
    a = salt_and_pepper(source, 0.3, np.random.default_rng(5))
    assert np.array_equal(a, salt_and_pepper(source, 0.3, np.random.default_rng(5), grain=1))
    changed = a != source
    assert abs(changed.mean() - 0.15) < 0.01  # hit 0.3, half of those to the other colour


def test_on_background_turns_white_gray_and_keeps_black(scene):
    source = scene.memory["wheel"]
    gray = on_background(source, 170)
    assert set(np.unique(gray)) == {0, 170}
    assert np.array_equal(gray == 0, source == 0)
    assert np.array_equal(on_background(source, 255), source)
    for bad in (256, -1, 1.5, "170"):
        with pytest.raises(Invalid, match="background must be a gray level"):
            on_background(source, bad)


def test_occlude_paints_several_boxes(scene):
    source = scene.memory["heart"]
    out = occlude(source, [0.0, 0.0, 0.25, 0.25], [0.5, 0.5, 0.75, 1.0])
    assert (out[:128, :128] == 255).all() and (out[256:, 256:384] == 255).all()
    assert np.array_equal(out[128:256], source[128:256])
    with pytest.raises(Invalid, match="at least one box"):
        occlude(source)


def test_occlude_whitens_the_box_only(scene):
    source = scene.memory["spiral"]
    before = source.copy()
    out = occlude(source, [0.25, 0.5, 0.75, 1.0])
    assert np.array_equal(source, before)
    assert (out[256:, 128:384] == 255).all()
    mask = np.ones_like(source, dtype=bool)
    mask[256:, 128:384] = False
    assert np.array_equal(out[mask], source[mask])
    for bad in ([0.5, 0.0, 0.4, 1.0], [0, 0, 1.2, 1], [0, 0, 1], "box"):
        with pytest.raises(Invalid, match="occlusion box"):
            occlude(source, bad)


def test_make_variant_needs_its_params(scene):
    with pytest.raises(Invalid, match="missing seed"):
        make_variant(scene.memory["wheel"], "noisy", {"noise": 0.1})
    with pytest.raises(Invalid, match="box or boxes"):
        make_variant(scene.memory["wheel"], "occluded", {})
    with pytest.raises(Invalid, match="non-empty list"):
        make_variant(scene.memory["wheel"], "occluded", {"boxes": []})
    with pytest.raises(Invalid, match="kind 'blurred'"):
        make_variant(scene.memory["wheel"], "blurred", {})


def test_scene_checks_itself(scene):
    memory, images, cells = dict(scene.memory), list(scene.images), list(scene.cells)
    with pytest.raises(SceneError, match="needs 20 cells, got 19"):
        Scene(4, 5, cells[:19], memory, images)
    with pytest.raises(SceneError, match="cells\\[3\\] must be the Cell with id 3"):
        Scene(4, 5, cells[:3] + [cells[4]] + cells[4:], memory, images)
    with pytest.raises(SceneError, match="unknown pattern 'star'"):
        Scene(4, 5, [Cell(0, "stored", "star", {})] + cells[1:], memory, images)
    with pytest.raises(SceneError, match="not a plain file stem"):
        Scene(4, 5, cells, {**memory, "../evil": memory["wheel"]}, images)
    with pytest.raises(SceneError, match="cell 7 image must be a non-empty 2-D uint8"):
        Scene(4, 5, cells, memory, images[:7] + [images[7].astype(float)] + images[8:])
    with pytest.raises(SceneError, match="params may not use the keys"):
        Scene(4, 5, [Cell(0, "stored", "house", {"id": 3})] + cells[1:], memory, images)
    with pytest.raises(SceneError, match="rows must be a positive integer"):
        Scene(0, 5, cells, memory, images)


# --- scene folders ----------------------------------------------------------------------


@pytest.fixture
def saved(saved_scene):
    return saved_scene


def test_save_load_round_trip(saved, scene):
    assert sorted(p.name for p in saved.iterdir()) == ["cells", "layout.json", "memory"]
    assert len(list((saved / "cells").iterdir())) == 20
    loaded = load_scene(saved)
    assert loaded.fingerprint == scene.fingerprint
    assert loaded.layout() == scene.layout()
    assert loaded.pattern_names == scene.pattern_names
    assert loaded.cells == scene.cells
    assert all(np.array_equal(a, b) for a, b in zip(loaded.images, scene.images))


def test_save_refuses_to_overwrite(saved, scene, tmp_path):
    with pytest.raises(SceneError, match="not an empty folder"):
        save_scene(scene, saved)
    save_scene(scene, tmp_path)  # an empty folder is fine
    assert load_scene(tmp_path).fingerprint == scene.fingerprint


@pytest.fixture
def folder(scene_folder):
    return scene_folder


def test_other_kinds_and_differing_memory_sizes_load(folder):
    edit_layout(folder, lambda d: d["cells"].__setitem__(4, {"id": 4, "kind": "blurred", "pattern": "spiral", "sigma": 2}))
    small = np.full((200, 300), 255, np.uint8)
    small[50:150, 100:200] = 0
    (folder / "memory" / "house.png").write_bytes(encode_png(small))
    (folder / "memory" / ".DS_Store").write_bytes(b"junk")  # hidden files are ignored
    loaded = load_scene(folder)
    assert loaded.cell(4) == Cell(4, "blurred", "spiral", {"sigma": 2})
    assert 4 in loaded.variant_cells()
    assert loaded.memory["house"].shape == (200, 300)


def test_noisy_cells_without_a_level_load(folder, scene):
    # a folder written before the level existed: gray noise in coarse grains, one box, no level
    def older(doc):
        for entry in doc["cells"]:
            entry.pop("level", None)
            entry.pop("channels", None)
        doc["cells"][3] = {"id": 3, "kind": "occluded", "pattern": "moon", "box": [0.55, 0.0, 1.0, 1.0]}
        doc["cells"][2].update(grain=16, noise=0.35)

    edit_layout(folder, older)
    loaded = load_scene(folder)
    assert loaded.cell(2) == Cell(2, "noisy", "moon", {"noise": 0.35, "grain": 16, "seed": 2023})
    assert category(loaded.cell(2)) == "noisy" and category(loaded.cell(3)) == "occluded"
    assert loaded.stored_cells() == scene.stored_cells()
    source = loaded.memory["moon"]
    assert np.array_equal(make_variant(source, "occluded", loaded.cell(3).params), occlude(source, [0.55, 0.0, 1.0, 1.0]))


def test_a_noisy_level_must_be_known(folder):
    edit_layout(folder, lambda d: d["cells"][2].update(level="medium"))
    with pytest.raises(SceneError, match="level must be one of light, heavy"):
        load_scene(folder)
    assert NOISE_LEVELS == ("light", "heavy")


def test_shuffled_layout_loads_in_id_order(folder, scene):
    edit_layout(folder, lambda d: d["cells"].reverse())
    assert load_scene(folder).fingerprint == scene.fingerprint


HUGE_PNG = b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR\x00\x01\x00\x00\x00\x01\x00\x00\x08\x00\x00\x00\x00"


@pytest.mark.parametrize(
    "breakage, words",
    [
        (lambda f: (f / "layout.json").unlink(), "missing layout.json"),
        (lambda f: (f / "layout.json").write_text("{'rows': 4"), "layout.json: invalid JSON"),
        (lambda f: (f / "layout.json").write_text("[1, 2]"), "layout.json: must be a JSON object"),
        (lambda f: edit_layout(f, lambda d: d.pop("cols")), "layout.json: missing cols"),
        (lambda f: edit_layout(f, lambda d: d.update(rows=5)), "a 5x5 grid needs 25 cells, the layout lists 20"),
        (lambda f: edit_layout(f, lambda d: d.update(rows="4")), "rows must be a positive integer"),
        (lambda f: edit_layout(f, lambda d: d["cells"][7].update(id=3)), "cell id 3 appears twice"),
        (lambda f: edit_layout(f, lambda d: d["cells"][7].update(id=20)), "cell id 20 out of range (ids are 0..19)"),
        (lambda f: edit_layout(f, lambda d: d["cells"][7].update(id="7")), "cells[7] needs an integer id"),
        (lambda f: edit_layout(f, lambda d: d["cells"][7].update(kind=3)), "cell 7 needs a non-empty string 'kind'"),
        (lambda f: edit_layout(f, lambda d: d["cells"][7].pop("pattern")), "cell 7 needs a non-empty string 'pattern'"),
        (lambda f: edit_layout(f, lambda d: d["cells"][7].update(pattern="star")),
         "layout.json: cell 7 names unknown pattern 'star'"),
        (lambda f: (f / "cells" / "7.png").unlink(), "missing cells/7.png"),
        (lambda f: (f / "cells" / "20.png").write_bytes(b""), "cells/20.png: not a cell of the layout"),
        (lambda f: (f / "cells" / "3.png").write_text("hello"), "cells/3.png: not a PNG, JPEG or PNM"),
        (lambda f: (f / "cells" / "3.png").write_bytes((f / "cells" / "3.png").read_bytes()[:300]),
         "cells/3.png: image/png data could not be decoded"),
        (lambda f: (f / "memory" / "wheel.png").write_bytes(HUGE_PNG), "memory/wheel.png: image too large: 65536x65536"),
        (lambda f: (f / "memory" / "wheel.png").rename(f / "memory" / "a..b.png"), "pattern name 'a..b' is not a plain file stem"),
        (lambda f: (f / "memory" / "wheel.png").rename(f / "memory" / "wheel.jpg"), "memory/wheel.jpg: memory/ may only hold"),
        (lambda f: [p.unlink() for p in (f / "memory").iterdir()], "memory: no stored patterns"),
        (lambda f: shutil.rmtree(f / "memory"), "missing memory/ folder"),
        (lambda f: shutil.rmtree(f / "cells"), "missing cells/ folder"),
        (lambda f: shutil.rmtree(f), "not a scene folder"),
    ],
    ids=lambda v: v if isinstance(v, str) else "",
)
def test_broken_folders_are_refused_by_name(folder, breakage, words):
    breakage(folder)
    with pytest.raises(SceneError) as info:
        load_scene(folder)
    assert words in info.value.message
    assert str(folder) in info.value.message
    assert status_of(info.value) == 422
