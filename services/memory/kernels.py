"""numba kernels of the high-order Hopfield recall (the only compiled code).

The field is computed from the pattern overlaps ``m_p = xi^p . S`` instead of the
weight tensor (N^3 entries, a billion at N = 1024):

- order 3: ``h_i = sum_jk W_ijk S_j S_k = sum_p xi_i^p m_p^2``
- order 2: ``h_i = sum_j W_ij S_j = sum_p xi_i^p (m_p - xi_i^p S_i)`` (no self-coupling)

and ``m`` is updated on every flip (``m_p += 2 s_new xi_i^p``). The permutation
generator mirrors ``permutation.py`` bit for bit.

Speed notes (see bench/bench_hopfield.py): compiled without the GIL, so recalls in
threads (the service's thread pool) run in parallel; one kernel per order so the inner loop
has no branch on it; and before each permuted sweep a vectorised check of whether
the state is already a fixed point. A sweep that flips nothing does not depend on
the order the units are visited in, so the check gives the very same result as
running that last sweep unit by unit, at a fraction of the cost.
"""

from __future__ import annotations

import numpy as np
from numba import njit, uint64

_XS_MUL = uint64(0x2545F4914F6CDD1D)

#: returned as ``flips`` when the state holds a value other than +-1
BAD_VALUE = -1


@njit(cache=True, inline="always")
def _next(state):
    state ^= state >> uint64(12)
    state ^= state << uint64(25)
    state ^= state >> uint64(27)
    return state, state * _XS_MUL


@njit(cache=True, inline="always")
def splitmix64(seed):
    """permutation.splitmix64, compiled: a uint64 seed -> a non-zero generator state."""
    z = seed + uint64(0x9E3779B97F4A7C15)
    z = (z ^ (z >> uint64(30))) * uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> uint64(27))) * uint64(0x94D049BB133111EB)
    z ^= z >> uint64(31)
    return z if z != uint64(0) else uint64(0x9E3779B97F4A7C15)


@njit(cache=True, inline="always")
def _shuffle(order_buf, s):
    for i in range(order_buf.shape[0] - 1, 0, -1):
        s, out = _next(s)
        j = np.int64(((out >> uint64(32)) * uint64(i + 1)) >> uint64(32))
        tmp = order_buf[i]
        order_buf[i] = order_buf[j]
        order_buf[j] = tmp
    return s


@njit(cache=True, nogil=True)
def _overlaps(xi_by_pattern, state, overlaps):
    p_count, n = xi_by_pattern.shape
    for i in range(n):
        v = state[i]
        if v != 1 and v != -1:
            return False
    for p in range(p_count):
        acc = 0
        for i in range(n):
            acc += xi_by_pattern[p, i] * state[i]
        overlaps[p] = acc
    return True


@njit(cache=True, nogil=True)
def _is_fixed_point(xi_by_pattern, state, weights, field, self_coupling):
    """Vectorised: does every unit already agree with sgn(sum_p xi_i^p w_p - c S_i)?

    Order 3: w = m^2, c = 0; order 2: w = m, c = P (the removed self-coupling)."""
    p_count, n = xi_by_pattern.shape
    field[:] = 0
    for p in range(p_count):
        w = weights[p]
        for i in range(n):
            field[i] += xi_by_pattern[p, i] * w
    for i in range(n):
        if (1 if field[i] - self_coupling * state[i] >= 0 else -1) != state[i]:
            return False
    return True


@njit(cache=True, nogil=True)
def recall3(xi_by_unit, xi_by_pattern, start, seed, max_sweeps):
    """Order-3 dynamics from ``start`` (int8 (N,), not modified).

    Returns (state, overlaps, flips, sweeps, converged); flips is BAD_VALUE when
    ``start`` holds a value other than +-1. xi_by_unit: (N, P); xi_by_pattern: (P, N),
    the same patterns, both int32 when P * N^2 fits (SIMD-friendly: AVX2 has no 64-bit
    multiply), else int64; seed: uint64, spread by splitmix64 as in permutation.py.
    """
    n, p_count = xi_by_unit.shape
    state = start.copy()
    overlaps = np.empty(p_count, dtype=np.int64)
    if not _overlaps(xi_by_pattern, state, overlaps):
        return state, overlaps, BAD_VALUE, 0, False
    order_buf = np.arange(n)
    sq = (overlaps * overlaps).astype(xi_by_unit.dtype)
    field = np.empty(n, dtype=xi_by_unit.dtype)
    flips = 0
    sweeps = 0
    s = splitmix64(seed)
    while sweeps < max_sweeps:
        sweeps += 1
        if _is_fixed_point(xi_by_pattern, state, sq, field, 0):
            return state, overlaps, flips, sweeps, True
        s = _shuffle(order_buf, s)
        for k in range(n):
            i = order_buf[k]
            h = 0
            for p in range(p_count):
                h += xi_by_unit[i, p] * sq[p]
            new = 1 if h >= 0 else -1
            if new != state[i]:
                state[i] = new
                for p in range(p_count):
                    m = overlaps[p] + 2 * new * xi_by_unit[i, p]
                    overlaps[p] = m
                    sq[p] = m * m
                flips += 1
    return state, overlaps, flips, sweeps, False


@njit(cache=True, nogil=True)
def recall2(xi_by_unit, xi_by_pattern, start, seed, max_sweeps):
    """Order-2 twin of :func:`recall3` (classic Hopfield, no self-coupling)."""
    n, p_count = xi_by_unit.shape
    state = start.copy()
    overlaps = np.empty(p_count, dtype=np.int64)
    if not _overlaps(xi_by_pattern, state, overlaps):
        return state, overlaps, BAD_VALUE, 0, False
    order_buf = np.arange(n)
    field = np.empty(n, dtype=xi_by_unit.dtype)
    flips = 0
    sweeps = 0
    s = splitmix64(seed)
    while sweeps < max_sweeps:
        sweeps += 1
        if _is_fixed_point(xi_by_pattern, state, overlaps, field, p_count):
            return state, overlaps, flips, sweeps, True
        s = _shuffle(order_buf, s)
        for k in range(n):
            i = order_buf[k]
            old = state[i]
            h = 0
            for p in range(p_count):
                x = xi_by_unit[i, p]
                h += x * (overlaps[p] - x * old)
            new = 1 if h >= 0 else -1
            if new != old:
                state[i] = new
                for p in range(p_count):
                    overlaps[p] += 2 * new * xi_by_unit[i, p]
                flips += 1
    return state, overlaps, flips, sweeps, False
