"""The step's draws (domain.seeds) are numpy's SeedSequence values, for seeds, steps and kinds of
every size: the seed tree's docs and every recorded run depend on it."""

import random

import numpy as np
import pytest

from domain import seeds
from domain.step import DRAWS, StepDraws, _word, draw_rng, draw_seed

_rng = random.Random(20261225)
SEEDS = [0, 1, 2**32 - 1, 2**32, 2**64 - 1, 2**96 + 5, 2**128 - 1, 2**128, 2**200 + 7] + [
    _rng.getrandbits(_rng.choice([8, 31, 32, 33, 63, 64, 100, 127, 129, 170])) for _ in range(120)
]
KEYS = [(0,), (0, 0), (1, 3), (499, 9), (2**32 - 1, 2), (2**32, 1), (2**70 + 1, 0), (3, 4, 5)]


@pytest.mark.parametrize("key", KEYS)
def test_a_childs_pool_and_state_are_numpys(key):
    for seed in SEEDS:
        reference = np.random.SeedSequence(seed, spawn_key=key)
        assert seeds.child_pool(seed, key) == reference.pool.tolist(), (seed, key)
        child = seeds.ChildSeed(seed, key)
        for n in (1, 4, 7):
            assert child.generate_state(n).tolist() == reference.generate_state(n).tolist()
            assert (child.generate_state(n, np.uint64).tolist()
                    == reference.generate_state(n, np.uint64).tolist())
        assert seeds.pool_words64(child.pool, 3) == reference.generate_state(3, np.uint64).tolist()


def test_a_generator_seeded_by_a_child_draws_as_numpys():
    for seed, step, kind in [(1, 0, 0), (12345678901, 37, 3), (2**63 + 11, 499, 9)]:
        ours = np.random.Generator(np.random.PCG64(seeds.ChildSeed(seed, (step, kind))))
        theirs = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=(step, kind))))
        assert ours.random(8).tolist() == theirs.random(8).tolist()
        assert ours.integers(0, 2**62, 8).tolist() == theirs.integers(0, 2**62, 8).tolist()


def test_every_draw_of_a_step_is_the_seed_trees():
    seed = 987654321
    for step in (0, 1, 250, 2**33):
        for what in DRAWS:
            reference = np.random.SeedSequence(seed, spawn_key=(step, DRAWS.index(what)))
            assert _word(seed, step, what) == int(reference.generate_state(1, np.uint64)[0])
            assert draw_seed(seed, step, what).generate_state(4).tolist() == reference.generate_state(4).tolist()
            assert (draw_rng(seed, step, what).random(3).tolist()
                    == np.random.Generator(np.random.PCG64(reference)).random(3).tolist())
    draws = StepDraws(seed, 7, 20)
    recall = np.random.SeedSequence(seed, spawn_key=(7, DRAWS.index("recall"))).generate_state(1, np.uint64)[0]
    assert draws.recall_seed == int(recall) >> 1


def test_a_negative_seed_and_a_state_of_another_type_are_refused():
    with pytest.raises(ValueError, match="non-negative"):
        seeds.child_pool(-1, (0, 0))
    with pytest.raises(ValueError, match="only uint32 and uint64"):
        seeds.ChildSeed(1, (0, 0)).generate_state(1, np.float64)
