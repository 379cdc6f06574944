"""The recall core: the numba path pinned to the numpy reference and to a dense W_ijk."""

import numpy as np
import pytest
from hopfield_inputs import noisy, random_patterns

from services.memory.hopfield import PREPARED_CACHE_SIZE, HopfieldMemory, PatternError, prepared, recall
from services.memory.permutation import shuffle, splitmix64
from services.memory.reference import recall_reference


@pytest.mark.parametrize("order", [2, 3])
@pytest.mark.parametrize("n,p", [(64, 3), (256, 4), (1024, 5)])
def test_fast_path_equals_reference(order, n, p):
    rng = np.random.default_rng(n * 10 + p + order)
    xi = random_patterns(rng, p, n)
    for trial in range(6):
        start = noisy(rng, xi[trial % p], rate=[0.0, 0.1, 0.2, 0.3, 0.45, 0.5][trial])
        fast = recall(xi, start, order=order, seed=trial)
        ref_state, flips, sweeps, converged = recall_reference(xi, start, order=order, seed=trial)
        assert np.array_equal(fast.state, ref_state)
        assert (fast.energy, fast.sweeps, fast.converged) == (flips, sweeps, converged)
        assert np.array_equal(fast.overlaps, xi.astype(np.int64) @ fast.state.astype(np.int64))


@pytest.mark.parametrize("order", [2, 3])
@pytest.mark.parametrize("p", [1, 8, 9, 17])
def test_fast_path_equals_reference_across_lane_padding(order, p):
    """Patterns padded to a multiple of the kernel's lanes: one, a full, and several blocks."""
    rng = np.random.default_rng(100 * p + order)
    xi = random_patterns(rng, p, 96)
    for trial in range(4):
        start = noisy(rng, xi[trial % p], rate=[0.05, 0.2, 0.35, 0.5][trial])
        fast = HopfieldMemory(xi, order=order).recall(start, seed=trial)
        ref_state, flips, sweeps, converged = recall_reference(xi, start, order=order, seed=trial)
        assert np.array_equal(fast.state, ref_state)
        assert (fast.energy, fast.sweeps, fast.converged) == (flips, sweeps, converged)
        assert np.array_equal(fast.overlaps, xi.astype(np.int64) @ fast.state.astype(np.int64))


def test_one_shot_reuses_the_memory_it_prepared_while_the_patterns_stay_the_same():
    rng = np.random.default_rng(23)
    xi = random_patterns(rng, 5, 256)
    first = prepared(xi, order=3)
    assert prepared(xi.copy(), order=3) is first  # same bytes, another array
    assert prepared(xi, order=2) is not first
    assert prepared(xi.astype(np.int16), order=3) is not first
    assert prepared(xi.reshape(10, 128), order=3) is not first
    # a pattern changed in place after a recall: the next recall sees the new values
    start = noisy(rng, xi[0], 0.2)
    before = recall(xi, start, seed=4)
    xi[0] = -xi[0]
    after = recall(xi, start, seed=4)
    ref_state, flips, sweeps, _ = recall_reference(xi, start, seed=4)
    assert np.array_equal(after.state, ref_state) and (after.energy, after.sweeps) == (flips, sweeps)
    assert not np.array_equal(after.state, before.state)
    # lists (no bytes of their own) and bad patterns go the same way as before
    assert np.array_equal(recall(xi.tolist(), start, seed=4).state, ref_state)
    with pytest.raises(PatternError, match=r"\+1 and -1"):
        recall(np.zeros((2, 8), dtype=np.int8), np.ones(8, dtype=np.int8))


def test_the_one_shot_cache_is_bounded():
    rng = np.random.default_rng(29)
    sets = [random_patterns(rng, 2, 64) for _ in range(PREPARED_CACHE_SIZE + 1)]
    first = prepared(sets[0])
    for xi in sets[1:]:
        prepared(xi)
    assert prepared(sets[-1]) is prepared(sets[-1])
    assert prepared(sets[0]) is not first  # dropped, least recently used


def dense_weights(xi, order):
    x = xi.astype(np.int64)
    if order == 3:
        return np.einsum("pi,pj,pk->ijk", x, x, x)
    w = np.einsum("pi,pj->ij", x, x)
    np.fill_diagonal(w, 0)
    return w


def dense_field(w, s, order):
    s = s.astype(np.int64)
    return np.einsum("ijk,j,k->i", w, s, s) if order == 3 else w @ s


def dense_recall(xi, state, order, seed, max_sweeps=100):
    """The study's equations literally: W built whole, fields from W, same visiting orders."""
    w = dense_weights(xi, order)
    s = state.astype(np.int64).copy()
    rng = splitmix64(seed)
    units = list(range(s.shape[0]))
    flips = sweeps = 0
    while sweeps < max_sweeps:
        rng = shuffle(units, rng)
        sweeps += 1
        changed = 0
        for i in units:
            new = 1 if dense_field(w, s, order)[i] >= 0 else -1
            if new != s[i]:
                s[i] = new
                changed += 1
        flips += changed
        if not changed:
            return s, flips, sweeps, True
    return s, flips, sweeps, False


@pytest.mark.parametrize("order", [2, 3])
def test_small_network_matches_dense_weight_tensor(order):
    rng = np.random.default_rng(7 + order)
    xi = random_patterns(rng, 3, 16)
    for seed in range(5):
        start = noisy(rng, xi[seed % 3], 0.3)
        # the overlap form of the field is the dense sum, unit for unit
        m = xi.astype(np.int64) @ start.astype(np.int64)
        x = xi.astype(np.int64)
        overlap_field = x.T @ (m * m) if order == 3 else x.T @ m - 3 * start
        assert np.array_equal(overlap_field, dense_field(dense_weights(xi, order), start, order))
        state, flips, sweeps, converged = dense_recall(xi, start, order, seed)
        fast = recall(xi, start, order=order, seed=seed)
        assert np.array_equal(fast.state, state)
        assert (fast.energy, fast.sweeps, fast.converged) == (flips, sweeps, converged)


