"""The instructors' strategies as pure functions (no HTTP)."""

import numpy as np
import pytest
from instructor_scenes import DEFAULT, STORED, layout_of, rotated_scene

from domain.errors import Invalid
from services.common.http import status_of
from services.instructors.strategies import (
    STRATEGIES,
    NoCandidate,
    SceneView,
    advice_rng,
    degradation,
)
from services.screen.schemas import CellInfo, SceneLayout

VIEW = SceneView.of(layout_of(DEFAULT))
VARIANTS = set(range(20)) - STORED


def draws(name, n=600, seed=0, view=VIEW, **params):
    rng = np.random.default_rng(seed)
    return [STRATEGIES[name].choose(view, rng, **params) for _ in range(n)]


def test_the_view_knows_stored_variant_and_worst_cells():
    assert VIEW.n_cells == 20
    assert set(VIEW.stored) == STORED and set(VIEW.variants) == VARIANTS
    # the heavy noise (rate 0.35, cells 2, 5, 10, 12, 18) ties for the pool; light noise
    # (0.15) and the small occluding boxes (under 0.1 in all) overwrite less
    assert VIEW.worst == (2, 5, 10, 12, 18)


def test_reliable_suggests_every_stored_cell_and_nothing_else():
    assert set(draws("reliable")) == STORED


def test_less_reliable_suggests_every_variant_cell_and_no_stored_one():
    assert set(draws("less-reliable")) == VARIANTS


def test_random_covers_the_grid_uniformly():
    counts = np.bincount(draws("random", n=4000), minlength=20)
    assert counts.min() > 140 and counts.max() < 260  # 200 expected each


@pytest.mark.parametrize(("p", "share"), [(0.0, 0.0), (1.0, 1.0), (0.7, 0.7)])
def test_mixed_is_reliable_with_probability_p(p, share):
    picks = draws("mixed", n=3000, reliability=p)
    stored = np.mean([c in STORED for c in picks])
    assert abs(stored - share) < 0.03


def test_adversarial_picks_among_the_most_degraded():
    assert set(draws("adversarial")) == {2, 5, 10, 12, 18}


def test_ties_at_the_cut_all_join_the_adversarial_pool():
    cells = [CellInfo(id=0, kind="stored", pattern="a")] + [
        CellInfo(id=i, kind="noisy", pattern="a", noise=noise)
        for i, noise in enumerate([0.5, 0.2, 0.2, 0.2, 0.1], start=1)
    ]
    view = SceneView.of(SceneLayout(rows=2, cols=3, cells=cells, fingerprint="x", stored_cells=[0]))
    assert view.worst == (1, 2, 3, 4)


@pytest.mark.parametrize(
    ("cell", "score"),
    [
        (CellInfo(id=0, kind="noisy", pattern="a", noise=0.3), 0.3),
        (CellInfo(id=0, kind="occluded", pattern="a", box=[0.0, 0.5, 0.5, 1.0]), 0.25),
        (CellInfo(id=0, kind="occluded", pattern="a", boxes=[[0.0, 0.0, 0.1, 0.1], [0.5, 0.5, 0.7, 0.6]]), 0.03),
        (CellInfo(id=0, kind="occluded", pattern="a", box="garbled"), 0.0),
        (CellInfo(id=0, kind="noisy", pattern="a"), 0.0),
        (CellInfo(id=0, kind="blurred", pattern="a", sigma=3), 0.0),
    ],
)
def test_degradation_from_the_layout_params(cell, score):
    assert degradation(cell) == pytest.approx(score)


def test_a_custom_scene_moves_the_advice():
    view = SceneView.of(layout_of(rotated_scene(2)))
    assert set(draws("reliable", view=view)) == {(c + 2) % 20 for c in STORED}


def test_a_scene_without_stored_cells_has_no_reliable_advice():
    cells = [CellInfo(id=i, kind="noisy", pattern="a", noise=0.1) for i in range(2)]
    view = SceneView.of(SceneLayout(rows=1, cols=2, cells=cells, fingerprint="x", stored_cells=[]))
    with pytest.raises(NoCandidate, match="no cell with a clean stored pattern") as info:
        draws("reliable", n=1, view=view)
    assert status_of(info.value) == 409
    assert set(draws("less-reliable", view=view)) == {0, 1}


def test_params_are_bound_with_defaults_and_checked():
    mixed = STRATEGIES["mixed"]
    assert mixed.bind({"reliability": None}) == {"reliability": 0.5}
    assert mixed.bind({"reliability": "0.7"}) == {"reliability": 0.7}
    for raw, says in [("1.5", r"within \[0, 1\]"), ("-0.1", r"within \[0, 1\]"), ("nan", "within"), ("high", "a number")]:
        with pytest.raises(Invalid, match=says):
            mixed.bind({"reliability": raw})
    with pytest.raises(Invalid, match="'reliable' takes no parameter 'reliability'"):
        STRATEGIES["reliable"].bind({"reliability": "0.5"})


def test_seeded_advice_is_drawn_from_its_seed_alone():
    def stream(seed):
        return advice_rng(seed).integers(2**32, size=4).tolist()

    assert stream(7) == stream(7) == np.random.default_rng(7).integers(2**32, size=4).tolist()
    assert stream(8) != stream(7)
    for name in STRATEGIES:
        params = STRATEGIES[name].bind({})
        picks = {STRATEGIES[name].choose(VIEW, advice_rng(11), **params) for _ in range(5)}
        assert len(picks) == 1
