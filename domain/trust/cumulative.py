"""``cumulative``: the study's rule. The instructors are asked in turn, round after round, until
each has advised ``rounds`` times (the study's sessions with each), then the robot trusts, once
and for good, the one whose advice brought the highest mean reward (the study's highest average
cumulative reward)."""

from __future__ import annotations

import numpy as np
from pydantic import Field

from domain.params import params
from domain.trust.base import Trust, TrustModel, argmax, wilson_trust


@params
class CumulativeParams:
    rounds: int = Field(20, ge=1, le=10_000,
                        description="advice asked of each instructor in turn before the decision, which is final")


class Cumulative(TrustModel):
    name = "cumulative"
    Params = CumulativeParams
    reference = "Kirtay et al., ICDL 2021: trust the instructor with the highest average cumulative reward"
    summary = ("asks the instructors in turn, `rounds` times each, then trusts for good the one whose advice "
               "brought the highest mean reward")

    def __init__(self, n: int, params: CumulativeParams | None = None) -> None:
        super().__init__(n, params)
        self.helpful = np.zeros(n)
        self.count = np.zeros(n)
        self.asked = np.zeros(n, dtype=np.int64)
        self.decided: int | None = None

    def observe(self, instructor: int, helpful: bool) -> None:
        self.helpful[instructor] += bool(helpful)
        self.count[instructor] += 1
        self.observed += 1

    def trust(self) -> list[Trust]:
        return [wilson_trust(h, c) for h, c in zip(self.helpful, self.count)]

    def _mean_rewards(self) -> np.ndarray:
        """The mean reward after each instructor's advice, +1 or -1 a step (the study's measure)."""
        return 2 * self.helpful / np.maximum(self.count, 1) - 1

    def choose(self, rng: np.random.Generator, step: int) -> int:
        if self.decided is not None:
            return self.decided
        if self.asked.min() < self.params.rounds:  # the sessions with each: in turn, the least asked first
            choice = int(np.argmin(self.asked))
        else:
            self.decided = choice = argmax(self._mean_rewards(), rng)
        self.asked[choice] += 1
        return choice

    def trusted(self) -> int:
        if self.decided is not None:
            return self.decided
        return int(np.argmax(self._mean_rewards()))
