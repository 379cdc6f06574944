"""The study's energy rule: the compiled kernel pinned to the plain reference, and the
rule's own facts (DESIGN "Definitions", rule ``study``)."""

import numpy as np
import pytest
from hopfield_inputs import noisy, random_patterns

from services.memory.hopfield import HopfieldMemory, PatternError
from services.memory.reference import study_energy_reference


def study(xi, order, window, **kw):
    return HopfieldMemory(xi, order=order, energy="study", window=window, **kw)


@pytest.mark.parametrize("order", [2, 3])
@pytest.mark.parametrize("n,p,window", [(16, 3, 5), (64, 4, 40), (64, 11, 40), (1024, 5, 300)])
def test_kernel_equals_reference(order, n, p, window):
    rng = np.random.default_rng(1000 * order + n + p)
    xi = random_patterns(rng, p, n)
    seen = set()
    for trial in range(5 if n == 1024 else 12):
        start = noisy(rng, xi[trial % p], rate=[0.0, 0.05, 0.2, 0.35, 0.5][trial % 5])
        # the window rule, and the cap (2 sweeps' worth of iterations) cutting a run short
        for u, max_sweeps in ((window, 100), (4 * n, 2)):
            r = study(xi, order, u).recall(start, seed=trial, max_sweeps=max_sweeps)
            state, energy, iterations, stopped = study_energy_reference(
                xi, start, order=order, seed=trial, window=u, max_iterations=max_sweeps * n)
            assert np.array_equal(r.state, state)
            assert (r.energy, r.sweeps, r.converged) == (energy, -(-iterations // n), stopped)
            assert np.array_equal(r.overlaps, xi.astype(np.int64) @ state.astype(np.int64))
            seen.add((energy > 0, stopped))
    assert (True, True) in seen and (True, False) in seen  # both stops, with energy, pinned


@pytest.mark.parametrize("order", [2, 3])
def test_a_fixed_point_costs_nothing_and_draws_nothing(order):
    rng = np.random.default_rng(2)
    xi = random_patterns(rng, 3, 512)
    memory = study(xi, order, 2000)
    assert memory.fixed_points().all()
    for q in range(3):
        r = memory.recall(xi[q], seed=q)
        assert (r.energy, r.sweeps, r.converged) == (0, 0, True)
        assert np.array_equal(r.state, xi[q])


def test_the_last_unit_is_never_drawn():
    """An input unstable only in its last unit stays as it is (the study's randint(N - 1))."""
    xi = np.ones((1, 8), dtype=np.int8)
    start = xi[0].copy()
    start[-1] = -1  # every field is positive: only the last unit disagrees with its sign
    r = study(xi, 2, 10).recall(start, seed=1)
    assert r.energy == 0 and np.array_equal(r.state, start)
    ref = study_energy_reference(xi, start, order=2, seed=1, window=10)
    assert ref[1] == 0
    moved = start.copy()
    moved[0] = -1  # unit 0 is drawable: it moves back to +1 and the run is then on the input
    r = study(xi, 2, 10).recall(moved, seed=1)
    assert r.state[0] == 1 and r.state[-1] == -1


def test_energy_counts_iterations_away_from_the_input_not_flips():
    """Energy grows by one for every iteration that lands on a unit changed from the input,
    changed again or not: with the window as the only stop, E exceeds the flips."""
    rng = np.random.default_rng(3)
    xi = random_patterns(rng, 5, 1024)
    start = noisy(rng, xi[0], 0.2)
    flips = HopfieldMemory(xi, order=2).recall(start, seed=7)
    r = study(xi, 2, 3000).recall(start, seed=7)
    assert r.converged and r.overlaps[0] > int(xi[0].astype(np.int64) @ start)  # on its way to xi^0
    assert r.energy > flips.energy
    longer = study(xi, 2, 6000).recall(start, seed=7)
    assert longer.energy > r.energy  # once settled away from the input, each draw of a changed unit counts


def test_same_seed_same_energy_and_input_untouched():
    rng = np.random.default_rng(4)
    xi = random_patterns(rng, 5, 256)
    start = noisy(rng, xi[1], 0.3)
    before = start.copy()
    memory = study(xi, 2, 500)
    a, b = memory.recall(start, seed=11), memory.recall(start, seed=11)
    assert np.array_equal(a.state, b.state) and a.energy == b.energy
    assert np.array_equal(start, before)
    assert len({memory.recall(start, seed=s).energy for s in range(10)}) > 1  # a noisy measure


def test_bad_rule_arguments_are_refused():
    xi = np.ones((2, 8), dtype=np.int8)
    with pytest.raises(PatternError, match="energy rule"):
        HopfieldMemory(xi, energy="hops")
    with pytest.raises(PatternError, match="window"):
        HopfieldMemory(xi, energy="study", window=0)
    with pytest.raises(PatternError, match=r"\+1 and -1"):
        study(xi, 2, 5).recall(np.zeros(8, dtype=np.int8))
