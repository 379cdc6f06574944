"""All of the memory service's compiled (numba) code: the high-order Hopfield recall
kernels, the study's energy rule (:func:`study_energy`) and the sub-pixel edge fit of a
located screen (:func:`edge_lines`, for ``preprocess.py``). Each has a plain-numpy twin in
``reference.py`` that tests pin it to.

Recall: the field is computed from the pattern overlaps ``m_p = xi^p . S`` instead of the
weight tensor (N^3 entries, a billion at N = 1024):

- order 3: ``h_i = sum_jk W_ijk S_j S_k = sum_p xi_i^p m_p^2``
- order 2: ``h_i = sum_j W_ij S_j = sum_p xi_i^p (m_p - xi_i^p S_i)`` (no self-coupling)

and ``m`` is updated on every flip (``m_p += 2 s_new xi_i^p``). The permutation
generator mirrors ``permutation.py`` bit for bit.

Recall speed notes (see bench/bench_hopfield.py): compiled without the GIL, so recalls in
threads (the service's thread pool) run in parallel; one kernel per order so the inner loop
has no branch on it; a unit's field a fixed-width (LANES) dot product, its patterns padded
with zeros; no permutation drawn for an input that is already a fixed point; and before
each permuted sweep a vectorised check of whether the state is already a fixed point.
A sweep that flips nothing does not depend on the order the units are visited in, so
the check gives the very same result as running that last sweep unit by unit, at a
fraction of the cost. Order 3 with at most 5 patterns (the built-in scene's) runs
:func:`recall3_classes`: a unit's flip read from a table of its pattern column's class,
remade after each flip, instead of a dot product per unit visited.
"""

from __future__ import annotations

import numpy as np
from numba import njit, uint64

_XS_MUL = uint64(0x2545F4914F6CDD1D)

#: returned as ``flips`` when the state holds a value other than +-1
BAD_VALUE = -1
#: a unit's pattern values are padded to a multiple of this many (8 int32: one AVX2 register)
LANES = 8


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
def _start(xi_by_pattern, state, overlaps):
    """The overlaps of ``state`` into ``overlaps[:P]`` (the padding lanes zeroed); False
    when ``state`` holds a value other than +-1. Branch-free loops: they vectorise."""
    p_count, n = xi_by_pattern.shape
    bad = 0
    for i in range(n):
        bad |= (np.int32(state[i]) + 1) & ~2  # 0 exactly for -1 and +1
    if bad != 0:
        return False
    overlaps[:] = 0
    for p in range(p_count):
        acc = 0
        for i in range(n):
            acc += xi_by_pattern[p, i] * state[i]
        overlaps[p] = acc
    return True


@njit(cache=True, nogil=True)
def _is_fixed_point(xi_by_pattern, state, weights, field, self_coupling, units):
    """Vectorised: does each of the first ``units`` units already agree with
    sgn(sum_p xi_i^p w_p - c S_i)?

    Order 3: w = m^2, c = 0; order 2: w = m, c = P (the removed self-coupling)."""
    p_count, n = xi_by_pattern.shape
    w = weights[0]
    for i in range(n):
        field[i] = xi_by_pattern[0, i] * w
    for p in range(1, p_count):
        w = weights[p]
        for i in range(n):
            field[i] += xi_by_pattern[p, i] * w
    wrong = 0
    for i in range(units):
        s = state[i]
        wrong += (field[i] - self_coupling * s >= 0) != (s > 0)
    return wrong == 0


#: units the first fixed-point test probes one by one before the vectorised check: a
#: noisy input shows a unit that would flip among them at once
PROBE_UNITS = 32


@njit(cache=True, inline="always")
def _flips_early(xi_by_unit, state, weights, self_coupling):
    """Whether one of the first PROBE_UNITS units disagrees with
    sgn(sum_p xi_i^p w_p - c S_i): then the state is no fixed point, and the full check
    (N fields) need not run."""
    n, lanes = xi_by_unit.shape
    blocks = lanes // LANES
    for i in range(min(PROBE_UNITS, n)):
        s = state[i]
        h = -self_coupling * s
        for block in range(blocks):
            b = block * LANES
            for lane in range(LANES):
                h += xi_by_unit[i, b + lane] * weights[b + lane]
        if (h >= 0) != (s > 0):
            return True
    return False


