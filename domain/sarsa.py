"""SARSA with epsilon-greedy exploration and the study's internal, energy-based reward.

Pure and seeded: no I/O here. The session loop (``session.py``) feeds it the energies
the memory service measures; tests drive it on their own.

States and actions are the scene's cells: the action taken in state ``s`` is the
cell ``s'`` to look at next, so the next state *is* the action.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields

import numpy as np


def _param(default: float, help: str, **bounds: float):
    """A learner parameter: its default, what it is, and its bounds (ge/gt/le/lt), from which
    the API's schema (``services.agent.schemas.Learner``) and the CLI's options are built."""
    return field(default=default, metadata={"help": help, **bounds})


@dataclass(frozen=True)
class LearnerParams:
    """The learner's parameters; defaults are the study's (Section III-B)."""

    epsilon: float = _param(0.3, "exploration rate: probability of a random action when choosing by itself",
                            ge=0.0, le=1.0)
    mu: float = _param(0.7, "learning rate: step size of the SARSA update, Eq. 3", gt=0.0, le=1.0)
    gamma: float = _param(0.4, "discount of the next state-action value, Eq. 3", ge=0.0, le=1.0)
    q_low: float = _param(-0.5, "Q starts uniform in [q_low, q_high)")
    q_high: float = _param(-0.4, "upper end (excluded) of Q's initial range")

    def __post_init__(self) -> None:
        for name, (_, meta) in learner_fields().items():
            value = getattr(self, name)
            low, high = meta.get("ge", meta.get("gt")), meta.get("le", meta.get("lt"))
            if ("ge" in meta and value < low) or ("gt" in meta and value <= low) or \
                    ("le" in meta and value > high) or ("lt" in meta and value >= high):
                opening, closing = "[" if "ge" in meta else "(", "]" if "le" in meta else ")"
                raise ValueError(f"{name} must be in {opening}{low:g}, {high:g}{closing}, got {value}")
        if not self.q_low < self.q_high:
            raise ValueError(f"q_low must be below q_high, got [{self.q_low}, {self.q_high})")

    def as_dict(self) -> dict:
        return asdict(self)


def learner_fields() -> dict[str, tuple[float, dict]]:
    """{name: (default, metadata)} of :class:`LearnerParams`, in declaration order."""
    return {f.name: (f.default, dict(f.metadata)) for f in fields(LearnerParams)}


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
