"""Caregivers: a simulated robot as another robot's instructor (robot-robot scaffolding).

The successor study ("Trust in robot-robot scaffolding", ``../shared/tcds2022/README.md``)
has a Pepper caregiver scaffold a Nao learner on the same task. A caregiver is a robot of
its own: its own camera and memory (its own energies), its own SARSA learner (the study's
epsilon 0.3, mu 0.7, gamma 0.4), one per learner session. Three kinds:

- ``base``: memory and reward only. Its Q starts fresh; it suggests the best action of
  its own Q row.
- ``trust``: its Q starts as the *trust component* (the Q matrix of a Pepper's best run
  with the reliable instructor) and keeps learning; it suggests as ``base`` does.
- ``tom`` (theory of mind): as ``trust``, plus a matrix ``tom[s, a]`` summing the
  learner's rewards on each of the learner's transitions s -> a. It suggests the best
  action of that row when that row's best is positive (the learner has been rewarded
  there), otherwise the best action of its own Q row.

What the study does not publish, defined here:

- *When the learner takes a suggestion*: as in the first study, when its reward is
  negative (the agent's step asks its instructor then, ``domain.step``).
- *What the caregiver learns from while the learner acts*: at each of the learner's
  steps the caregiver looks at the same cell with its own camera and memory (its own
  draws), and rewards that look against its own energy of the cell before (Eq. 4 on its
  own energies). It follows the learner's path: its SARSA update is on the learner's
  transition s -> a -> a' (a' the learner's next action, taken or suggested) with its own
  reward. So its Q learns the task along the learner's path, its cumulative reward is
  its own, and its TD error is that of its own update.
- *When a suggestion is given*: it answers at the state the learner asks from, with what
  it knew after the learner's previous step (the current step is reported after it is taken).

Ties between best actions go to the lowest cell (``numpy.argmax``). Pure core code: no
I/O here; perception is the agent step's :func:`domain.step.perceive` over a
:class:`~domain.step.World` of the caregiver's own robot, screen and memory.
The caregiver's state is rebuilt exactly by replaying its :class:`CaregiverStep` records.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from domain.errors import Invalid
from domain.sarsa import LearnerParams, initial_q, reward, sarsa_update, td_error
from domain.step import Perception, StepDraws, World, child_seed, draw_rng, perceive

#: the caregivers by instructor name -> kind
CAREGIVERS = {"caregiver-tom": "tom", "caregiver-trust": "trust", "caregiver-base": "base"}
KINDS = ("tom", "trust", "base")
DESCRIPTIONS = {
    "caregiver-tom": "a simulated Pepper caregiver with memory, reward, the trust component and a theory of "
                     "mind of the learner: the learner's best rewarded transition, else its own Q's best action",
    "caregiver-trust": "a simulated Pepper caregiver starting from the trust component (a Q matrix) and learning "
                       "on its own rewards: its own Q's best action",
    "caregiver-base": "a simulated Pepper caregiver with memory and reward only, learning alongside from a fresh "
                      "Q: its own Q's best action",
}
#: where a suggestion came from: the theory of mind or the caregiver's own Q matrix
SOURCES = ("tom", "q")


def caregiver_seed(run_seed: int) -> int:
    """The root seed of the caregiver of the learner's run seeded by ``run_seed`` (its own seed tree)."""
    return child_seed(run_seed, "caregiver")


