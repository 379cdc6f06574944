"""Plain-numpy reference of the recall dynamics: the oracle the numba kernel is pinned to.

Same dynamics, same permutations, written to be obviously right rather than fast:
a Python loop over units, numpy for each unit's field, overlaps updated on each flip.
"""

from __future__ import annotations

import numpy as np

from .permutation import shuffle, splitmix64


def recall_reference(patterns: np.ndarray, state: np.ndarray, *, order: int = 3, seed: int = 0,
                     max_sweeps: int = 100) -> tuple[np.ndarray, int, int, bool]:
    """Returns (final state, flips, sweeps, converged); inputs are not modified."""
    xi = np.asarray(patterns, dtype=np.int64)
    s = np.array(state, dtype=np.int64)
    m = xi @ s
    n = s.shape[0]
    rng = splitmix64(seed)
    units = list(range(n))
    flips = sweeps = 0
    converged = False
    while sweeps < max_sweeps:
        rng = shuffle(units, rng)
        sweeps += 1
        changed = 0
        for i in units:
            column = xi[:, i]
            if order == 3:
                h = int(column @ (m * m))
            else:
                h = int(column @ (m - column * s[i]))
            new = 1 if h >= 0 else -1
            if new != s[i]:
                s[i] = new
                m += 2 * new * column
                changed += 1
        flips += changed
        if changed == 0:
            converged = True
            break
    return s.astype(np.int8), flips, sweeps, converged
