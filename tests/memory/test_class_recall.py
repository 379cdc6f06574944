"""The order-3 recall of few patterns through the units' classes (kernels.recall3_classes),
pinned to the numpy reference and to the general kernel, max_sweeps cut short included."""

import numpy as np
import pytest
from hopfield_inputs import noisy, random_patterns

from services.memory import kernels
from services.memory.hopfield import HopfieldMemory
from services.memory.reference import recall_reference


@pytest.mark.parametrize("p", [1, 2, 3, 4, 5])
@pytest.mark.parametrize("n", [64, 1024])
def test_class_path_equals_reference_and_general_kernel(p, n):
    rng = np.random.default_rng(100 * p + n)
    xi = random_patterns(rng, p, n)
    memory = HopfieldMemory(xi, order=3)
    assert memory._classes is not None  # the class path is the one under test
    for trial, rate in enumerate((0.0, 0.1, 0.2, 0.4, 0.5)):
        start = noisy(rng, xi[trial % p], rate)
        for max_sweeps in (1, 2, 100):
            got = memory.recall(start, seed=trial, max_sweeps=max_sweeps)
            state, flips, sweeps, converged = recall_reference(xi, start, order=3, seed=trial,
                                                               max_sweeps=max_sweeps)
            assert np.array_equal(got.state, state)
            assert (got.energy, got.sweeps, got.converged) == (flips, sweeps, converged)
            assert np.array_equal(got.overlaps, xi.astype(np.int64) @ state.astype(np.int64))
            general = start.copy()
            overlaps = np.empty(p, dtype=np.int64)
            assert kernels.recall3(memory._xi, memory._xi_pn, general, trial, max_sweeps, overlaps) == \
                (flips, sweeps, converged)
            assert np.array_equal(general, state) and np.array_equal(overlaps, got.overlaps)


def test_class_path_only_where_its_float_sums_are_exact():
    rng = np.random.default_rng(7)
    assert HopfieldMemory(random_patterns(rng, 6, 64), order=3)._classes is None  # 64 classes
    assert HopfieldMemory(random_patterns(rng, 5, 2048), order=3)._classes is None  # 5 * 2048^2 >= 2^24
    assert HopfieldMemory(random_patterns(rng, 5, 64), order=2)._classes is None


def test_class_path_refuses_values_other_than_plus_minus_one():
    xi = random_patterns(np.random.default_rng(3), 5, 64)
    state = xi[0].copy()
    state[5] = 0
    overlaps = np.empty(5, dtype=np.int64)
    memory = HopfieldMemory(xi, order=3)
    assert kernels.recall3_classes(memory._classes, memory._signs, memory._steps, memory.patterns, state, 0, 100,
                                   overlaps)[0] == kernels.BAD_VALUE
