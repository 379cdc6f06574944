"""The learner, its step and its loop, whoever drives them: the agent's session, the scaffold,
the Gymnasium env, the benchmarks.

A step perceives the cell the learner chose (say "Open k", the screen opens k, the
camera films the monitor, the memory recalls the film: its flips are the energy), rewards
it against the current state's energy (Eq. 4) and, by the study's rule (:func:`asks`),
asks the instructor on a negative reward or else chooses epsilon-greedily: one
:class:`Outcome` decides both, once. It returns a :class:`StepRecord` with the TD error
before the update (and after it, as the study recorded it); :meth:`LearnerState.apply`
then updates Q (Eq. 3). :func:`run_learner` is the one loop of steps: each is taken,
learnt, handed to the driver's callback (a session stores it, the scaffold keeps it) and
told to an instructor that learns alongside (a :class:`Follower`: a caregiver robot). The
world is four plain interfaces (:class:`World`): over HTTP they are the services' clients
(``services.agent.session``), in one process the services' core modules
(``trustlab.core``); nothing here knows which. Any :class:`Place` will do: the Gymnasium
env's steps are the looks of ``study_learner``'s loop.

**The seed tree.** A run's seed is the root of one ``numpy.random.SeedSequence``; step
``k`` (0: the start) is its child ``SeedSequence(seed, spawn_key=(k,))``, and each kind
of draw of that step is a child of the step's (:data:`DRAWS`). So every draw of step
``k`` is known without making those of the steps before it (a resumed session needs no
replay of draws), and a draw a step does not use (the random action of a step that asks)
shifts no other.
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable, Coroutine
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Protocol, TypeVar, runtime_checkable

import numpy as np

from domain.errors import UpstreamError
from domain.sarsa import LearnerParams, epsilon_greedy, initial_q, reward, sarsa_update, td_error, td_error_after
from domain.seeds import ChildSeed, child_pool, pool_words64

T = TypeVar("T")

#: the kinds of draw of one step, each from its own child of the step's SeedSequence (``q``
#: to ``lighting`` only at the start, step 0: the initial Q, the initial state, the root seed
#: of a caregiver robot learning alongside (``domain.caregiver``) and the room's lighting of
#: the run; ``trust``: whom a choosing session asks, ``domain.trust.panel``); new kinds go
#: last, so the others' draws never move
DRAWS = ("explore", "random_action", "instructor", "camera", "recall", "q", "start", "caregiver", "lighting",
         "trust")


def draw_seed(seed: int, step: int, what: str) -> ChildSeed:
    """The SeedSequence of draw ``what`` of step ``step`` of the run seeded by ``seed`` (numpy's
    values, the run's part of the hashing held once a run: ``domain.seeds``)."""
    return ChildSeed(seed, (step, DRAWS.index(what)))


def run_seed(seed: int, instructor_index: int, run: int) -> int:
    """The seed of one run of an experiment, derived from the experiment's seed."""
    return int(np.random.SeedSequence([seed, instructor_index, run]).generate_state(1)[0])


def draw_rng(seed: int, step: int, what: str) -> np.random.Generator:
    return np.random.Generator(np.random.PCG64(draw_seed(seed, step, what)))


def _word(seed: int, step: int, what: str) -> int:
    """A uniform 64-bit word of draw ``what``."""
    return pool_words64(child_pool(seed, (step, DRAWS.index(what))), 1)[0]


class StepDraws:
    """Everything random in one step, each from its child of the step's SeedSequence.

    Each is drawn when first read (a draw and its word cost microseconds): a step that
    asks the instructor never draws its exploration, one that does not ask never draws the
    instructor's seed, and the random action is drawn only when the learner explores.
    Drawn or not, each has its one value: a draw a step leaves out shifts no other.
    """

    def __init__(self, seed: int, step: int, n_states: int) -> None:
        self.seed, self.step, self.n_states = seed, step, int(n_states)

    @cached_property
    def explore(self) -> float:
        """Uniform in [0, 1): below epsilon, the learner explores."""
        return (_word(self.seed, self.step, "explore") >> 11) * 2.0**-53

    @cached_property
    def random_action(self) -> int:
        """The action it explores with, uniform over the states (64 uniform bits modulo a
        few dozen states: a bias below 1e-17)."""
        return _word(self.seed, self.step, "random_action") % self.n_states

    @cached_property
    def instructor_seed(self) -> int:
        """The seed of the instructor's advice (``seed`` of ``/suggest``), < 2**63."""
        return _word(self.seed, self.step, "instructor") >> 1

    @cached_property
    def recall_seed(self) -> int:
        """The seed of the recall's visiting order (``seed`` of ``/recall``), < 2**63."""
        return _word(self.seed, self.step, "recall") >> 1

    @cached_property
    def camera(self) -> ChildSeed:
        """The film's draws (pose, blur, light, noise window)."""
        return draw_seed(self.seed, self.step, "camera")

    def camera_rng(self) -> np.random.Generator:
        """A fresh generator of the film's draws (the robot's ``capture`` takes it)."""
        return np.random.Generator(np.random.PCG64(self.camera))

    def trust_rng(self) -> np.random.Generator:
        """A fresh generator of the trust model's draws: whom a choosing session asks (drawn only
        by a step that asks, in a session of several instructors)."""
        return draw_rng(self.seed, self.step, "trust")

    def action(self, q_row: np.ndarray, epsilon: float) -> tuple[int, bool]:
        """(action, explored): ``sarsa.epsilon_greedy`` on ``q_row`` with this step's draws,
        the random action drawn only when it explores (-1 stands in for it otherwise)."""
        explores = self.explore < epsilon
        return epsilon_greedy(q_row, epsilon, self.explore, self.random_action if explores else -1)


def initial_state(seed: int, n_states: int) -> int:
    """The run's initial state (the cell it first looks at), drawn uniformly."""
    return int(draw_rng(seed, 0, "start").integers(n_states))


@dataclass(frozen=True)
class Perception:
    """What one look at a cell gave: the recall's energy and outcome, the monitor's frame number."""

    cell: int
    energy: int
    relation: str
    recalled: str | None
    overlap: float
    frame: int


@dataclass(frozen=True)
class StepRecord:
    """One step as recorded (the JSON of ``GET /sessions/{id}/steps``, key for key)."""

    step: int  #: 1-based
    state: int
    action: int
    next_state: int  #: the cell looked at: the action
    next_action: int  #: the instructor's suggestion when asked, else the epsilon-greedy choice
    energy_state: int
    energy_next: int
    reward: int  #: Eq. 4
    cumulative_reward: int
    td_error: float  #: r + gamma Q(s', a') - Q(s, a), before the update
    #: the same taken after the update, as the study recorded it: (1 - mu) td_error when (s, a) != (s', a')
    td_error_after: float
    asked: bool  #: the reward was negative: one interaction
    suggestion: int | None
    explored: bool
    relation: str
    recalled: str | None
    overlap: float
    frame: int
    #: a session of several instructors (``domain.trust``): whom the step asked (None: nobody) ...
    asked_instructor: str | None = None
    #: ... and every instructor's trust after the step, label -> {"mean", "low", "high"}; both
    #: absent from the record of a session of one instructor (the study's protocol)
    trust: dict[str, dict[str, float]] | None = None

    def as_dict(self) -> dict[str, Any]:
        # the fields in their order (dataclasses.asdict's deep copy would cost more than the step's record)
        d = dict(self.__dict__)
        if d["trust"] is None:
            del d["asked_instructor"], d["trust"]
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> StepRecord:
        return cls(**d)


class Recall(Protocol):
    """A recall's answer, as far as a step reads it."""

    energy: int
    relation: str
    recalled: str | None
    overlap: float


@runtime_checkable
class Robot(Protocol):
    """The robot the learner drives (``clients.pepper``: simulated or a real Pepper over NAOqi)."""

    async def say(self, text: str) -> None:
        """Speak ``text`` (returns when the robot has said it)."""

    async def capture(self, rng: np.random.Generator | None = None) -> np.ndarray:
        """One camera image, uint8: gray (H, W) or BGR (H, W, 3) as the robot's camera is
        set up (by default gray, (480, 640) for the top camera at kVGA in kYuv).

        ``rng`` holds the film's draws (its step's camera draws) for a simulated camera; a
        real camera has no use for it and ignores it."""

    async def close(self) -> None:
        """Release the camera and connections; the robot object is not used afterwards."""


class Screen(Protocol):
    async def command(self, text: str) -> int:
        """Hear the robot's voice command ("Open 13") and show its cell; the new frame's number."""


class Memory(Protocol):
    async def recall(self, image: np.ndarray, *, seed: int) -> Recall:
        """Recall the camera image (uint8 gray or BGR); ``seed`` fixes the units' visiting order."""


def child_seed(seed: int, what: str) -> int:
    """A seed (< 2**63) drawn at the start (step 0) of the run seeded by ``seed``: the root of
    another seed tree of the run (draw ``what``: a kind of :data:`DRAWS`)."""
    return _word(seed, 0, what) >> 1


class Instructor(Protocol):
    """An instructor whose advice may change over a session says so with a true ``takes_step``:
    it is also given the learner's step, ``suggest(state, seed=..., step=k)``."""

    async def suggest(self, state: int, *, seed: int) -> int:
        """The next state this session's instructor suggests at ``state``, drawn from ``seed``."""


def _advice_kwargs(instructor: Any, draws: StepDraws) -> dict[str, int]:
    kwargs = {"seed": draws.instructor_seed}
    if getattr(instructor, "takes_step", False):
        kwargs["step"] = draws.step
    return kwargs


@runtime_checkable
class Chooser(Protocol):
    """Several instructors and a trust model that chooses whom to ask (``domain.trust.panel.Panel``)."""

    def consult(self, step: int, reward: int, asks: bool, draws: StepDraws) -> tuple[str | None, dict]:
        """Step ``step``'s reward (the outcome of the advice before) and, if it asks, whom: (label or
        None, every instructor's trust)."""

    def instructor(self, label: str) -> Instructor:
        """The instructor of that label."""


@runtime_checkable
class Follower(Protocol):
    """An instructor that learns alongside the learner (a caregiver robot): told the learner's
    start and each of its steps, in order. Both are idempotent (a resumed session tells again)."""

    async def begin(self, state: int, seed: int) -> None:
        """The learner's run seed and initial state."""

    async def observe(self, record: StepRecord) -> None:
        """One of the learner's steps, once recorded."""


@dataclass
class World:
    """What a session acts on: the robot, the screen it looks at, its memory, its instructor."""

    robot: Robot
    screen: Screen
    memory: Memory
    #: None: the learner alone, choosing epsilon-greedily after a negative reward too
    instructor: Instructor | None

    async def perceive(self, cell: int, draws: StepDraws) -> Perception:
        """A look at ``cell`` (:func:`perceive`)."""
        return await perceive(self, cell, draws)


class Place(Protocol):
    """Where a learner runs (:func:`run_learner`): a look at a cell, and the instructor it asks
    (None: alone). A :class:`World` is one; so is the Gymnasium env, whose step is the look
    (``trustlab.envs.visual_recall``)."""

    instructor: Instructor | None

    async def perceive(self, cell: int, draws: StepDraws) -> Perception:
        """Look at ``cell`` with the step's ``draws``."""


class BadAdvice(UpstreamError, ValueError):
    """The instructor suggested a state outside the scene."""


def asks(reward: float) -> bool:
    """The study's rule: a negative reward asks the instructor (one interaction); otherwise the
    learner chooses by itself."""
    return reward < 0


@dataclass(frozen=True)
class Outcome:
    """What a perception means to the learner: its reward (Eq. 4) and whether it asks."""

    perception: Perception
    reward: int
    asks: bool


class Learnt(Protocol):
    """What a learner learns from in one step (:meth:`LearnerState.apply`): a :class:`StepRecord`,
    or a caregiver's record of the learner's step (``domain.caregiver.CaregiverStep``)."""

    step: int
    state: int
    action: int  #: also the next state: the cell looked at
    next_action: int
    reward: int
    energy_next: int
    cumulative_reward: int
    suggestion: int | None  #: the next action, when it is an instructor's suggestion


class LearnerState:
    """Q, the current state/action and the running totals; rebuilt from the records on resume.

    Its rule is SARSA (Eq. 3): :meth:`values` (what it chooses epsilon-greedily from),
    :meth:`td_error`, :meth:`td_error_after` and :meth:`learn`, which a subclass may change
    (bench/gym_compare.py's Q-learning and bandit); the rest is the study's protocol.
    ``q``: its initial Q (e.g. a trust component), instead of the seed tree's draw.
    """

    def __init__(self, params: LearnerParams, n_states: int, seed: int, *, q: Any = None) -> None:
        self.params, self.n_states, self.seed = params, int(n_states), int(seed)
        self.q = initial_q(n_states, params, draw_rng(seed, 0, "q")) if q is None else np.array(q, dtype=np.float64)
        self.initial_state = initial_state(seed, n_states)
        self.energy_total = np.zeros(n_states)
        self.visits = np.zeros(n_states, dtype=np.int64)
        self.cumulative = 0
        self.interactions = 0
        self.steps_done = 0
        self.state = self.initial_state
        self.action = -1
        self.energy = 0
        self.follows = False

    def draws(self, step: int) -> StepDraws:
        return StepDraws(self.seed, step, self.n_states)

    # -- the rule: SARSA ------------------------------------------------------------------

    def values(self, state: int) -> np.ndarray:
        """The action values it chooses from at ``state``: its Q row."""
        return self.q[state]

    def td_error(self, s: int, a: int, r: int, s2: int, a2: int) -> float:
        """r + gamma Q(s', a') - Q(s, a)."""
        return td_error(self.q, s, a, r, s2, a2, self.params.gamma)

    def td_error_after(self, td: float, s: int, a: int, r: int, s2: int, a2: int) -> float:
        """The TD error taken again after :meth:`learn` (what the study recorded), from ``td``, the one before."""
        return td_error_after(td, (s, a) == (s2, a2), self.params)

    def learn(self, s: int, a: int, r: int, s2: int, a2: int) -> None:
        """Eq. 3 on Q."""
        sarsa_update(self.q, s, a, r, s2, a2, self.params)

    # -- the protocol ---------------------------------------------------------------------

    def choose(self, state: int, draws: StepDraws) -> tuple[int, bool]:
        """(action, explored): epsilon-greedy on :meth:`values` with the step's draws."""
        return draws.action(self.values(state), self.params.epsilon)

    def begin(self, first: Perception, *, follows: bool = False) -> None:
        """Account for the initial perception and choose the first action (step 0's draws);
        ``follows``: it walks another learner's path (a caregiver's), whose actions are not its
        own choice (:meth:`follow`)."""
        self._perceived(first.cell, first.energy)
        self.state, self.energy, self.follows = first.cell, first.energy, follows
        if not follows:
            self.action, _ = self.choose(self.state, self.draws(0))

    def _perceived(self, cell: int, energy: int) -> None:
        self.energy_total[cell] += energy
        self.visits[cell] += 1

    def outcome(self, seen: Perception, *, alone: bool = False) -> Outcome:
        """The reward of ``seen`` against the current state's energy (Eq. 4), and whether the
        learner asks its instructor (:func:`asks`; never ``alone``)."""
        r = reward(self.energy, seen.energy)
        return Outcome(seen, r, not alone and asks(r))

    def record(self, outcome: Outcome, draws: StepDraws, advice: int | None = None, *,
               chosen: tuple[str | None, dict] | None = None) -> StepRecord:
        """The next step's record from the outcome of its look at the current action, its draws
        and the instructor's advice (required when it asks, ignored otherwise); ``chosen``, in a
        session of several instructors: whom it asked and their trust (:meth:`Chooser.consult`). Pure."""
        if outcome.perception.cell != self.action:
            raise ValueError(f"the learner looked at cell {outcome.perception.cell}, not at its action {self.action}")
        if not outcome.asks:
            a_next, explored = self.choose(self.action, draws)
            return self._record(outcome, self.action, a_next, None, explored, chosen)
        if advice is None:
            raise ValueError("a negative reward asks the instructor: give its advice")
        if not 0 <= advice < self.n_states:
            raise BadAdvice(f"instructor suggested {advice}, outside 0..{self.n_states - 1}")
        return self._record(outcome, self.action, int(advice), int(advice), False, chosen)

    def follow(self, seen: Perception, next_action: int) -> StepRecord:
        """Its record of a step along another learner's path: that learner's action (the cell
        ``seen`` looked at) and next action, its own perception and reward. Pure."""
        return self._record(self.outcome(seen, alone=True), seen.cell, int(next_action), None, False)

    def _record(self, outcome: Outcome, a: int, a_next: int, suggestion: int | None, explored: bool,
                chosen: tuple[str | None, dict] | None = None) -> StepRecord:
        s, seen, r = self.state, outcome.perception, outcome.reward
        td = self.td_error(s, a, r, a, a_next)
        asked_instructor, trust = chosen if chosen is not None else (None, None)
        return StepRecord(
            step=self.steps_done + 1, state=s, action=a, next_state=a, next_action=a_next,
            energy_state=self.energy, energy_next=seen.energy, reward=r, cumulative_reward=self.cumulative + r,
            td_error=td, asked=outcome.asks, suggestion=suggestion, explored=explored, relation=seen.relation,
            recalled=seen.recalled, overlap=seen.overlap, frame=seen.frame,
            td_error_after=self.td_error_after(td, s, a, r, a, a_next), asked_instructor=asked_instructor,
            trust=trust,
        )

    def apply(self, record: Learnt) -> None:
        """Learn from one step: the live path after each step, and the replay on resume."""
        s, a, a2 = record.state, record.action, record.next_action
        if record.step != self.steps_done + 1 or s != self.state or (a != self.action and not self.follows):
            raise ValueError(f"step {record.step} ({s}, {a}) does not follow step {self.steps_done} "
                             f"({self.state}, {self.action}): records out of order")
        self.learn(s, a, record.reward, a, a2)
        self._perceived(a, record.energy_next)
        self.cumulative = record.cumulative_reward
        self.interactions += int(record.suggestion is not None)
        self.steps_done = record.step
        self.state, self.action, self.energy = a, a2, record.energy_next

    def final(self) -> dict:
        return {"q": self.q.tolist(), "energy_total": self.energy_total.tolist(), "visits": self.visits.tolist()}


async def perceive(world: World, cell: int, draws: StepDraws) -> Perception:
    """Look at ``cell``: say the command, the screen shows the cell, film it, recall the film."""
    command = f"Open {cell}"
    await world.robot.say(command)
    # the screen hears the spoken command (what a speech recogniser hands over)
    frame = await world.screen.command(command)
    image = await world.robot.capture(draws.camera_rng())
    answer = await world.memory.recall(image, seed=draws.recall_seed)
    return Perception(cell, answer.energy, answer.relation, answer.recalled, answer.overlap, frame)


async def direct(what: str, fn: Callable[..., Awaitable[T]], *args: Any, **kwargs: Any) -> T:
    """Call ``fn`` once (the :data:`Calls` of a world with nothing to wait for)."""
    return await fn(*args, **kwargs)


#: how a step makes its calls into the world, ``calls(what, fn, *args, **kwargs)``: the
#: perception (as one: on a retry the screen is told again what to show), the instructor's
#: advice and a follower's report; the agent's session pauses and retries them when a service
#: or the robot went away
Calls = Callable[..., Awaitable[Any]]

#: what a driver does with each step once the learner has learnt from it (keep it, store it,
#: show progress); may be a coroutine function
OnStep = Callable[[StepRecord], Awaitable[None] | None]


async def step(place: Place, learner: LearnerState, draws: StepDraws, calls: Calls = direct,
               chooser: Chooser | None = None) -> StepRecord:
    """The learner's next step in ``place`` (not yet applied: see :meth:`LearnerState.apply`):
    it looks at its action, asks the instructor when the outcome says so (of several, the one
    ``chooser`` names: the place's instructor when it is a :class:`Chooser`), and records."""
    outcome = learner.outcome(await calls("a perception", place.perceive, learner.action, draws),
                              alone=place.instructor is None)
    instructor, chosen = place.instructor, None
    if chooser is not None:
        chosen = chooser.consult(draws.step, outcome.reward, outcome.asks, draws)
        instructor = chooser.instructor(chosen[0]) if chosen[0] is not None else None
    advice = None
    if outcome.asks:
        advice = await calls("the instructor", instructor.suggest, learner.action, **_advice_kwargs(instructor, draws))
    return learner.record(outcome, draws, advice, chosen=chosen)


async def run_learner(place: Place, learner: LearnerState, iterations: int, *, calls: Calls = direct,
                      on_step: OnStep | None = None) -> LearnerState:
    """The learning loop, whoever drives it: step the begun ``learner`` in ``place`` until it has
    made ``iterations`` steps (a learner rebuilt from its records continues where it stopped).
    Each step is taken (:func:`step`), learnt (:meth:`LearnerState.apply`), handed to ``on_step``
    and then told to the instructor if it learns alongside (a :class:`Follower`)."""
    # what the instructor is, once a run (a Protocol's isinstance costs more than a step's choice)
    chooser = place.instructor if isinstance(place.instructor, Chooser) else None
    follower = place.instructor if isinstance(place.instructor, Follower) else None
    while learner.steps_done < iterations:
        record = await step(place, learner, learner.draws(learner.steps_done + 1), calls, chooser)
        learner.apply(record)
        if on_step is not None:
            result = on_step(record)
            if result is not None:
                await result
        if follower is not None:
            await calls("the instructor", follower.observe, record)
    return learner


def run_sync(coroutine: Coroutine[Any, Any, T]) -> T:
    """The result of a coroutine that never suspends (a step in a world of core modules),
    without an event loop; RuntimeError if it does suspend."""
    try:
        coroutine.send(None)
    except StopIteration as done:
        return done.value
    coroutine.close()
    raise RuntimeError("run_sync: the coroutine suspended (its world waits on I/O): run it on an event loop")
