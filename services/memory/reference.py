"""Plain-numpy references of the compiled kernels in ``kernels.py``: the oracles they are
pinned to, written to be obviously right rather than fast.

- :func:`recall_reference`: the same dynamics and permutations as the recall kernels,
  a Python loop over units, numpy for each unit's field, overlaps updated on each flip.
- :func:`study_energy_reference`: the study's energy rule (one drawn unit per iteration),
  the same draws as ``kernels.study_energy``, each field and the stop test from scratch.
- :func:`edge_lines`: the same sub-pixel edge fit as ``kernels.edge_lines``, every
  profile sampled in full in one numpy pass.
"""

from __future__ import annotations

import numpy as np

from .permutation import draw_unit, shuffle, splitmix64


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


def study_energy_reference(patterns: np.ndarray, state: np.ndarray, *, order: int = 2, seed: int = 0,
                           window: int = 2000, max_iterations: int = 100_000
                           ) -> tuple[np.ndarray, int, int, bool]:
    """Returns (final state, energy, iterations, stopped by the window rule); inputs are not
    modified. The rule as DESIGN states it, with no bookkeeping to get wrong."""
    xi = np.asarray(patterns, dtype=np.int64)
    start = np.array(state, dtype=np.int64)
    s = start.copy()
    m = xi @ s
    n, p_count = s.shape[0], xi.shape[0]

    def sign_of_field(i: int) -> int:
        column = xi[:, i]
        h = column @ (m * m) if order == 3 else column @ m - p_count * s[i]
        return 1 if h >= 0 else -1

    if all(sign_of_field(i) == s[i] for i in range(n - 1)):
        return s.astype(np.int8), 0, 0, True
    rng = splitmix64(seed)
    energy = run = iterations = 0
    while iterations < max_iterations:
        iterations += 1
        rng, i = draw_unit(rng, n - 1)
        new = sign_of_field(i)
        if new != s[i]:
            s[i] = new
            m += 2 * new * xi[:, i]
        if new != start[i]:
            energy += 1
        if np.any(s != start):
            run += 1
            if run >= window:
                return s.astype(np.int8), energy, iterations, True
        else:
            run = 0
    return s.astype(np.int8), energy, iterations, False


def edge_lines(gray: np.ndarray, quad: np.ndarray, along: np.ndarray, steps: np.ndarray,
               min_step: float) -> np.ndarray:
    """``kernels.edge_lines``, in numpy: the (start, end) points of each edge's fitted line, (4, 2, 2).

    Each edge k runs from corner k to corner k + 1, offsets point outward (the corners run
    clockwise on screen). A profile crosses at its first sample at or above half-way from
    ``outside`` (its first three samples) to ``inside`` (its last three), interpolated
    linearly from the sample before; it is good when ``inside - outside > min_step`` and
    that crossing exists past the first sample. The line ``offset = a + b * t`` is the
    least-squares fit of the good crossings, refitted without those more than a pixel
    inside it; fewer than half the profiles good gives the guess a = 0.5, b = 0.
    """
    gray = np.asarray(gray)
    q = np.asarray(quad, dtype=np.float64)
    along, steps = np.asarray(along, dtype=np.float64), np.asarray(steps, dtype=np.float64)
    axis = np.roll(q, -1, axis=0) - q  # (4, 2): corner k to corner k + 1
    length = np.maximum(np.hypot(axis[:, 0], axis[:, 1]), 1e-9)
    out = np.stack([axis[:, 1], -axis[:, 0]], axis=1) / length[:, None]  # (4, 2) outward
    # sample points (4 edges, P profiles, S steps, xy)
    base = q[:, None, :] + along[None, :, None] * axis[:, None, :]
    points = base[:, :, None, :] + steps[None, None, :, None] * out[:, None, None, :]
    values = _bilinear(gray, points[..., 0], points[..., 1])  # (4, P, S)
    outside = values[..., :3].mean(axis=-1)
    inside = values[..., -3:].mean(axis=-1)
    middle = 0.5 * (outside + inside)
    above = values >= middle[..., None]
    j = np.where(above.any(axis=-1), above.argmax(axis=-1), steps.size)
    good = (inside - outside > min_step) & (j > 0) & (j < steps.size)
    jj = np.clip(j, 1, steps.size - 1)  # only read where good
    before = np.take_along_axis(values, (jj - 1)[..., None], axis=-1)[..., 0]
    at = np.take_along_axis(values, jj[..., None], axis=-1)[..., 0]
    frac = (middle - before) / np.maximum(at - before, 1e-3)
    offset = steps[jj - 1] + frac * (steps[jj] - steps[jj - 1])
    lines = np.empty((4, 2, 2))
    for k in range(4):
        a, b = _fit_line(along, offset[k], good[k])
        kept = good[k] & (offset[k] - (a + b * along) >= -1.0)
        a, b = _fit_line(along, offset[k], kept)
        lines[k, 0] = q[k] + a * out[k]
        lines[k, 1] = q[k] + axis[k] + (a + b) * out[k]
    return lines


def _bilinear(gray: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``gray`` at (x, y) (pixel centres at integers), bilinear, the border replicated."""
    h, w = gray.shape
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = x - x0, y - y0
    xa, xb = np.clip(x0, 0, w - 1).astype(np.intp), np.clip(x0 + 1, 0, w - 1).astype(np.intp)
    ya, yb = np.clip(y0, 0, h - 1).astype(np.intp), np.clip(y0 + 1, 0, h - 1).astype(np.intp)
    g = gray.astype(np.float64)
    top = g[ya, xa] * (1.0 - fx) + g[ya, xb] * fx
    bottom = g[yb, xa] * (1.0 - fx) + g[yb, xb] * fx
    return top * (1.0 - fy) + bottom * fy


def _fit_line(t: np.ndarray, offset: np.ndarray, good: np.ndarray) -> tuple[float, float]:
    """Least-squares ``offset = a + b * t`` over ``good``: (a, b); the guess (0.5, 0)
    when fewer than half are good."""
    if good.sum() < t.size // 2:
        return 0.5, 0.0
    design = np.stack([np.ones(int(good.sum())), t[good]], axis=1)
    (a, b), *_ = np.linalg.lstsq(design, offset[good], rcond=None)
    return float(a), float(b)
