"""What every trust model is: one small interface, its trust values and their intervals.

A trust model follows several instructors of one session. After an instructor's advice the
robot looks at the suggested cell, and that step's reward is the advice's outcome:
*helpful* when it is +1 (the suggested cell cost the memory no more than the cell the robot
left). :meth:`TrustModel.observe` is told each outcome; :meth:`TrustModel.trust` gives the
trust in each instructor as the probability that its next advice helps, with an interval
(95 %); :meth:`TrustModel.choose` names whom to ask next, its draws from the step's
generator (``StepDraws.trust_rng``). The models are pure and replayable: the same outcomes
and the same generators give the same choices, so a resumed session rebuilds its model by
replaying its records.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

#: the level of every trust interval
LEVEL = 0.95
_TAIL = (1.0 - LEVEL) / 2.0
#: the normal quantile of the interval's upper end (1.959963984540054)
Z = 1.959963984540054


@dataclass(frozen=True)
class Trust:
    """The trust in one instructor: P(its advice helps), and the interval it lies in."""

    mean: float
    low: float
    high: float

    def as_dict(self) -> dict[str, float]:
        return {"mean": self.mean, "low": self.low, "high": self.high}


def beta_trust(a: float, b: float) -> Trust:
    """The mean and central interval of Beta(a, b) (a, b > 0)."""
    from scipy.special import betaincinv  # (here: its import is paid by the models that use it only)

    low, high = betaincinv(a, b, [_TAIL, 1.0 - _TAIL])
    return Trust(float(a / (a + b)), float(low), float(high))


def wilson_trust(helpful: float, n: float) -> Trust:
    """The share of helpful advice and its Wilson score interval; 0.5 in [0, 1] before any."""
    if n <= 0:
        return Trust(0.5, 0.0, 1.0)
    p = helpful / n
    centre = (p + Z * Z / (2 * n)) / (1 + Z * Z / n)
    half = Z * math.sqrt(p * (1 - p) / n + Z * Z / (4 * n * n)) / (1 + Z * Z / n)
    return Trust(p, max(0.0, centre - half), min(1.0, centre + half))


def argmax(values: Any, rng: np.random.Generator) -> int:
    """The index of the largest value, a tie broken by one draw of ``rng`` (none without a tie)."""
    values = np.asarray(values, dtype=np.float64)
    best = np.flatnonzero(values >= values.max() - 1e-12)
    return int(best[0]) if best.size == 1 else int(best[rng.integers(best.size)])


class TrustModel(ABC):
    """One trust model over ``n`` instructors (indices 0..n-1, in the session's order).

    A subclass sets :attr:`name`, :attr:`Params` (a ``domain.params.params`` set: each field's
    default, bounds and help), :attr:`reference` and :attr:`summary`, and is one entry of
    ``domain.trust.MODELS``.
    """

    name: ClassVar[str]
    Params: ClassVar[type]
    #: the paper (or the study) the model follows
    reference: ClassVar[str]
    #: one line on what it does
    summary: ClassVar[str]

    def __init__(self, n: int, params: Any = None) -> None:
        if n < 1:
            raise ValueError("a trust model needs at least one instructor")
        self.n = int(n)
        self.params = self.Params() if params is None else params
        self.observed = 0  #: outcomes told so far

    @abstractmethod
    def observe(self, instructor: int, helpful: bool) -> None:
        """The outcome of ``instructor``'s last advice."""

    @abstractmethod
    def trust(self) -> list[Trust]:
        """The trust in each instructor, in order."""

    @abstractmethod
    def choose(self, rng: np.random.Generator, step: int) -> int:
        """Whom to ask at learner step ``step``, drawing (if at all) from ``rng``, the step's own."""

    def trusted(self) -> int:
        """The instructor it trusts most now (what it would name if asked to decide)."""
        means = [t.mean for t in self.trust()]
        return int(np.argmax(means))
