"""High-order Hopfield auto-associative memory: the robot's visual recall and its energy.

``recall(patterns, state)`` runs the asynchronous dynamics of the study (Eq. 1-2,
order 3 by default, order 2 available) from a perceived bipolar pattern to a fixed
point. The *energy* of the perception is the number of unit flips on the way (rule
``flips``); rule ``study`` is the study's own: one drawn unit per iteration, counting the
iterations at which the updated unit differs from the input (``kernels.study_energy``).

For repeated recalls against one set of patterns build a :class:`HopfieldMemory`
once: it validates and lays the patterns out for the kernel a single time. ``recall``
keeps the last few memories it prepared, keyed by the patterns' bytes, so that calling
it again with the same patterns costs what the prepared path does.
"""

from __future__ import annotations

from functools import lru_cache
from typing import NamedTuple

import numpy as np

from domain.errors import Invalid

from .kernels import BAD_VALUE, CLASS_PATTERNS, LANES, recall2, recall3, recall3_classes, study_energy
from .permutation import MASK64

ORDERS = (2, 3)
ENERGY_RULES = ("flips", "study")
DEFAULT_MAX_SWEEPS = 100
#: U of the study's rule: it stops after this many consecutive iterations away from the input
#: (not published; the study's recorded energies imply at least ~1700)
DEFAULT_WINDOW = 2000
#: memories ``recall`` keeps prepared (least recently used dropped first)
PREPARED_CACHE_SIZE = 16


class PatternError(Invalid, ValueError):
    """Patterns or a state that the memory cannot take (shape, values); a ValueError too, as
    numpy's own argument errors are."""


class RecallResult(NamedTuple):
    """A recall's outcome (a named tuple: immutable, and cheaper to make than a frozen
    dataclass, which counts at the scale of a recall)."""

    state: np.ndarray  #: the fixed point reached (or the last state), int8 (N,)
    #: the cost of the recall by the energy rule (flips: units flipped; study: iterations differing from the input)
    energy: int
    sweeps: int  #: sweeps run, the last one flipping nothing when converged
    converged: bool  #: whether a fixed point was reached within max_sweeps
    overlaps: np.ndarray  #: m_p = xi^p . state at the end, int64 (P,)

    def relation(self, names: list[str] | None = None) -> tuple[str, str | None, float, str | None]:
        """What the state settled on: (relation, recalled name or None, overlap, nearest name).

        ``stored`` when it equals a stored pattern, ``inverse`` when it equals one's
        negation, else ``mixture``. The overlap is the signed normalised overlap
        ``m_p / N`` with the nearest pattern (largest |m_p|).
        """
        n = self.state.shape[0]
        nearest = int(np.argmax(np.abs(self.overlaps)))
        m = int(self.overlaps[nearest])
        name = names[nearest] if names else str(nearest)
        if m == n:
            return "stored", name, 1.0, name
        if m == -n:
            return "inverse", name, -1.0, name
        return "mixture", None, m / n, name


_INT64_MIN, _INT64_MAX = -(1 << 63), (1 << 63) - 1
#: a RecallResult from its five fields without the named tuple's Python-level __new__
_new_result = tuple.__new__


def _low_bits(seed) -> int:
    """Any integer seed's low 64 bits as an int64: what the kernels take (no numpy scalar)."""
    bits = int(seed) & MASK64
    return bits - (1 << 64) if bits >> 63 else bits


def _as_bipolar(array, what: str, ndim: int) -> np.ndarray:
    a = np.asarray(array)
    if a.ndim != ndim:
        raise PatternError(f"{what} must be {ndim}-dimensional, got shape {a.shape}")
    if a.size == 0:
        raise PatternError(f"{what} is empty")
    if not np.all((a == 1) | (a == -1)):
        raise PatternError(f"{what} must hold only +1 and -1")
    return a.astype(np.int8, copy=False)


