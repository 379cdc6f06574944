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
  its own, and its TD error is that of its own update. That learner is the agent's own
  (:class:`~domain.step.LearnerState`), begun to follow: its actions are the learner's.
- *When a suggestion is given*: it answers at the state the learner asks from, with what
  it knew after the learner's previous step (the current step is reported after it is taken).

Ties between best actions go to the lowest cell (``numpy.argmax``). Pure core code: no
I/O here; perception is the agent step's :func:`domain.step.perceive` over a
:class:`~domain.step.World` of the caregiver's own robot, screen and memory
(:class:`CaregiverRobot`: the caregiver and its world as the learning loop's instructor and
follower, as ``trustlab scaffold`` runs it; the instructor service keeps its own, persisted).
The caregiver's state is rebuilt exactly by replaying its :class:`CaregiverStep` records.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from domain.errors import Invalid
from domain.sarsa import LearnerParams
from domain.step import LearnerState, Perception, StepRecord, World, child_seed, perceive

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
    """One caregiver of one learner session: a learner of its own walking the learner's path
    (``own``: a :class:`~domain.step.LearnerState` that follows, with its Q, energies, visits and
    cumulative reward) and an advisor (the theory of mind ``tom``, the advice).

    ``seed`` is the root of its own seed tree (:func:`caregiver_seed` of the learner's run
    seed): its fresh Q (``base``) and each look's camera and recall draws come from it.
    ``trust`` is the trust component, required by ``trust`` and ``tom``.
    """

    def __init__(self, kind: str, n_states: int, seed: int, *, trust: Any = None,
                 params: LearnerParams | None = None) -> None:
        if kind not in KINDS:
            raise Invalid(f"unknown caregiver kind {kind!r}; the kinds are {', '.join(KINDS)}")
        if kind != "base" and trust is None:
            raise Invalid(f"a {kind} caregiver starts from the trust component: give its Q matrix")
        self.kind = kind
        self.own = LearnerState(params or LearnerParams(), n_states, seed,
                                    q=None if kind == "base" else check_trust(trust, int(n_states)))
        self.n_states, self.seed, self.params = self.own.n_states, self.own.seed, self.own.params
        self.tom = np.zeros((self.n_states, self.n_states))
        self._begun = False

    @property
    def q(self) -> np.ndarray:
        return self.own.q

    @property
    def state(self) -> int | None:
        """The cell it looked at last (None before the learner's start)."""
        return self.own.state if self._begun else None

    @property
    def steps_done(self) -> int:
        return self.own.steps_done

    @property
    def cumulative(self) -> int:
        """Its own cumulative reward."""
        return self.own.cumulative

    @property
    def suggestions(self) -> int:
        """The steps where the learner took its suggestion."""
        return self.own.interactions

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

    # -- learning alongside -------------------------------------------------------

    def begin(self, first: Perception) -> None:
        """Its look at the learner's initial cell (the learner's step 0)."""
        if self._begun:
            raise Invalid("the caregiver has begun already")
        self.own.begin(first, follows=True)
        self._begun = True

    def record(self, learner: Transition, seen: Perception) -> CaregiverStep:
        """Its record of the learner's step ``learner`` given its own look ``seen`` at the same cell. Pure."""
        if not self._begun:
            raise Invalid("the caregiver has not seen the learner's start: begin() first")
        if learner.step != self.steps_done + 1 or learner.state != self.state:
            raise Invalid(f"learner step {learner.step} from state {learner.state} does not follow the caregiver's "
                          f"step {self.steps_done} at state {self.state}: reports out of order")
        if seen.cell != learner.action:
            raise Invalid(f"the caregiver looked at cell {seen.cell}, the learner at {learner.action}")
        mine = self.own.follow(seen, learner.next_action)
        return CaregiverStep(
            step=mine.step, state=mine.state, action=mine.action, next_action=mine.next_action,
            learner_reward=learner.reward, suggestion=learner.suggestion if learner.asked else None,
            source=self.advise(mine.action)[1] if learner.asked else None, energy_state=mine.energy_state,
            energy_next=mine.energy_next, reward=mine.reward, cumulative_reward=mine.cumulative_reward,
            td_error=mine.td_error, relation=mine.relation, recalled=mine.recalled, frame=mine.frame,
        )

    def apply(self, rec: CaregiverStep) -> None:
        """Learn from one step: its own SARSA update and the theory of mind (live, and the replay)."""
        if rec.step != self.steps_done + 1 or rec.state != self.state:
            raise Invalid(f"caregiver step {rec.step} from state {rec.state} does not follow step "
                          f"{self.steps_done} at state {self.state}: records out of order")
        self.own.apply(rec)
        self.tom[rec.state, rec.action] += rec.learner_reward

    def final(self) -> dict[str, Any]:
        mine = self.own.final()
        return {"q": mine["q"], "tom": self.tom.tolist(), "energy_total": mine["energy_total"],
                "visits": mine["visits"]}


class CaregiverRobot:
    """A caregiver with a robot and memory of its own (``world``), as the learner's instructor:
    it advises, and as a :class:`~domain.step.Follower` it is told the learner's start and each
    step, looks at the same cell and learns. Its records, in order, in ``records``."""

    def __init__(self, caregiver: Caregiver, world: World) -> None:
        self.caregiver, self.world = caregiver, world
        self.records: list[CaregiverStep] = []

    async def suggest(self, state: int, *, seed: int = 0) -> int:
        """The step's :class:`~domain.step.Instructor`: its advice is not random, ``seed`` unused."""
        return self.caregiver.advise(state)[0]

    async def begin(self, state: int, seed: int) -> None:
        if caregiver_seed(seed) != self.caregiver.seed:
            raise Invalid(f"this caregiver follows the learner of another run seed than {seed}")
        if self.caregiver.state is None:
            self.caregiver.begin(await look(self.world, self.caregiver, state, 0))

    async def observe(self, record: StepRecord) -> None:
        if record.step <= self.caregiver.steps_done:  # told again (a resumed learner)
            return
        rec = await follow(self.world, self.caregiver, record)
        self.caregiver.apply(rec)
        self.records.append(rec)


async def look(world: World, caregiver: Caregiver, cell: int, step: int) -> Perception:
    """The caregiver's own look at ``cell`` at the learner's step ``step``, through its robot and memory."""
    return await perceive(world, cell, caregiver.own.draws(step))


async def follow(world: World, caregiver: Caregiver, learner: Transition) -> CaregiverStep:
    """The caregiver's record of the learner's step (its own look at the same cell), not yet applied."""
    seen = await look(world, caregiver, learner.action, learner.step)
    return caregiver.record(learner, seen)
