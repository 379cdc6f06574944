"""One learning session: the async loop of perceive -> reward -> ask or choose -> update.

The learner's randomness for step ``k`` is drawn from ``default_rng([seed, k])`` in a
fixed order, whatever branch the step takes, and the Q matrix is rebuilt from the
recorded steps on resume. So a session resumed after a crash continues exactly as
the uninterrupted one would have, and the same seed gives the same session.
"""

from __future__ import annotations

import asyncio
import logging
import random
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from tenacity import AsyncRetrying, retry_if_exception, stop_after_delay, wait_random_exponential

from clients.pepper.robot import Robot, RobotError
from services.common.client import ServiceError
from services.common.imaging import encode_jpeg, encode_png, encode_pnm, pnm_media_type
from services.instructors.client import InstructorsClient
from services.memory.client import MemoryClient
from services.screen.client import ScreenClient

from .sarsa import LearnerParams, epsilon_greedy, initial_q, reward, sarsa_update, td_error
from .store import Store

log = logging.getLogger("trustlab.agent")


@dataclass(frozen=True)
class SessionConfig:
    instructor: str
    iterations: int
    seed: int
    n_states: int
    robot: str = "sim"
    learner: LearnerParams = field(default_factory=LearnerParams)
    instructor_params: dict[str, Any] = field(default_factory=dict)
    run: int | None = None  #: the run's index within its experiment
    scene: dict[str, Any] = field(default_factory=dict)  #: rows, cols, stored_cells, fingerprint
    camera: dict[str, Any] = field(default_factory=dict)  #: CameraModel fields of a simulated robot

    def as_dict(self) -> dict:
        return {"instructor": self.instructor, "iterations": self.iterations, "seed": self.seed,
                "n_states": self.n_states, "robot": self.robot, "learner": self.learner.as_dict(),
                "instructor_params": self.instructor_params, "run": self.run,
                "scene": self.scene, "camera": self.camera}

    @classmethod
    def from_dict(cls, d: dict) -> "SessionConfig":
        return cls(**{**d, "learner": LearnerParams(**d["learner"])})


@dataclass(frozen=True)
class StepDraws:
    """Everything random in one step, drawn up front in a fixed order."""

    explore: float
    random_action: int
    instructor_seed: int
    recall_seed: int
    camera_seed: int

    @classmethod
    def of(cls, seed: int, step: int, n_states: int) -> "StepDraws":
        rng = np.random.default_rng([seed, step])
        return cls(float(rng.random()), int(rng.integers(n_states)), int(rng.integers(2**31)),
                   int(rng.integers(2**31)), int(rng.integers(2**31)))


@dataclass(frozen=True)
class Perception:
    cell: int
    energy: int
    relation: str
    recalled: str | None
    overlap: float
    frame: int


def encode_camera_image(image: np.ndarray, image_format: str) -> tuple[bytes, str]:
    """The camera image as bytes for the memory service, and their media type.

    PNM is the raw pixels (~0.05 ms for 640x480); JPEG at quality 95 gives the same bits
    after preprocessing at a third of the bytes (~1 ms); PNG of a noisy image is slow (~20 ms).
    """
    if image_format == "pnm":
        return encode_pnm(image), pnm_media_type(image)
    if image_format == "jpeg":
        return encode_jpeg(image, 95), "image/jpeg"
    return encode_png(image), "image/png"


class World:
    """What a session acts on: the robot, the screen it looks at, its memory, its instructor."""

    def __init__(self, robot: Robot, screen: ScreenClient, memory: MemoryClient,
                 instructors: InstructorsClient, image_format: str = "pnm") -> None:
        self.robot, self.screen, self.memory, self.instructors = robot, screen, memory, instructors
        self.image_format = image_format

    async def perceive(self, cell: int, draws: StepDraws) -> Perception:
        command = f"Open {cell}"
        await self.robot.say(command)
        # the screen hears the spoken command (what a speech recogniser hands over)
        frame = await self.screen.command(command)
        seed_camera = getattr(self.robot, "seed_camera", None)
        if seed_camera is not None:
            seed_camera(draws.camera_seed)
        image = await self.robot.capture()
        data, media_type = encode_camera_image(image, self.image_format)
        answer = await self.memory.recall_image(data, media_type=media_type, seed=draws.recall_seed)
        return Perception(cell, answer.energy, answer.relation, answer.recalled, answer.overlap, frame.frame)

    async def advice(self, instructor: str, state: int, seed: int, params: dict) -> int:
        suggestion = await self.instructors.suggest(instructor, state, seed=seed, **params)
        return suggestion.next_state


def _transient(exc: BaseException) -> bool:
    if isinstance(exc, ServiceError):
        return exc.unreachable or (exc.status or 0) >= 500
    return isinstance(exc, RobotError)


@dataclass
class RetryPolicy:
    """Bounded exponential backoff with jitter for a service or robot that went away."""

    give_up_after: float = 60.0
    initial: float = 0.05
    maximum: float = 5.0