@njit(cache=True, inline="always")
def _flip3(xi_by_unit, i, new, m, sq, blocks):
    """Unit ``i`` flipped to ``new``: each overlap moves by 2 new xi_i, and its square with it."""
    two = 2 * new
    for block in range(blocks):
        b = block * LANES
        for lane in range(LANES):
            v = m[b + lane] + two * xi_by_unit[i, b + lane]
            m[b + lane] = v
            sq[b + lane] = v * v


@njit(cache=True, inline="always")
def _copy_overlaps(m, out):
    for p in range(out.shape[0]):
        out[p] = m[p]


@njit(cache=True, inline="always")
def _result_overlaps(m, p_count):
    out = np.empty(p_count, dtype=np.int64)
    for p in range(p_count):
        out[p] = m[p]
    return out


@njit(cache=True, nogil=True)
def recall3(xi_by_unit, xi_by_pattern, state, seed, max_sweeps, overlaps):
    """Order-3 dynamics from ``state`` (int8 (N,)), run in place: it ends as the fixed
    point reached (or the last state), and ``overlaps`` (int64 (P,)) as its overlaps.
    The caller allocates both, which costs less than boxing two arrays numba made.

    Returns (flips, sweeps, converged); flips is BAD_VALUE when ``state`` holds a value
    other than +-1 (then neither output is meaningful). xi_by_pattern: (P, N); xi_by_unit: (N, L), the
    same patterns unit-major with the columns padded by zeros to L, a multiple of LANES,
    so that a unit's field is a fixed-width dot product (one SIMD multiply at P <= 8).
    Both int32 whenever P * N^2 fits (AVX2 has no 64-bit multiply), else int64. seed:
    int64 or uint64, its 64 bits spread by splitmix64 as in permutation.py.
    """
    n, lanes = xi_by_unit.shape
    blocks = lanes // LANES  # loops over blocks of LANES: a constant-width inner loop vectorises
    m = np.empty(lanes, dtype=xi_by_unit.dtype)
    if not _start(xi_by_pattern, state, m):
        return BAD_VALUE, 0, False
    sq = m * m
    field = np.empty(n, dtype=xi_by_unit.dtype)
    order_buf = np.empty(0, dtype=np.int64)  # drawn into only when a sweep is needed
    flips = 0
    sweeps = 0
    s = splitmix64(uint64(seed))
    while sweeps < max_sweeps:
        sweeps += 1
        if (sweeps > 1 or not _flips_early(xi_by_unit, state, sq, 0)) and \
                _is_fixed_point(xi_by_pattern, state, sq, field, 0, n):
            _copy_overlaps(m, overlaps)
            return flips, sweeps, True
        if order_buf.shape[0] == 0:
            order_buf = np.arange(n)
        s = _shuffle(order_buf, s)
        for k in range(n):
            i = order_buf[k]
            h = 0
            for block in range(blocks):
                b = block * LANES
                for lane in range(LANES):
                    h += xi_by_unit[i, b + lane] * sq[b + lane]
            new = 1 if h >= 0 else -1
            if new != state[i]:
                state[i] = new
                _flip3(xi_by_unit, i, new, m, sq, blocks)
                flips += 1
    _copy_overlaps(m, overlaps)
    return flips, sweeps, False


#: the most patterns :func:`recall3_classes` takes: their columns fall in 2^5 = 32 classes
CLASS_PATTERNS = 5


