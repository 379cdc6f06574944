"""The oracle of the trust models' comparison: it always asks the instructor that is best at the
step (it knows the scenario's schedule). Not a trust model a session can name: the yardstick of
the regret."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from domain.trust.base import Trust, TrustModel


class Oracle(TrustModel):
    name = "oracle"
    Params = dict
    reference = "the best instructor at each step, known in advance"
    summary = "always asks the best instructor"

    def __init__(self, n: int, schedule: Sequence[tuple[int, int]]) -> None:
        """``schedule``: (first step, instructor) pairs, in order: the best from that step on."""
        super().__init__(n, {})
        self.schedule = sorted((int(at), int(i)) for at, i in schedule)

    def best(self, step: int) -> int:
        return next(i for at, i in reversed(self.schedule) if step >= at) if step >= self.schedule[0][0] \
            else self.schedule[0][1]

    def observe(self, instructor: int, helpful: bool) -> None:
        self.observed += 1

    def trust(self) -> list[Trust]:
        return [Trust(0.5, 0.0, 1.0)] * self.n

    def choose(self, rng: np.random.Generator, step: int) -> int:
        self.now = step
        return self.best(step)

    def trusted(self) -> int:
        return self.best(getattr(self, "now", 0))
