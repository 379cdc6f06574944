"""Random stored patterns and noisy copies of them, for the recall tests."""

import numpy as np


def random_patterns(rng, p, n):
    return rng.choice(np.array([-1, 1], dtype=np.int8), size=(p, n))


def noisy(rng, pattern, rate):
    s = pattern.copy()
    s[rng.random(s.shape[0]) < rate] *= -1
    return s