@njit(cache=True, nogil=True)
def recall3_classes(classes, signs, steps, xi_by_pattern, state, seed, max_sweeps, overlaps):
    """:func:`recall3` for P <= CLASS_PATTERNS patterns, the same result at about 3/4 of its cost.

    With P <= 5 a unit's pattern column xi_i is one of 32 sign combinations (its class
    c_i, bit p set where xi_i^p = +1), and its field sum_p xi_i^p m_p^2 is that of its
    class. So a unit's *key* (its class, plus 32 when its state is +1) says whether it
    flips: ``flips[key]``, a table of 64 made from the 32 classes' fields after each flip
    (the overlaps and their squares kept in registers), instead of a dot product per unit
    visited. ``counts`` of units per key make the fixed-point test a look at 64 entries.
    The arithmetic is float32 and exact: every value is an integer below P * N^2 < 2^24
    (the caller checks).

    classes: uint8 (N,) the units' classes; signs: float32 (CLASS_PATTERNS, 32), +-1 the
    classes' pattern values; steps: float32 (64, CLASS_PATTERNS), what a flip into each key
    adds to the overlaps (2 s_new xi^p, 0 past P); xi_by_pattern: the patterns (P, N), int8
    (the overlaps' start reads a quarter of the bytes of int32). The rest as
    :func:`recall3`.
    """
    n = classes.shape[0]
    start = np.empty(LANES, dtype=np.int32)
    if not _start(xi_by_pattern, state, start):
        return BAD_VALUE, 0, False
    m0, m1, m2 = np.float32(start[0]), np.float32(start[1]), np.float32(start[2])
    m3, m4 = np.float32(start[3]), np.float32(start[4])
    keys = np.empty(n, dtype=np.uint8)
    for i in range(n):
        keys[i] = classes[i] | ((state[i] > 0) << 5)
    counts = np.zeros(64, dtype=np.int32)
    for i in range(n):
        counts[keys[i]] += 1
    flip = np.empty(64, dtype=np.bool_)
    _class_flips(signs, m0 * m0, m1 * m1, m2 * m2, m3 * m3, m4 * m4, flip)
    order_buf = np.empty(0, dtype=np.int64)
    flips = 0
    sweeps = 0
    converged = False
    s = splitmix64(uint64(seed))
    while sweeps < max_sweeps:
        sweeps += 1
        if _no_key_flips(flip, counts):
            converged = True
            break
        if order_buf.shape[0] == 0:
            order_buf = np.arange(n)
        s = _shuffle(order_buf, s)
        for k in range(n):
            i = order_buf[k]
            key = keys[i]
            if flip[key]:
                new_key = key ^ 32
                keys[i] = new_key
                counts[key] -= 1
                counts[new_key] += 1
                step = steps[new_key]
                m0 += step[0]
                m1 += step[1]
                m2 += step[2]
                m3 += step[3]
                m4 += step[4]
                _class_flips(signs, m0 * m0, m1 * m1, m2 * m2, m3 * m3, m4 * m4, flip)
                flips += 1
    for i in range(n):
        state[i] = 1 if keys[i] & 32 else -1
    m = (m0, m1, m2, m3, m4)
    for p in range(overlaps.shape[0]):
        overlaps[p] = np.int64(m[p])
    return flips, sweeps, converged


@njit(cache=True, inline="always")
def _class_flips(signs, w0, w1, w2, w3, w4, flip):
    """flip[key]: whether a unit of that key flips, its class's field sum_p xi^p w_p."""
    for c in range(32):
        h = (signs[0, c] * w0 + signs[1, c] * w1) + (signs[2, c] * w2 + signs[3, c] * w3) + signs[4, c] * w4
        flip[c] = h >= 0  # a unit at -1 goes to +1 (sgn 0 = +1)
        flip[32 + c] = h < 0  # a unit at +1 goes to -1


@njit(cache=True, inline="always")
def _no_key_flips(flip, counts):
    """Whether no unit would flip: no key that flips holds a unit. Branch-free."""
    any_flip = False
    for key in range(64):
        any_flip |= flip[key] & (counts[key] > 0)
    return not any_flip


@njit(cache=True, nogil=True)
def recall2(xi_by_unit, xi_by_pattern, state, seed, max_sweeps, overlaps):
    """Order-2 twin of :func:`recall3` (classic Hopfield, no self-coupling):
    ``h_i = sum_p xi_i^p m_p - P S_i``."""
    n, lanes = xi_by_unit.shape
    blocks = lanes // LANES  # loops over blocks of LANES: a constant-width inner loop vectorises
    p_count = xi_by_pattern.shape[0]
    m = np.empty(lanes, dtype=xi_by_unit.dtype)
    if not _start(xi_by_pattern, state, m):
        return BAD_VALUE, 0, False
    field = np.empty(n, dtype=xi_by_unit.dtype)
    order_buf = np.empty(0, dtype=np.int64)
    flips = 0
    sweeps = 0
    s = splitmix64(uint64(seed))
    while sweeps < max_sweeps:
        sweeps += 1
        if (sweeps > 1 or not _flips_early(xi_by_unit, state, m, p_count)) and \
                _is_fixed_point(xi_by_pattern, state, m, field, p_count, n):
            _copy_overlaps(m, overlaps)
            return flips, sweeps, True
        if order_buf.shape[0] == 0:
            order_buf = np.arange(n)
        s = _shuffle(order_buf, s)
        for k in range(n):
            i = order_buf[k]
            old = state[i]
            h = -p_count * old
            for block in range(blocks):
                b = block * LANES
                for lane in range(LANES):
                    h += xi_by_unit[i, b + lane] * m[b + lane]
            new = 1 if h >= 0 else -1
            if new != old:
                state[i] = new
                two = 2 * new
                for block in range(blocks):
                    b = block * LANES
                    for lane in range(LANES):
                        m[b + lane] += two * xi_by_unit[i, b + lane]
                flips += 1
    _copy_overlaps(m, overlaps)
    return flips, sweeps, False


