"""SARSA with epsilon-greedy exploration and the study's internal, energy-based reward.

Pure and seeded: no I/O here. The session loop (``session.py``) feeds it the energies
the memory service measures; tests drive it on their own.

States and actions are the scene's cells: the action taken in state ``s`` is the
cell ``s'`` to look at next, so the next state *is* the action.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np


@dataclass(frozen=True)
class LearnerParams:
    """The learner's parameters; defaults are the study's (Section III-B)."""

    epsilon: float = 0.3  #: probability of a random action when choosing by itself
    mu: float = 0.7  #: step size (learning rate) of the SARSA update, Eq. 3
    gamma: float = 0.4  #: discount of the next state-action value, Eq. 3
    q_low: float = -0.5  #: Q starts uniform in [q_low, q_high)
    q_high: float = -0.4

    def __post_init__(self) -> None:
        if not 0.0 <= self.epsilon <= 1.0:
            raise ValueError(f"epsilon must be in [0, 1], got {self.epsilon}")
        if not 0.0 < self.mu <= 1.0:
            raise ValueError(f"mu must be in (0, 1], got {self.mu}")
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"gamma must be in [0, 1], got {self.gamma}")
        if not self.q_low < self.q_high:
            raise ValueError(f"q_low must be below q_high, got [{self.q_low}, {self.q_high})")

    def as_dict(self) -> dict:
        return asdict(self)


def reward(energy_current: float, energy_next: float) -> int:
    """Eq. 4: +1 when the next perception costs no more than the current one, else -1."""
    return 1 if energy_current >= energy_next else -1


def initial_q(n_states: int, params: LearnerParams, rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(params.q_low, params.q_high, size=(n_states, n_states))


def epsilon_greedy(q_row: np.ndarray, epsilon: float, explore_draw: float, random_action: int) -> tuple[int, bool]:
    """(action, explored). The draws are passed in so one step's randomness is fixed
    whichever branch is taken (what makes a resumed session equal an uninterrupted one)."""
    if explore_draw < epsilon:
        return int(random_action), True
    return int(np.argmax(q_row)), False


def td_error(q: np.ndarray, s: int, a: int, r: float, s_next: int, a_next: int, gamma: float) -> float:
    """r + gamma Q(s',a') - Q(s,a)."""
    return float(r + gamma * q[s_next, a_next] - q[s, a])


def sarsa_update(q: np.ndarray, s: int, a: int, r: float, s_next: int, a_next: int,
                 params: LearnerParams) -> float:
    """Eq. 3 in place on ``q``; returns the TD error."""
    td = td_error(q, s, a, r, s_next, a_next, params.gamma)
    q[s, a] += params.mu * td
    return td
