"""The seeded permutation generator both recall paths share (and the unit draws of the
study's energy rule, from the same stream).

Each sweep visits the units in a fresh random order. numpy's Generator costs more
than the whole sweep of the fast kernel, so both the numba kernel and the numpy
reference draw their orders from this small generator (splitmix64 seeding,
xorshift64* stream, Fisher-Yates with a multiply-shift bound), which makes the two paths step for step equal.
This module is the plain-Python statement of it; ``kernels.py`` holds the compiled twin.
"""

from __future__ import annotations

MASK64 = (1 << 64) - 1


def splitmix64(seed: int) -> int:
    """Spread an arbitrary integer seed into a non-zero 64-bit generator state."""
    z = (seed + 0x9E3779B97F4A7C15) & MASK64
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & MASK64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & MASK64
    z ^= z >> 31
    return z or 0x9E3779B97F4A7C15


def xorshift64star(state: int) -> tuple[int, int]:
    """One step: (new state, 64-bit output)."""
    state ^= state >> 12
    state ^= (state << 25) & MASK64
    state ^= state >> 27
    return state, (state * 0x2545F4914F6CDD1D) & MASK64


def shuffle(order: list[int], state: int) -> int:
    """Fisher-Yates shuffle of ``order`` in place; returns the generator state after it."""
    for i in range(len(order) - 1, 0, -1):
        state, out = xorshift64star(state)
        j = ((out >> 32) * (i + 1)) >> 32  # Lemire's multiply-shift: no 64-bit division
        order[i], order[j] = order[j], order[i]
    return state


def draw_unit(state: int, bound: int) -> tuple[int, int]:
    """One unit drawn uniformly from 0..bound-1: (new state, unit)."""
    state, out = xorshift64star(state)
    return state, ((out >> 32) * bound) >> 32
