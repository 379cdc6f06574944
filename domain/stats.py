"""How sure the trust decision is: bootstrap intervals and a permutation test (pure, seeded)."""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

#: above this many splits the permutation test samples splits instead of listing them all
MAX_EXACT_SPLITS = 100_000


def std(values: np.ndarray, ddof: int) -> float:
    """The standard deviation of ``values`` with ``ddof``; 0 where there are too few values to
    have one (a sample std of one run), not a NaN that a report cannot print."""
    return float(values.std(ddof=ddof)) if values.size > ddof else 0.0


def bootstrap_ci(
    values: np.ndarray, rng: np.random.Generator, *, level: float = 0.95, resamples: int = 10_000
) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean of ``values``."""
    values = np.asarray(values, dtype=np.float64)
    if values.size == 0:
        raise ValueError("bootstrap of no values")
    idx = rng.integers(0, values.size, size=(resamples, values.size))
    means = values[idx].mean(axis=1)
    tail = (1.0 - level) / 2.0 * 100.0
    lo, hi = np.percentile(means, [tail, 100.0 - tail])
    return float(lo), float(hi)


@dataclass(frozen=True)
class PermutationResult:
    difference: float  # mean(a) - mean(b)
    p_value: float  # two-sided
    splits: int  # splits evaluated
    exact: bool  # every split of the pooled values was evaluated
    min_p_value: float  # the smallest p these group sizes allow (the observed split and its mirror)


def permutation_test(
    a: np.ndarray, b: np.ndarray, rng: np.random.Generator, *, resamples: int = MAX_EXACT_SPLITS
) -> PermutationResult:
    """Two-sided permutation test of ``mean(a) - mean(b)``.

    Exact (every way to split the pooled values into groups of the two sizes: 252 for
    5 vs 5) while that is at most MAX_EXACT_SPLITS, else ``resamples`` random splits.
    """
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    if a.size == 0 or b.size == 0:
        raise ValueError("permutation test needs values in both groups")
    pooled = np.concatenate([a, b])
    n, total = a.size, pooled.sum()
    observed = a.mean() - b.mean()
    n_splits = math.comb(pooled.size, n)
    if n_splits <= MAX_EXACT_SPLITS:
        groups = np.array(list(itertools.combinations(range(pooled.size), n)))
        exact = True
    else:
        groups = np.argsort(rng.random((resamples, pooled.size)), axis=1)[:, :n]
        exact = False
    sums = pooled[groups].sum(axis=1)
    diffs = sums / n - (total - sums) / b.size
    # a split as extreme as the observed one, allowing for float rounding of equal sums
    tol = 1e-9 * max(1.0, float(np.abs(pooled).max()))
    extreme = int(np.count_nonzero(np.abs(diffs) >= abs(observed) - tol))
    # sampled splits need not include the observed one: count it, so p is never 0
    p = extreme / len(groups) if exact else (extreme + 1) / (len(groups) + 1)
    min_p = min(1.0, (1 if a.size != b.size else 2) / n_splits)
    return PermutationResult(float(observed), p, len(groups), exact, min_p)