@njit(cache=True, nogil=True)
def study_energy(xi_by_unit, xi_by_pattern, start, seed, order, window, max_iterations):
    """The study's energy rule (DESIGN, rule ``study``) from ``start`` (int8 (N,), not modified).

    One unit per iteration, drawn with replacement from 0..N-2 (the study's
    ``randint(N - 1)``: the last unit is never drawn) by the same generator as the
    permutations, set to the sign of its field (sgn(0) = +1; order 2 without
    self-coupling). The energy counts the iterations at which the updated unit differs
    from the input; the run stops after ``window`` (U) consecutive iterations in which the
    state differs from the input anywhere, or after ``max_iterations``. An input whose
    drawable units are all stable costs 0 (no iteration could change it).

    Returns (state, overlaps, energy, iterations, stopped), ``stopped`` False at the cap;
    energy is BAD_VALUE when ``start`` holds a value other than +-1. The pattern layouts
    are those of :func:`recall3`.
    """
    n, lanes = xi_by_unit.shape
    blocks = lanes // LANES  # loops over blocks of LANES: a constant-width inner loop vectorises
    p_count = xi_by_pattern.shape[0]
    state = start.copy()
    m = np.empty(lanes, dtype=xi_by_unit.dtype)
    if not _start(xi_by_pattern, state, m):
        return state, np.zeros(p_count, dtype=np.int64), BAD_VALUE, 0, False
    third = order == 3
    sq = m * m
    field = np.empty(n, dtype=xi_by_unit.dtype)
    if _is_fixed_point(xi_by_pattern, state, sq if third else m, field, 0 if third else p_count, n - 1):
        return state, _result_overlaps(m, p_count), 0, 0, True
    s = splitmix64(uint64(seed))
    drawable = uint64(n - 1)
    energy = 0
    away = 0  # units where the state differs from the input
    run = 0  # consecutive iterations with away > 0
    iterations = 0
    while iterations < max_iterations:
        iterations += 1
        s, out = _next(s)
        i = np.int64(((out >> uint64(32)) * drawable) >> uint64(32))
        old = state[i]
        h = 0 if third else -p_count * old
        for block in range(blocks):
            b = block * LANES
            for lane in range(LANES):
                h += xi_by_unit[i, b + lane] * (sq[b + lane] if third else m[b + lane])
        new = 1 if h >= 0 else -1
        if new != old:
            state[i] = new
            away += 1 if new != start[i] else -1
            _flip3(xi_by_unit, i, new, m, sq, blocks)
        if new != start[i]:
            energy += 1
        if away > 0:
            run += 1
            if run >= window:
                return state, _result_overlaps(m, p_count), energy, iterations, True
        else:
            run = 0
    return state, _result_overlaps(m, p_count), energy, iterations, False