def check_trust(q: Any, n_states: int) -> np.ndarray:
    """The trust component as a float (n, n) matrix, or Invalid naming what is wrong."""
    try:
        q = np.array(q, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise Invalid(f"the trust component is not a numeric matrix: {exc}") from exc
    if q.shape != (n_states, n_states):
        raise Invalid(f"the trust component has shape {q.shape}; the scene needs ({n_states}, {n_states})")
    if not np.isfinite(q).all():
        raise Invalid("the trust component holds NaN or infinite values")
    return q


class Transition(Protocol):
    """What the caregiver reads of one of the learner's steps (a :class:`StepRecord` has it all)."""

    step: int
    state: int
    action: int
    next_action: int
    reward: int
    asked: bool
    suggestion: int | None


@dataclass(frozen=True)
class CaregiverStep:
    """The caregiver's side of one of the learner's steps (replayed to rebuild its state)."""

    step: int  #: the learner's step, 1-based
    state: int  #: the learner's transition state -> action, then its next action
    action: int
    next_action: int
    learner_reward: int  #: what the theory of mind sums at [state, action]
    suggestion: int | None  #: what the caregiver suggested at this step (the learner asked)
    source: str | None  #: where the suggestion came from: "tom" or "q"
    energy_state: int  #: the caregiver's own energies of the two cells
    energy_next: int
    reward: int  #: the caregiver's own reward (Eq. 4 on its energies)
    cumulative_reward: int
    td_error: float  #: of its own update, before it
    relation: str
    recalled: str | None
    frame: int

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> CaregiverStep:
        return cls(**d)


class Caregiver:
    """One caregiver of one learner session: Q, theory of mind, its own running totals.

    ``seed`` is the root of its own seed tree (:func:`caregiver_seed` of the learner's run
    seed): its fresh Q (``base``) and each look's camera and recall draws come from it.
    ``trust`` is the trust component, required by ``trust`` and ``tom``.
    """

    def __init__(self, kind: str, n_states: int, seed: int, *, trust: Any = None,
                 params: LearnerParams | None = None) -> None:
        if kind not in KINDS:
            raise Invalid(f"unknown caregiver kind {kind!r}; the kinds are {', '.join(KINDS)}")
        self.kind, self.n_states, self.seed = kind, int(n_states), int(seed)
        self.params = params or LearnerParams()
        if kind == "base":
            self.q = initial_q(self.n_states, self.params, draw_rng(self.seed, 0, "q"))
        elif trust is None:
            raise Invalid(f"a {kind} caregiver starts from the trust component: give its Q matrix")
        else:
            self.q = check_trust(trust, self.n_states).copy()
        self.tom = np.zeros((self.n_states, self.n_states))
        self.energy_total = np.zeros(self.n_states)
        self.visits = np.zeros(self.n_states, dtype=np.int64)
        self.cumulative = 0
        self.suggestions = 0
        self.steps_done = 0
        self.state: int | None = None  #: the cell it looked at last (None before the learner's start)
        self.energy = 0

    # -- advice -------------------------------------------------------------------

    def advise(self, state: int) -> tuple[int, str]:
        """(the next state it suggests at ``state``, where from: "tom" or "q")."""
        if not 0 <= int(state) < self.n_states:
            raise Invalid(f"state {state} is out of range: the scene has cells 0 to {self.n_states - 1}")
        if self.kind == "tom":
            row = self.tom[int(state)]
            best = int(np.argmax(row))
            if row[best] > 0:
                return best, "tom"
        return int(np.argmax(self.q[int(state)])), "q"

    async def suggest(self, state: int, *, seed: int = 0) -> int:
        """The agent step's :class:`~domain.step.Instructor`: advice is not random, ``seed`` unused."""
        return self.advise(state)[0]

    # -- learning alongside -------------------------------------------------------

    def draws(self, step: int) -> StepDraws:
        """Its own draws of the learner's step ``step`` (camera and recall of its look)."""
        return StepDraws.of(self.seed, step, self.n_states)

    def begin(self, first: Perception) -> None:
        """Its look at the learner's initial cell (the learner's step 0)."""
        if self.state is not None:
            raise Invalid("the caregiver has begun already")
        self._perceived(first.cell, first.energy)
        self.state, self.energy = first.cell, first.energy

    def _perceived(self, cell: int, energy: int) -> None:
        self.energy_total[cell] += energy
        self.visits[cell] += 1

    def record(self, learner: Transition, seen: Perception) -> CaregiverStep:
        """Its record of the learner's step ``learner`` given its own look ``seen`` at the same cell. Pure."""
        if self.state is None:
            raise Invalid("the caregiver has not seen the learner's start: begin() first")
        if learner.step != self.steps_done + 1 or learner.state != self.state:
            raise Invalid(f"learner step {learner.step} from state {learner.state} does not follow the caregiver's "
                          f"step {self.steps_done} at state {self.state}: reports out of order")
        if seen.cell != learner.action:
            raise Invalid(f"the caregiver looked at cell {seen.cell}, the learner at {learner.action}")
        s, a, a2 = learner.state, learner.action, learner.next_action
        r = reward(self.energy, seen.energy)
        source = None
        if learner.asked:
            source = self.advise(a)[1]
        return CaregiverStep(
            step=learner.step, state=s, action=a, next_action=a2, learner_reward=learner.reward,
            suggestion=learner.suggestion if learner.asked else None, source=source,
            energy_state=self.energy, energy_next=seen.energy, reward=r, cumulative_reward=self.cumulative + r,
            td_error=td_error(self.q, s, a, r, a, a2, self.params.gamma), relation=seen.relation,
            recalled=seen.recalled, frame=seen.frame,
        )

    def apply(self, rec: CaregiverStep) -> None:
        """Learn from one step: its own SARSA update and the theory of mind (live, and the replay)."""
        if rec.step != self.steps_done + 1 or rec.state != self.state:
            raise Invalid(f"caregiver step {rec.step} from state {rec.state} does not follow step "
                          f"{self.steps_done} at state {self.state}: records out of order")
        sarsa_update(self.q, rec.state, rec.action, rec.reward, rec.action, rec.next_action, self.params)
        self.tom[rec.state, rec.action] += rec.learner_reward
        self._perceived(rec.action, rec.energy_next)
        self.cumulative = rec.cumulative_reward
        self.suggestions += int(rec.suggestion is not None)
        self.steps_done = rec.step
        self.state, self.energy = rec.action, rec.energy_next

    def final(self) -> dict[str, Any]:
        return {"q": self.q.tolist(), "tom": self.tom.tolist(), "energy_total": self.energy_total.tolist(),
                "visits": self.visits.tolist()}


async def look(world: World, caregiver: Caregiver, cell: int, step: int) -> Perception:
    """The caregiver's own look at ``cell`` at the learner's step ``step``, through its robot and memory."""
    return await perceive(world, cell, caregiver.draws(step))


async def follow(world: World, caregiver: Caregiver, learner: Transition) -> CaregiverStep:
    """The caregiver's record of the learner's step (its own look at the same cell), not yet applied."""
    seen = await look(world, caregiver, learner.action, learner.step)
    return caregiver.record(learner, seen)
