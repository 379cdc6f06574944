"""SARSA with epsilon-greedy exploration and the study's internal, energy-based reward.

Pure and seeded: no I/O here. The session loop (``session.py``) feeds it the energies
the memory service measures; tests drive it on their own.

States and actions are the scene's cells: the action taken in state ``s`` is the
cell ``s'`` to look at next, so the next state *is* the action.
"""

from __future__ import annotations

from dataclasses import asdict

import numpy as np
from pydantic import Field, model_validator
from pydantic.fields import FieldInfo

from domain.params import fields_of, params


@params
class LearnerParams:
    """The learner's parameters; defaults are the study's (Section III-B). Each field's default,
    help and bounds are the one declaration the API's schema (``services.agent.schemas.Learner``)
    and the CLI's options are built from."""

    epsilon: float = Field(0.3, ge=0.0, le=1.0,
                           description="exploration rate: probability of a random action when choosing by itself")
    mu: float = Field(0.7, gt=0.0, le=1.0, description="learning rate: step size of the SARSA update, Eq. 3")
    gamma: float = Field(0.4, ge=0.0, le=1.0, description="discount of the next state-action value, Eq. 3")
    q_low: float = Field(-0.5, description="Q starts uniform in [q_low, q_high)")
    q_high: float = Field(-0.4, description="upper end (excluded) of Q's initial range")

    @model_validator(mode="after")
    def _q_range(self) -> LearnerParams:
        if not self.q_low < self.q_high:
            raise ValueError(f"q_low must be below q_high, got [{self.q_low}, {self.q_high})")
        return self

    def as_dict(self) -> dict:
        return asdict(self)


def learner_fields() -> dict[str, FieldInfo]:
    """{name: field (default, description, bounds)} of :class:`LearnerParams`, in declaration order."""
    return fields_of(LearnerParams)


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


def td_error_after(td: float, same_pair: bool, params: LearnerParams) -> float:
    """The TD error taken again after the update (what the study recorded), from the one before it:
    ``(1 - mu) td`` when ``(s, a) != (s', a')``; on a self-loop the update moves both of its values,
    ``(1 - mu (1 - gamma)) td``."""
    return float(td * (1.0 - params.mu * (1.0 - params.gamma) if same_pair else 1.0 - params.mu))


def sarsa_update(q: np.ndarray, s: int, a: int, r: float, s_next: int, a_next: int,
                 params: LearnerParams) -> float:
    """Eq. 3 in place on ``q``; returns the TD error."""
    td = td_error(q, s, a, r, s_next, a_next, params.gamma)
    q[s, a] += params.mu * td
    return td