class LearnerState:
    """Q, the current state/action and the running totals; rebuilt from records on resume."""

    def __init__(self, config: SessionConfig) -> None:
        self.config = config
        n = config.n_states
        start_rng = np.random.default_rng([config.seed, 0])
        self.q = initial_q(n, config.learner, start_rng)
        self.initial_state = int(start_rng.integers(n))
        self.energy_total = np.zeros(n)
        self.visits = np.zeros(n, dtype=np.int64)
        self.cumulative = 0
        self.interactions = 0
        self.steps_done = 0
        self.state = self.initial_state
        self.action = -1
        self.energy = 0

    def begin(self, first: Perception) -> None:
        """Account for the initial perception and choose the first action."""
        self._perceived(first.cell, first.energy)
        self.energy = first.energy
        draws = StepDraws.of(self.config.seed, 0, self.config.n_states)
        self.action, _ = epsilon_greedy(self.q[self.state], self.config.learner.epsilon,
                                        draws.explore, draws.random_action)

    def _perceived(self, cell: int, energy: int) -> None:
        self.energy_total[cell] += energy
        self.visits[cell] += 1

    def apply(self, record: dict) -> None:
        """Replay one recorded step (also the live path after each step)."""
        s, a, s2, a2 = record["state"], record["action"], record["next_state"], record["next_action"]
        assert s == self.state and a == self.action, "records out of order"
        sarsa_update(self.q, s, a, record["reward"], s2, a2, self.config.learner)
        self._perceived(s2, record["energy_next"])
        self.cumulative = record["cumulative_reward"]
        self.interactions += int(record["asked"])
        self.steps_done = record["step"]
        self.state, self.action, self.energy = s2, a2, record["energy_next"]

    def final(self) -> dict:
        return {"q": self.q.tolist(), "energy_total": self.energy_total.tolist(),
                "visits": self.visits.tolist()}


StepCallback = Callable[[dict], Awaitable[None] | None]


class SessionRunner:
    def __init__(self, session_id: str, config: SessionConfig, store: Store, world: World,
                 retry: RetryPolicy | None = None, on_step: StepCallback | None = None) -> None:
        self.id, self.config, self.store, self.world = session_id, config, store, world
        self.retry = retry or RetryPolicy()
        self.on_step = on_step

    async def _call(self, what: str, fn, *args):
        # the first attempt outside the retry loop: it nearly always succeeds, and setting up
        # tenacity's loop costs ~35 us a call (two or three calls a step)
        try:
            return await fn(*args)
        except Exception as exc:
            if not _transient(exc):
                raise
            return await self._retry(what, fn, args, exc)

    async def _retry(self, what: str, fn, args: tuple, error: BaseException):
        """Retry ``fn`` after a transient failure ``error``, the session paused meanwhile."""
        reason = f"waiting for {what}: {error}"
        log.warning("session %s paused, %s", self.id, reason)
        self.store.set_status(self.id, "paused", error=reason)
        await asyncio.sleep(random.uniform(0, self.retry.initial))  # jittered, as tenacity's waits are
        async for attempt in AsyncRetrying(
            retry=retry_if_exception(_transient),
            wait=wait_random_exponential(multiplier=self.retry.initial, max=self.retry.maximum),
            stop=stop_after_delay(self.retry.give_up_after),
            reraise=True,
        ):
            with attempt:
                result = await fn(*args)
        self.store.set_status(self.id, "running")
        return result

    async def run(self) -> None:
        cfg = self.config
        learner = LearnerState(cfg)
        row = self.store.session(self.id)
        if row["start"] is None:
            first = await self._call("the first perception", self.world.perceive, learner.initial_state,
                                     StepDraws.of(cfg.seed, 0, cfg.n_states))
            self.store.set_start(self.id, first.__dict__)
            start = first
        else:
            start = Perception(**row["start"])
        learner.begin(start)
        for record in self.store.steps(self.id):
            learner.apply(record)
        if learner.steps_done:
            log.info("session %s resumes after step %d", self.id, learner.steps_done)
        while learner.steps_done < cfg.iterations:
            record = await self.step(learner)
            self.store.record_step(self.id, record)
            learner.apply(record)
            if self.on_step is not None:
                result = self.on_step(record)
                if result is not None:
                    await result
            # in-process (ASGI transports) a step's awaits may all complete without suspending:
            # give the loop a turn each step, so other sessions, progress polls and cancellation run
            await asyncio.sleep(0)
        self.store.set_status(self.id, "done", final=learner.final())

    async def step(self, learner: LearnerState) -> dict:
        cfg = self.config
        k = learner.steps_done + 1
        draws = StepDraws.of(cfg.seed, k, cfg.n_states)
        s, a = learner.state, learner.action
        seen = await self._call("a perception", self.world.perceive, a, draws)
        r = reward(learner.energy, seen.energy)
        asked, suggestion, explored = r < 0, None, False
        if asked:
            suggestion = await self._call("the instructor", self.world.advice, cfg.instructor, a,
                                          draws.instructor_seed, cfg.instructor_params)
            if not 0 <= suggestion < cfg.n_states:
                raise ServiceError(f"instructor suggested {suggestion}, outside 0..{cfg.n_states - 1}",
                                   url="instructor")
            a_next = suggestion
        else:
            a_next, explored = epsilon_greedy(learner.q[a], cfg.learner.epsilon, draws.explore,
                                              draws.random_action)
        td = td_error(learner.q, s, a, r, a, a_next, cfg.learner.gamma)
        return {
            "step": k, "state": s, "action": a, "next_state": a, "next_action": a_next,
            "energy_state": learner.energy, "energy_next": seen.energy, "reward": r,
            "cumulative_reward": learner.cumulative + r, "td_error": td,
            "asked": asked, "suggestion": suggestion, "explored": explored,
            "relation": seen.relation, "recalled": seen.recalled, "overlap": seen.overlap,
            "frame": seen.frame,
        }