@njit(cache=True, nogil=True)
def edge_lines(gray, quad, along, steps, min_step):
    """Each edge of ``quad`` re-fitted where the gray level crosses half-way from the
    surround to the screen along short profiles across it: ((start, end) points of each
    line), float64 (4, 2, 2).

    gray: uint8 (H, W); quad: (4, 2) corners running clockwise on screen; along: where
    the profiles cross each edge (0..1 from its first corner); steps: the samples of a
    profile, outward distances (pixels) from outside to inside; min_step: the least
    inside - outside gray step of a good profile. Profiles that do not cross from dark
    outside to bright inside (a dark grain at the screen's edge, a reflection, the frame's
    border) are left out; an edge with fewer than half its profiles good keeps its guess.
    Each edge is a line ``offset = a + b * t`` in its own frame (t along the edge guess
    from 0 to 1, offset outward from it), fitted by least squares, then again without the
    crossings more than a pixel inside the first fit: a dark grain only ever pulls a
    crossing into the screen. Compiled: one profile is a handful of numbers, which numpy
    would spend most of its time dispatching; a profile is sampled only up to its crossing.
    """
    n_profiles, n_steps = along.size, steps.size
    values = np.empty(n_steps)
    offset = np.empty(n_profiles)
    good = np.empty(n_profiles, dtype=np.bool_)
    lines = np.empty((4, 2, 2))
    for k in range(4):
        # np.float64, not float(): numba's float() of a float32 stays float32
        qx, qy = np.float64(quad[k, 0]), np.float64(quad[k, 1])
        ax, ay = np.float64(quad[(k + 1) % 4, 0]) - qx, np.float64(quad[(k + 1) % 4, 1]) - qy
        length = max(np.hypot(ax, ay), 1e-9)  # an edge of no length finds no profiles
        ox, oy = ay / length, -ax / length  # outward: the corners run clockwise on screen
        for p in range(n_profiles):
            x, y = qx + along[p] * ax, qy + along[p] * ay
            # the three samples at each end, then the walk in from outside to the middle
            for i in (0, 1, 2, n_steps - 3, n_steps - 2, n_steps - 1):
                values[i] = _bilinear(gray, x + steps[i] * ox, y + steps[i] * oy)
            outside = (values[0] + values[1] + values[2]) / 3.0
            inside = (values[-1] + values[-2] + values[-3]) / 3.0
            middle = 0.5 * (outside + inside)
            j = 0
            while j < n_steps:
                if 2 < j < n_steps - 3:
                    values[j] = _bilinear(gray, x + steps[j] * ox, y + steps[j] * oy)
                if values[j] >= middle:
                    break
                j += 1
            good[p] = inside - outside > min_step and 0 < j < n_steps
            if good[p]:
                frac = (middle - values[j - 1]) / max(values[j] - values[j - 1], 1e-3)
                offset[p] = steps[j - 1] + frac * (steps[j] - steps[j - 1])
        a, b = _fit_line(along, offset, good)
        dropped = False
        for p in range(n_profiles):
            if good[p] and offset[p] - (a + b * along[p]) < -1.0:
                good[p] = False
                dropped = True
        if dropped:
            a, b = _fit_line(along, offset, good)
        lines[k, 0, 0], lines[k, 0, 1] = qx + a * ox, qy + a * oy
        lines[k, 1, 0], lines[k, 1, 1] = qx + ax + (a + b) * ox, qy + ay + (a + b) * oy
    return lines


@njit(cache=True, inline="always")
def _bilinear(gray, x, y):
    """``gray`` at (x, y) (pixel centres at integers), bilinear, the border replicated."""
    h, w = gray.shape
    if 0.0 <= x < w - 1 and 0.0 <= y < h - 1:  # inside: no clamping, truncation is floor
        xa, ya = int(x), int(y)
        fx, fy = x - xa, y - ya
        xb, yb = xa + 1, ya + 1
    else:
        x0, y0 = int(np.floor(x)), int(np.floor(y))
        fx, fy = x - x0, y - y0
        xa, xb = min(max(x0, 0), w - 1), min(max(x0 + 1, 0), w - 1)
        ya, yb = min(max(y0, 0), h - 1), min(max(y0 + 1, 0), h - 1)
    top = gray[ya, xa] * (1.0 - fx) + gray[ya, xb] * fx
    bottom = gray[yb, xa] * (1.0 - fx) + gray[yb, xb] * fx
    return top * (1.0 - fy) + bottom * fy


@njit(cache=True, inline="always")
def _fit_line(along, offset, good):
    """Least-squares ``offset = a + b * t`` over the good profiles (t = ``along``): (a, b).

    With fewer than half the profiles good, the guess: the line half a pixel outside its
    boundary-pixel centres (a = 0.5, b = 0).
    """
    n = st = stt = so = sto = 0.0
    for p in range(along.size):
        if good[p]:
            t = along[p]
            n += 1.0
            st += t
            stt += t * t
            so += offset[p]
            sto += t * offset[p]
    if n < along.size // 2:
        return 0.5, 0.0
    b = (n * sto - st * so) / (n * stt - st * st)
    return (so - b * st) / n, b