@pytest.mark.parametrize("order", [2, 3])
def test_result_is_fixed_point_and_energy_bounds_changed_bits(order):
    rng = np.random.default_rng(11)
    xi = random_patterns(rng, 5, 512)
    mem = HopfieldMemory(xi, order=order)
    x = xi.astype(np.int64)
    for seed in range(20):
        start = noisy(rng, xi[seed % 5], rng.uniform(0, 0.5))
        r = mem.recall(start, seed=seed)
        assert r.converged
        s = r.state.astype(np.int64)
        m = x @ s
        h = x.T @ (m * m) if order == 3 else x.T @ m - 5 * s
        assert np.array_equal(np.where(h >= 0, 1, -1), s)
        changed = int(np.count_nonzero(r.state != start))
        assert r.energy >= changed
        assert (r.energy - changed) % 2 == 0


def test_same_seed_same_answer_and_inputs_untouched():
    rng = np.random.default_rng(3)
    xi = random_patterns(rng, 5, 1024)
    start = noisy(rng, xi[0], 0.45)
    xi_before, start_before = xi.copy(), start.copy()
    a = recall(xi, start, seed=42)
    b = recall(xi, start, seed=42)
    assert np.array_equal(a.state, b.state) and a.energy == b.energy and a.sweeps == b.sweeps
    assert np.array_equal(xi, xi_before) and np.array_equal(start, start_before)
    # from a state no pattern dominates, the visiting order decides where it settles
    undecided = random_patterns(rng, 1, 1024)[0]
    energies = {recall(xi, undecided, seed=s).energy for s in range(30)}
    assert len(energies) > 1


@pytest.mark.parametrize("order", [2, 3])
def test_stored_patterns_cost_nothing(order):
    rng = np.random.default_rng(5)
    xi = random_patterns(rng, 5, 1024)
    mem = HopfieldMemory(xi, order=order, names=list("abcde"))
    assert mem.fixed_points().all()
    for q in range(5):
        r = mem.recall(xi[q], seed=q)
        assert (r.energy, r.sweeps, r.converged) == (0, 1, True)
        assert r.relation(mem.names) == ("stored", "abcde"[q], 1.0, "abcde"[q])


def test_twenty_percent_noise_is_recalled_at_n_1024():
    rng = np.random.default_rng(9)
    xi = random_patterns(rng, 5, 1024)
    mem = HopfieldMemory(xi, names=list("abcde"))
    for trial in range(25):
        q = trial % 5
        start = noisy(rng, xi[q], 0.2)
        r = mem.recall(start, seed=trial)
        relation, name, overlap, _ = r.relation(mem.names)
        assert (relation, name, overlap) == ("stored", "abcde"[q], 1.0)
        # order 3 with well separated patterns: the cost is the Hamming distance
        assert r.energy == int(np.count_nonzero(start != xi[q]))


def test_inverse_under_order_two_and_not_under_order_three():
    rng = np.random.default_rng(13)
    xi = random_patterns(rng, 3, 256)
    inv = -xi[1]
    r2 = HopfieldMemory(xi, order=2).recall(inv)
    assert r2.relation()[0] == "inverse" and r2.energy == 0
    # odd order: m_p^2 forgets the sign, so an inverse is no fixed point and moves off
    r3 = HopfieldMemory(xi, order=3).recall(inv)
    assert r3.energy > 0 and r3.relation()[0] != "inverse"


def test_max_sweeps_bounds_the_work():
    rng = np.random.default_rng(17)
    xi = random_patterns(rng, 5, 1024)
    start = noisy(rng, xi[0], 0.3)
    r = recall(xi, start, max_sweeps=1)
    assert r.sweeps == 1 and not r.converged and r.energy > 0


@pytest.mark.parametrize(
    "patterns,state,message",
    [
        (np.ones((2, 8), dtype=np.int8), np.ones(7, dtype=np.int8), "shape"),
        (np.ones((2, 8), dtype=np.int8), np.zeros(8, dtype=np.int8), "+1 and -1"),
        (np.full((2, 8), 2, dtype=np.int8), np.ones(8, dtype=np.int8), "+1 and -1"),
        (np.ones(8, dtype=np.int8), np.ones(8, dtype=np.int8), "2-dimensional"),
    ],
)
def test_bad_input_is_refused_with_a_message(patterns, state, message):
    with pytest.raises(PatternError, match=message.replace("+", r"\+")):
        recall(patterns, state)


def test_unknown_order_is_refused():
    with pytest.raises(PatternError, match="order"):
        HopfieldMemory(np.ones((2, 8), dtype=np.int8), order=4)


@pytest.mark.parametrize("seed", [-1, 0, 2**63, 2**64 + 3, 123456789])
def test_any_integer_seed_gives_the_reference_orders(seed):
    """The compiled splitmix64 seeding equals permutation.py's for any Python integer."""
    rng = np.random.default_rng(2)
    xi = random_patterns(rng, 4, 128)
    start = noisy(rng, xi[0], 0.45)
    fast = recall(xi, start, seed=seed)
    state, flips, sweeps, converged = recall_reference(xi, start, seed=seed)
    assert np.array_equal(fast.state, state) and (fast.energy, fast.sweeps) == (flips, sweeps)