class HopfieldMemory:
    """Stored patterns prepared once for the kernel, with the energy rule recalls use.

    Rule ``study``: ``window`` is its U; its cap is ``max_sweeps`` sweeps' worth of unit
    updates (max_sweeps * N iterations), and a result's ``sweeps`` the iterations run in
    those units (rounded up), ``converged`` whether the window rule stopped it.
    """

    def __init__(self, patterns, *, order: int = 3, names: list[str] | None = None,
                 energy: str = "flips", window: int = DEFAULT_WINDOW) -> None:
        if order not in ORDERS:
            raise PatternError(f"order must be one of {ORDERS}, got {order}")
        if energy not in ENERGY_RULES:
            raise PatternError(f"energy rule must be one of {ENERGY_RULES}, got {energy!r}")
        if not isinstance(window, int) or window < 1:
            raise PatternError(f"the study rule's window must be a positive integer, got {window!r}")
        xi = _as_bipolar(patterns, "patterns", 2)
        if names is not None and len(names) != xi.shape[0]:
            raise PatternError(f"{len(names)} names for {xi.shape[0]} patterns")
        if energy == "study" and xi.shape[1] < 2:
            raise PatternError("the study rule draws from units 0..N-2: it needs N >= 2")
        self.order = order
        self.energy = energy
        self.window = window
        self.patterns = xi.copy()
        self.patterns.flags.writeable = False
        self.names = list(names) if names is not None else [str(i) for i in range(xi.shape[0])]
        # int32 whenever the largest field, P * N^2, cannot overflow it
        p_count, n = xi.shape
        dtype = np.int32 if p_count * n**2 < 2**31 else np.int64
        lanes = -(-p_count // LANES) * LANES
        self._xi = np.zeros((n, lanes), dtype=dtype)  # (N, L) unit-major, zero padded
        self._xi[:, :p_count] = xi.T
        self._xi_pn = np.ascontiguousarray(xi, dtype=dtype)  # (P, N)
        self._kernel = recall3 if order == 3 else recall2
        # order 3 with few patterns: the units' classes (kernels.recall3_classes), whose
        # float32 sums are exact while P * N^2 < 2^24
        self._classes = None
        if order == 3 and p_count <= CLASS_PATTERNS and p_count * n**2 < 2**24:
            self._classes, self._signs, self._steps = _class_tables(xi)
        self._study = energy == "study"
        self._shape = (n,)
        self._count = p_count

    @property
    def n(self) -> int:
        return self.patterns.shape[1]

    @property
    def count(self) -> int:
        return self.patterns.shape[0]

    def recall(self, state, *, seed: int = 0, max_sweeps: int = DEFAULT_MAX_SWEEPS) -> RecallResult:
        final = np.array(state, dtype=np.int8)  # the kernel runs on this copy, in place
        if final.shape != self._shape:
            raise PatternError(f"state must have shape ({self._shape[0]},), got {np.shape(state)}")
        if max_sweeps < 1:
            raise PatternError("max_sweeps must be at least 1")
        seed64 = seed if type(seed) is int and _INT64_MIN <= seed <= _INT64_MAX else _low_bits(seed)
        if self._study:
            n = self._shape[0]
            final, overlaps, flips, iterations, converged = study_energy(
                self._xi, self._xi_pn, final, seed64, self.order, self.window, int(max_sweeps) * n)
            sweeps = -(-iterations // n)
        elif self._classes is not None:
            overlaps = np.empty(self._count, dtype=np.int64)
            flips, sweeps, converged = recall3_classes(
                self._classes, self._signs, self._steps, self.patterns, final, seed64, int(max_sweeps), overlaps)
        else:
            overlaps = np.empty(self._count, dtype=np.int64)
            flips, sweeps, converged = self._kernel(
                self._xi, self._xi_pn, final, seed64, int(max_sweeps), overlaps)
        if flips == BAD_VALUE:
            raise PatternError("state must hold only +1 and -1")
        return _new_result(RecallResult, (final, flips, sweeps, converged, overlaps))

    def overlap_matrix(self) -> np.ndarray:
        xi = self.patterns.astype(np.int64)
        return xi @ xi.T

    def fixed_points(self) -> np.ndarray:
        """Whether each stored pattern is a fixed point under this memory's order."""
        m = self.overlap_matrix()  # m[q, p] = xi^q . xi^p
        xi = self.patterns.astype(np.int64)
        out = np.empty(self.count, dtype=bool)
        for q in range(self.count):
            s = xi[q]
            if self.order == 3:
                h = xi.T @ (m[q] ** 2)
            else:
                h = xi.T @ m[q] - self.count * s
            out[q] = np.array_equal(np.where(h >= 0, 1, -1), s)
        return out


def _class_signs_and_steps() -> tuple[np.ndarray, tuple[np.ndarray, ...]]:
    """The classes' pattern values (+-1, (CLASS_PATTERNS, 32)) and, for each pattern count,
    what a flip into each key adds to the overlaps ((64, CLASS_PATTERNS), 0 past the count)."""
    bits = (np.arange(32)[None, :] >> np.arange(CLASS_PATTERNS)[:, None]) & 1  # (patterns, classes)
    signs = np.where(bits == 1, 1.0, -1.0).astype(np.float32)
    keys = np.arange(64)
    new = np.where(keys & 32, 2.0, -2.0)  # 2 s_new: a key's state is +1 from 32 on
    full = (new[:, None] * signs[:, keys & 31].T).astype(np.float32)  # (keys, patterns)
    steps = []
    for p_count in range(CLASS_PATTERNS + 1):
        step = full.copy()
        step[:, p_count:] = 0.0
        step.flags.writeable = False
        steps.append(step)
    signs.flags.writeable = False
    return signs, tuple(steps)


_CLASS_SIGNS, _CLASS_STEPS = _class_signs_and_steps()


def _class_tables(xi: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For ``kernels.recall3_classes``: each unit's class (bit p set where xi^p = +1), the
    classes' pattern values and what a flip into each key adds to the overlaps."""
    p_count = xi.shape[0]
    weights = (1 << np.arange(p_count, dtype=np.uint8))[:, None]
    classes = ((xi > 0).astype(np.uint8) * weights).sum(axis=0, dtype=np.uint8)
    return classes, _CLASS_SIGNS, _CLASS_STEPS[p_count]


def recall(patterns, state, *, order: int = 3, seed: int = 0,
           max_sweeps: int = DEFAULT_MAX_SWEEPS) -> RecallResult:
    """Recall ``state`` (int8 (N,) of +-1) against ``patterns`` (int8 (P, N) of +-1).

    Asynchronous updates in a fresh seeded random order each sweep, until a sweep
    flips nothing or ``max_sweeps``. Neither input is modified. The prepared memory is
    reused while the patterns' values, shape and dtype stay the same.
    """
    return prepared(patterns, order=order).recall(state, seed=seed, max_sweeps=max_sweeps)


#: (key, bytes, memory) of the last ``prepared`` call: the same patterns again cost a
#: comparison of their bytes, not a hash of them
_last: tuple | None = None


def prepared(patterns, *, order: int = 3) -> HopfieldMemory:
    """The :class:`HopfieldMemory` of ``patterns``, from a small cache keyed by their bytes."""
    global _last
    xi = np.asarray(patterns)
    if xi.dtype.kind not in "biuf":  # bytes would not stand for the values (object arrays)
        return HopfieldMemory(xi, order=order)
    key, data = (order, xi.dtype.str, xi.shape), xi.tobytes()
    last = _last  # one read: another thread may replace it meanwhile
    if last is not None and last[0] == key and last[1] == data:
        return last[2]
    memory = _prepared(*key, data)
    _last = (key, data, memory)
    return memory


@lru_cache(maxsize=PREPARED_CACHE_SIZE)
def _prepared(order: int, dtype: str, shape: tuple[int, ...], data: bytes) -> HopfieldMemory:
    return HopfieldMemory(np.frombuffer(data, dtype=dtype).reshape(shape), order=order)
