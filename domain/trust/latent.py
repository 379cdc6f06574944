"""``latent``: OPTIMo-style latent trust (Xu & Dudek, HRI 2015). The trust in each instructor is a
scalar tau that follows a random walk (its variance grows by ``process_noise`` at every outcome,
whoever gave it) and is seen through the outcomes of its advice: P(helpful) = P(rely) =
sigmoid(tau / sigma). Each outcome updates the instructor's Gaussian belief N(m, v) by one
extended Kalman step on that logistic observation:

    p = sigmoid(m / sigma),  h = p (1 - p) / sigma^2,  v' = 1 / (1/v + h),  m' = m + v' (x - p) / sigma

It asks the instructor with the highest optimistic trust, m + optimism * sqrt(v): one rarely
asked grows uncertain, and is asked again."""

from __future__ import annotations

import math

import numpy as np
from pydantic import Field

from domain.params import params
from domain.trust.base import Trust, TrustModel, Z, argmax


@params
class LatentParams:
    sigma: float = Field(1.0, gt=0.0, le=100.0, description="scale of the sigmoid from trust to P(rely)")
    process_noise: float = Field(0.01, ge=0.0, le=10.0,
                                 description="variance the random walk adds to every trust at each outcome")
    prior_variance: float = Field(1.0, gt=0.0, le=100.0, description="variance of a trust before any outcome")
    optimism: float = Field(1.0, ge=0.0, le=10.0,
                            description="standard deviations added to a trust when choosing whom to ask")


def _sigmoid(x: float) -> float:
    return 1.0 / (1.0 + math.exp(-x))


class Latent(TrustModel):
    name = "latent"
    Params = LatentParams
    reference = ("Xu & Dudek, OPTIMo: Online Probabilistic Trust Inference Model for Asymmetric Human-Robot "
                 "Collaborations, HRI 2015")
    summary = "a scalar trust per instructor as a random walk, updated by an extended Kalman step"

    def __init__(self, n: int, params: LatentParams | None = None) -> None:
        super().__init__(n, params)
        self.m = np.zeros(n)
        self.v = np.full(n, float(self.params.prior_variance))

    def observe(self, instructor: int, helpful: bool) -> None:
        sigma = self.params.sigma
        self.v += self.params.process_noise
        m, v = self.m[instructor], self.v[instructor]
        p = _sigmoid(m / sigma)
        h = p * (1 - p) / sigma**2
        v_new = 1.0 / (1.0 / v + h)
        self.m[instructor] = m + v_new * (float(bool(helpful)) - p) / sigma
        self.v[instructor] = v_new
        self.observed += 1

    def trust(self) -> list[Trust]:
        sigma = self.params.sigma
        return [Trust(_sigmoid(m / sigma), _sigmoid((m - Z * math.sqrt(v)) / sigma),
                      _sigmoid((m + Z * math.sqrt(v)) / sigma)) for m, v in zip(self.m, self.v)]

    def choose(self, rng: np.random.Generator, step: int) -> int:
        return argmax(self.m + self.params.optimism * np.sqrt(self.v), rng)
