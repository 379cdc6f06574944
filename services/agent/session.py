"""One learning session: the learning loop (domain/step.py ``run_learner``) over the
services' clients, its calls retried while a service or the robot is away, its records in
the store.

Every draw of step ``k`` comes from the run's seed tree (``step.StepDraws``), whatever
branch the step takes, and Q is rebuilt from the recorded steps on resume (before the loop). So a session
resumed after a crash continues exactly as the uninterrupted one would have, and the same
seed gives the same session.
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

from clients.pepper.robot import RobotError
from domain.imaging import encode_jpeg, encode_png, encode_pnm, pnm_media_type
from domain.sarsa import LearnerParams
from domain.step import Follower, LearnerState, Perception, StepRecord, World, perceive, run_learner
from domain.trust.panel import Panel
from services.common.errors import ServiceError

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
    #: the perception of the memory the session was created on (its PerceptionInfo; empty in
    #: sessions recorded before memories described it)
    memory: dict[str, Any] = field(default_factory=dict)
    #: a choosing session: its instructors ({"name", "label", "params"}, domain.trust.panel's entries)
    #: and the trust model choosing among them ({"name", "params"}); ``instructor`` is then the model's
    #: name. Empty and None: one instructor, the study's protocol
    instructors: list[dict[str, Any]] = field(default_factory=list)
    trust_model: dict[str, Any] | None = None

    @property
    def choosing(self) -> bool:
        return self.trust_model is not None

    def as_dict(self) -> dict:
        d = {"instructor": self.instructor, "iterations": self.iterations, "seed": self.seed,
             "n_states": self.n_states, "robot": self.robot, "learner": self.learner.as_dict(),
             "instructor_params": self.instructor_params, "run": self.run,
             "scene": self.scene, "camera": self.camera, "memory": self.memory}
        if self.choosing:  # (a session of one instructor keeps the configuration it always had)
            d |= {"instructors": self.instructors, "trust_model": self.trust_model}
        return d

    @classmethod
    def from_dict(cls, d: dict) -> SessionConfig:
        return cls(**{**d, "learner": LearnerParams(**d["learner"])})


def encode_camera_image(image: np.ndarray, image_format: str) -> tuple[bytes, str]:
    """The camera image as bytes for the memory service, and their media type.

    PNM is the raw pixels, the cheapest; JPEG at quality 95 gives the same bits after
    preprocessing at a third of the bytes, for a slow link; PNG of a noisy image is slow.
    """
    if image_format == "pnm":
        return encode_pnm(image), pnm_media_type(image)
    if image_format == "jpeg":
        return encode_jpeg(image, 95), "image/jpeg"
    return encode_png(image), "image/png"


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


StepCallback = Callable[[dict], Awaitable[None] | None]


class SessionRunner:
    def __init__(self, session_id: str, config: SessionConfig, store: Store, world: World,
                 retry: RetryPolicy | None = None, on_step: StepCallback | None = None) -> None:
        self.id, self.config, self.store, self.world = session_id, config, store, world
        self.retry = retry or RetryPolicy()
        self.on_step = on_step

    async def _call(self, what: str, fn, *args, **kwargs):
        # the first attempt outside the retry loop: it nearly always succeeds, and setting up
        # tenacity's loop costs more than the call itself on the core (one or two calls a step)
        try:
            return await fn(*args, **kwargs)
        except Exception as exc:
            if not _transient(exc):
                raise
            return await self._retry(what, fn, args, kwargs, exc)

    async def _retry(self, what: str, fn, args: tuple, kwargs: dict, error: BaseException):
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
                result = await fn(*args, **kwargs)
        self.store.set_status(self.id, "running")
        return result

    async def run(self) -> None:
        cfg = self.config
        learner = LearnerState(cfg.learner, cfg.n_states, cfg.seed)
        row = self.store.session(self.id)
        if row["start"] is None:
            start = await self._call("the first perception", perceive, self.world, learner.initial_state,
                                     learner.draws(0))
            self.store.set_start(self.id, start.__dict__)
        else:
            start = Perception(**row["start"])
        learner.begin(start)
        recorded = [StepRecord.from_dict(record) for record in self.store.steps(self.id)]
        for record in recorded:
            learner.apply(record)
        if isinstance(self.world.instructor, Panel):  # its trust model, rebuilt by replaying the records
            self.world.instructor.replay(recorded, learner.draws)
        follower = self.world.instructor if isinstance(self.world.instructor, Follower) else None
        if follower is not None:  # a caregiver: told the start and the steps so far (again, on resume)
            await self._call("the instructor", follower.begin, learner.initial_state, cfg.seed)
            for record in recorded:
                await self._call("the instructor", follower.observe, record)
        if learner.steps_done:
            log.info("session %s resumes after step %d", self.id, learner.steps_done)
        await run_learner(self.world, learner, cfg.iterations, calls=self._call, on_step=self._recorded)
        self.store.set_status(self.id, "done", final=learner.final())

    async def _recorded(self, record: StepRecord) -> None:
        """A step, once learnt: in the store, then to whoever watches the session."""
        as_dict = record.as_dict()
        self.store.record_step(self.id, as_dict)
        if self.on_step is not None:
            result = self.on_step(as_dict)
            if result is not None:
                await result
        # a step's awaits may all complete without suspending (in-process transports, the
        # core): give the loop a turn each step, so other sessions, progress polls and
        # cancellation run
        await asyncio.sleep(0)
