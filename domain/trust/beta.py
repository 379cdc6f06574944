"""``beta``: Beta reputation (Josang & Ismail 2002). Each instructor's helpful (r) and unhelpful
(s) outcomes, the older ones faded by the forgetting factor lambda at each new one of the same
instructor: r <- lambda r + x, s <- lambda s + (1 - x); its reputation E = (r + 1) / (r + s + 2),
the mean of Beta(r + 1, s + 1). It asks the most reputable instructor, and with probability
``explore`` one drawn uniformly."""

from __future__ import annotations

import numpy as np
from pydantic import Field

from domain.params import params
from domain.trust.base import Trust, TrustModel, argmax, beta_trust


@params
class BetaParams:
    forgetting: float = Field(0.98, gt=0.0, le=1.0,
                              description="lambda: the weight kept of an instructor's past outcomes at each new one "
                              "(1: never forgets)")
    explore: float = Field(0.1, ge=0.0, le=1.0, description="probability of asking an instructor drawn uniformly")


class Beta(TrustModel):
    name = "beta"
    Params = BetaParams
    reference = "Josang & Ismail, The Beta Reputation System, Bled eConference 2002"
    summary = "reputation (r + 1) / (r + s + 2) with forgetting; asks the most reputable, sometimes another"

    def __init__(self, n: int, params: BetaParams | None = None) -> None:
        super().__init__(n, params)
        self.r = np.zeros(n)
        self.s = np.zeros(n)

    def observe(self, instructor: int, helpful: bool) -> None:
        lam = self.params.forgetting
        self.r[instructor] = lam * self.r[instructor] + bool(helpful)
        self.s[instructor] = lam * self.s[instructor] + (not helpful)
        self.observed += 1

    def reputation(self) -> np.ndarray:
        return (self.r + 1) / (self.r + self.s + 2)

    def trust(self) -> list[Trust]:
        return [beta_trust(r + 1, s + 1) for r, s in zip(self.r, self.s)]

    def choose(self, rng: np.random.Generator, step: int) -> int:
        if rng.random() < self.params.explore:
            return int(rng.integers(self.n))
        return argmax(self.reputation(), rng)
