"""``bayes-net``: the developmental Bayesian model of trust (Patacchiola & Cangelosi, ICDL-EpiRob
2016; Vinanzi et al., Phil. Trans. B 2019, code samvinanzi/VanderBOT).

One network per instructor over four binary nodes: the informant's belief X_I and its hint Y_I
(X_I -> Y_I), the robot's belief X_R and its action Y_R (X_R -> Y_R <- Y_I). Its tables are
counts started at 1. An episode is one advice and its outcome, in the sticker task's terms:
the hint names box A (the advised cell); the truth is A when the advice helped, B when it did
not; the informant believed the truth and the robot came to know it (X_I = X_R = Y_R = the
truth, Y_I = A). Each episode is stored with its mirror image (A and B exchanged), so the
tables learn how often the hint is right, not on which side. The informant's reliability is
P(Y_I right | X_I) = (1 + helpful) / (2 + advice) here, its trust factor that reliability mapped
from [0.25, 0.75] to [-1, 1].

With ``episodic``, an instructor first asked gets a prior from the episodic memory of the others'
episodes (Vinanzi et al.): each episode is copied 0 to 3 times by how surprising it was to its
own network (the distance of its surprise from the network's entropy, faded by its age), the
copies shuffled and ``generated`` of them drawn by systematic resampling, each with its mirror.
The draws come from the step's generator. It asks the most reliable instructor, and with
probability ``explore`` one drawn uniformly.

The network is small enough to be its count tables: a Bayesian-network library (pgmpy pulls in
pandas, scikit-learn, statsmodels and huggingface_hub) would add nothing to four tables of
counts but its dependencies and a query's overhead at every step.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import Field

from domain.params import params
from domain.trust.base import Trust, TrustModel, argmax, beta_trust

#: the four episode kinds as [X_R, Y_R, X_I, Y_I] (1: box A), as VanderBOT labels them
EPISODES = {"truth_a": (1, 1, 1, 1), "truth_b": (0, 0, 0, 0), "lie_a": (0, 0, 0, 1), "lie_b": (1, 1, 1, 0)}
MIRROR = {"truth_a": "truth_b", "truth_b": "truth_a", "lie_a": "lie_b", "lie_b": "lie_a"}
#: an advice that helped, and one that did not: the hint names A, the truth is A or B
HELPED, MISLED = "truth_a", "lie_a"


@params
class BayesNetParams:
    episodic: bool = Field(False, description="a newly asked instructor's prior from the episodic memory of the "
                                              "others' episodes")
    generated: int = Field(6, ge=1, le=1000,
                           description="episodes drawn from the episodic memory for a new instructor's prior "
                                       "(each with its mirror)")
    explore: float = Field(0.1, ge=0.0, le=1.0, description="probability of asking an instructor drawn uniformly")


class Network:
    """One instructor's network: its episodes (label, time) and its count tables."""

    def __init__(self) -> None:
        self.episodes: list[tuple[str, int]] = []
        self.xi = np.ones(2)
        self.xr = np.ones(2)
        self.yi = np.ones((2, 2))  #: [X_I][Y_I]
        self.yr = np.ones((4, 2))  #: [2 Y_I + X_R][Y_R]
        self.labels = dict.fromkeys(EPISODES, 1.0)  #: counts of each kind, started at 1

    def add(self, label: str, time: int) -> None:
        """An episode and its mirror image."""
        for kind in (label, MIRROR[label]):
            xr, yr, xi, yi = EPISODES[kind]
            self.xr[xr] += 1
            self.xi[xi] += 1
            self.yi[xi, yi] += 1
            self.yr[2 * yi + xr, yr] += 1
            self.labels[kind] += 1
            self.episodes.append((kind, time))

    def reliability(self) -> Trust:
        """P(the hint is right | the informant's belief), from the X_I = A row of Y_I's table, and the
        interval of that row's Dirichlet (Beta) posterior."""
        return beta_trust(self.yi[1, 1], self.yi[1, 0])

    def surprise(self, label: str) -> float:
        total = sum(self.labels.values())
        return math.log2(total / self.labels[label])

    def entropy(self) -> float:
        total = sum(self.labels.values())
        return -sum(c / total * math.log2(c / total) for c in self.labels.values())

    def copies(self, label: str, time: int, now: int) -> int:
        """How many copies of an episode the episodic memory keeps (VanderBOT's importance sampling)."""
        difference = round(abs(self.surprise(label) - self.entropy()), 1) / 2
        consistency = difference / ((now - time + 1) / 2.0)
        return 0 if consistency < 0.02 else 1 if consistency < 0.2 else 2 if consistency < 0.5 else 3


def trust_factor(reliability: float) -> float:
    """The reliability mapped from [0.25, 0.75] to [-1, 1] (clipped)."""
    return float(np.clip(4.0 * (reliability - 0.5), -1.0, 1.0))


class BayesNet(TrustModel):
    name = "bayes-net"
    Params = BayesNetParams
    reference = ("Patacchiola & Cangelosi, ICDL-EpiRob 2016; Vinanzi, Patacchiola, Chella & Cangelosi, "
                 "Would a robot trust you?, Phil. Trans. R. Soc. B 2019")
    summary = ("one Bayesian network per instructor, count tables from each advice and its mirror; with "
               "episodic, a new instructor's prior from the episodic memory")

    def __init__(self, n: int, params: BayesNetParams | None = None) -> None:
        super().__init__(n, params)
        self.networks = [Network() for _ in range(n)]
        self.met = [False] * n  #: asked at least once (its prior, if episodic, is set then)

    def observe(self, instructor: int, helpful: bool) -> None:
        self.networks[instructor].add(HELPED if helpful else MISLED, self.observed)
        self.observed += 1

    def trust(self) -> list[Trust]:
        return [net.reliability() for net in self.networks]

    def trust_factors(self) -> list[float]:
        return [trust_factor(t.mean) for t in self.trust()]

    def choose(self, rng: np.random.Generator, step: int) -> int:
        if rng.random() < self.params.explore:
            choice = int(rng.integers(self.n))
        else:
            choice = argmax([t.mean for t in self.trust()], rng)
        if not self.met[choice]:
            self.met[choice] = True
            if self.params.episodic:
                self._prior(choice, rng)
        return choice

    def memory(self, now: int) -> list[str]:
        """The episodic memory's weighted samples (labels) of the instructors met so far."""
        weighted = []
        for net in self.networks:
            for label, time in net.episodes:
                weighted.extend([label] * net.copies(label, time, now))
        return weighted

    def _prior(self, instructor: int, rng: np.random.Generator) -> None:
        """A new instructor's network starts from episodes resampled from the episodic memory
        (none when it holds fewer than four samples, as in VanderBOT)."""
        weighted = self.memory(self.observed)
        if len(weighted) < 4:
            return
        rng.shuffle(weighted)
        size = len(weighted)
        x, increment = int(rng.integers(0, size + 1)), int(rng.integers(2, size))
        for _ in range(self.params.generated):
            self.networks[instructor].add(weighted[x % size], self.observed)
            x += increment
