"""The per-instructor figures: drawn over one shared frame, each is what a full draw of it makes."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.image import imread, imsave
from PIL import Image

from trustlab.analysis import figures
from trustlab.analysis.figures import _wrapped, cycle_text, render_all

PER_INSTRUCTOR = ("energy", "q", "final_states")


def _runs(make_run, name: str, n: int, seed: int) -> list:
    return [make_run(name, k, seed=seed + k, p_up=0.6, unvisited=(7,)) for k in range(n)]


@pytest.mark.parametrize("with_scene", [False, True], ids=["plain cells", "scene"])
def test_each_instructors_figure_is_what_a_full_draw_of_it_makes(make_run, tmp_path, monkeypatch, with_scene):
    """Drawn over the first instructor's frame, every figure is the one ``savefig`` draws whole."""
    stamp = figures._Sheet.save

    def beside_a_full_draw(sheet, path, title):
        figures.figure_title(sheet.fig, title)
        animated = sheet.fig.findobj(lambda a: a.get_animated())
        for artist in animated:  # a full draw of everything, marks and frame together
            artist.set_animated(False)
        sheet.fig.savefig(path.with_suffix(".full.png"), dpi=figures.DPI)
        for artist in animated:
            artist.set_animated(True)
        return stamp(sheet, path, title)

    monkeypatch.setattr(figures._Sheet, "save", beside_a_full_draw)
    scene = None
    if with_scene:
        scene = tmp_path / "scene.png"
        imsave(scene, np.random.default_rng(3).random((120, 150)), cmap="gray")
    names = ("random", "less-reliable", "reliable")
    runs = {name: _runs(make_run, name, 4, seed=10 * i) for i, name in enumerate(names)}
    drawn = render_all(runs, tmp_path / "figures", scene_png=scene)
    for kind in PER_INSTRUCTOR:
        for name in names:
            stamped = imread(drawn[kind][name])
            whole = imread(drawn[kind][name].with_suffix(".full.png"))[..., :3]  # savefig adds an alpha
            assert stamped.shape == whole.shape, (kind, name)
            differ = np.count_nonzero((stamped != whole).any(axis=-1))
            assert differ == 0, f"{kind} of {name}: {differ} pixels differ from a full draw"
    alone = render_all({"reliable": runs["reliable"]}, tmp_path / "alone", scene_png=scene)
    assert np.array_equal(imread(drawn["q"]["reliable"]), imread(alone["q"]["reliable"]))  # nothing left over


def test_instructors_with_other_numbers_of_runs_get_a_layout_of_their_own(make_run, tmp_path):
    runs = {"random": _runs(make_run, "random", 2, seed=1), "reliable": _runs(make_run, "reliable", 5, seed=9)}
    figures = render_all(runs, tmp_path / "both")
    alone = render_all({"reliable": runs["reliable"]}, tmp_path / "alone")
    for kind in PER_INSTRUCTOR:
        two, five = imread(figures[kind]["random"]), imread(figures[kind]["reliable"])
        assert two.shape[0] < five.shape[0], kind  # one row of panels against two
    assert np.array_equal(imread(figures["q"]["reliable"]), imread(alone["q"]["reliable"]))


def test_the_q_colour_scale_is_each_instructors_own(make_run, tmp_path):
    low = _runs(make_run, "random", 3, seed=1)
    high = _runs(make_run, "reliable", 3, seed=1)  # the same Q matrices, 4 times larger (exactly)
    for r in high:
        r.q = r.q * 4.0
    figures = render_all({"random": low, "reliable": high}, tmp_path)
    a, b = imread(figures["q"]["random"]), imread(figures["q"]["reliable"])
    right = slice(int(a.shape[1] * 0.9), None)  # the colorbar's ticks and label
    assert not np.array_equal(a[:, right], b[:, right])
    panels = slice(0, int(a.shape[1] * 0.85))  # same colours on their own scales; only the titles differ
    rows = slice(int(a.shape[0] * 0.15), None)
    assert np.array_equal(a[rows, panels], b[rows, panels])


def test_the_pngs_are_whole_rgb_images(analyzed):
    _, out, _ = analyzed
    pngs = sorted((out / "figures").glob("*.png"))
    assert len(pngs) == 13
    for png in pngs:
        with Image.open(png) as image:
            image.load()  # decodes every row: the checksums and the zlib stream are whole
            assert image.mode == "RGB" and image.width > 600, png.name


def test_long_cycle_titles_wrap_between_cycles():
    text = cycle_text([[s] for s in range(20)] + [[20, 21, 22]], stored=[0, 1])
    lines = _wrapped(text, width=30).split("\n")
    assert len(lines) > 3 and all(len(line) <= 30 for line in lines)
    assert all(line.endswith(";") for line in lines[:-1])
    assert " ".join(lines) == text
    assert _wrapped("0* ⟲; 11* ⟲") == "0* ⟲; 11* ⟲"
