"""``thompson``: Thompson sampling on Beta posteriors, discounted (Raj & Kalyani 2017). Each
instructor's posterior is Beta(1 + S, 1 + F) over its helpful (S) and unhelpful (F) outcomes; at
every outcome all of them are discounted by gamma before the new one is counted, so an
instructor's reliability may drift. It asks the instructor whose draw from its posterior is
highest."""

from __future__ import annotations

import numpy as np
from pydantic import Field

from domain.params import params
from domain.trust.base import Trust, TrustModel, beta_trust


@params
class ThompsonParams:
    discount: float = Field(0.99, gt=0.0, le=1.0,
                            description="gamma: the weight kept of every past outcome at each new one (1: none lost)")


class Thompson(TrustModel):
    name = "thompson"
    Params = ThompsonParams
    reference = ("Thompson 1933; discounted for changing arms: Raj & Kalyani, Taming non-stationary bandits: "
                 "a Bayesian approach, 2017")
    summary = "draws each instructor's reliability from its discounted Beta posterior and asks the highest"

    def __init__(self, n: int, params: ThompsonParams | None = None) -> None:
        super().__init__(n, params)
        self.s = np.zeros(n)
        self.f = np.zeros(n)

    def observe(self, instructor: int, helpful: bool) -> None:
        self.s *= self.params.discount
        self.f *= self.params.discount
        self.s[instructor] += bool(helpful)
        self.f[instructor] += not helpful
        self.observed += 1

    def trust(self) -> list[Trust]:
        return [beta_trust(s + 1, f + 1) for s, f in zip(self.s, self.f)]

    def choose(self, rng: np.random.Generator, step: int) -> int:
        return int(np.argmax(rng.beta(self.s + 1, self.f + 1)))
