"""The step's draws of the seed tree (``domain.step``), the values numpy's ``SeedSequence`` gives,
with the run's part of the hashing done once a run.

``SeedSequence(seed, spawn_key=(step, kind))`` hashes the seed's 32-bit words into a pool of four,
mixes the pool, then mixes in the spawn key's words; its state is then read off the pool. The first
two stages depend on the seed alone, and the hash constant they advance does not depend on the
data at all; so :func:`_seed_pool` holds them per seed and a draw pays the spawn key's mixing only.
The algorithm is numpy's own (``numpy/random/bit_generator.pyx``, stable since numpy 1.19);
tests/test_seeds.py pins every value to numpy's ``SeedSequence`` for seeds, steps and kinds of every
size. A step takes several draws, each a ``SeedSequence`` and its words; here they cost a fraction
of that (``bench/bench_step.py`` prints both).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.random.bit_generator import ISeedSequence

_MASK = 0xFFFFFFFF
_POOL = 4
_INIT_A, _MULT_A = 0x43B0D7E5, 0x931E8875
_INIT_B, _MULT_B = 0x8B51F9DD, 0x58F38DED
_MIX_L, _MIX_R = 0xCA01F9DD, 0x4973F715


def _uint32_words(n: int) -> list[int]:
    """An integer's 32-bit words, the least significant first (0 is one word), as numpy takes it."""
    if n < 0:
        raise ValueError(f"a seed must be a non-negative integer, not {n}")
    words = [n & _MASK]
    n >>= 32
    while n:
        words.append(n & _MASK)
        n >>= 32
    return words


def _hashmix(value: int, h: int) -> tuple[int, int]:
    """numpy's ``hashmix``: (the hashed value, the hash constant after)."""
    value ^= h
    h = (h * _MULT_A) & _MASK
    value = (value * h) & _MASK
    return value ^ (value >> 16), h


def _mix(x: int, y: int) -> int:
    """numpy's ``mix`` of two 32-bit words."""
    mixed = (_MIX_L * x - _MIX_R * y) & _MASK
    return mixed ^ (mixed >> 16)


def _mix_in(pool: list[int], words: list[int], h: int) -> int:
    """Mix each word into every pool word (numpy's last stage, in place); the hash constant after.

    Every draw runs it: :func:`_hashmix` and :func:`_mix` are written out here, their calls being
    a third of a draw's time."""
    for word in words:
        for dst in range(_POOL):
            value = word ^ h
            h = (h * _MULT_A) & _MASK
            value = (value * h) & _MASK
            value ^= value >> 16
            mixed = (_MIX_L * pool[dst] - _MIX_R * value) & _MASK
            pool[dst] = mixed ^ (mixed >> 16)
    return h


@lru_cache(maxsize=256)
def _seed_pool(seed: int) -> tuple[tuple[int, ...], int]:
    """(the pool, the hash constant) once a seed's words are hashed and mixed, for children of it
    (numpy pads the seed's words to the pool's size when a spawn key follows)."""
    words = _uint32_words(seed)
    words += [0] * (_POOL - len(words))
    h, pool = _INIT_A, []
    for word in words[:_POOL]:
        value, h = _hashmix(word, h)
        pool.append(value)
    for src in range(_POOL):
        for dst in range(_POOL):
            if src != dst:
                value, h = _hashmix(pool[src], h)
                pool[dst] = _mix(pool[dst], value)
    h = _mix_in(pool, words[_POOL:], h)
    return tuple(pool), h


def child_pool(seed: int, spawn_key: tuple[int, ...]) -> list[int]:
    """The pool of ``SeedSequence(seed, spawn_key=spawn_key)`` (a non-empty key)."""
    pool, h = _seed_pool(seed)
    pool = list(pool)
    words = []
    for key in spawn_key:
        words += _uint32_words(key)
    _mix_in(pool, words, h)
    return pool


def pool_words32(pool: list[int], n: int) -> list[int]:
    """The first ``n`` 32-bit words of ``generate_state`` of a sequence with this pool."""
    h, out = _INIT_B, []
    for i in range(n):
        value = pool[i % _POOL] ^ h
        h = (h * _MULT_B) & _MASK
        value = (value * h) & _MASK
        out.append(value ^ (value >> 16))
    return out


def pool_words64(pool: list[int], n: int) -> list[int]:
    """The first ``n`` words of ``generate_state(n, np.uint64)``: two 32-bit words each, the low first."""
    words = pool_words32(pool, 2 * n)
    return [low | high << 32 for low, high in zip(words[::2], words[1::2])]


class ChildSeed(ISeedSequence):
    """``SeedSequence(seed, spawn_key=spawn_key)`` for a bit generator's seeding (its state words)."""

    def __init__(self, seed: int, spawn_key: tuple[int, ...]) -> None:
        self.pool = child_pool(seed, spawn_key)

    def generate_state(self, n_words: int, dtype=np.uint32) -> np.ndarray:
        dtype = np.dtype(dtype)
        if dtype == np.uint32:
            return np.array(pool_words32(self.pool, n_words), dtype=np.uint32)
        if dtype == np.uint64:
            return np.array(pool_words64(self.pool, n_words), dtype=np.uint64)
        raise ValueError(f"only uint32 and uint64 states, not {dtype}")
