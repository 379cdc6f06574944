"""A session's world over the services' clients (over HTTP): the screen, the memory and the
instructor as the step sees them (``domain.step.World``), each call one client call. The
core's world (trustlab/core.py) is the same interfaces over the services' core modules."""

from __future__ import annotations

from typing import Any

import numpy as np

from domain.caregiver import CAREGIVERS
from domain.step import Robot, StepRecord, World
from domain.trust.panel import build_panel
from services.instructors.client import InstructorsClient
from services.memory.client import MemoryClient
from services.memory.schemas import RecallResponse
from services.screen.client import ScreenClient

from .session import SessionConfig, encode_camera_image


class ClientScreen:
    """The step's screen over the screen service (a session's monitor)."""

    def __init__(self, client: ScreenClient) -> None:
        self.client = client

    async def command(self, text: str) -> int:
        return (await self.client.command(text)).frame


class ClientMemory:
    """The step's memory over the memory service: the camera image sent as ``image_format``."""

    def __init__(self, client: MemoryClient, image_format: str = "pnm") -> None:
        self.client, self.image_format = client, image_format

    async def recall(self, image: np.ndarray, *, seed: int) -> RecallResponse:
        data, media_type = encode_camera_image(image, self.image_format)
        return await self.client.recall_image(data, media_type=media_type, seed=seed)


class ClientInstructor:
    """The step's instructor over the instructor service: one instructor with its params, told the
    learner's step (``?step=``: advice on a schedule reads it, the others ignore it)."""

    takes_step = True

    def __init__(self, client: InstructorsClient, name: str, params: dict[str, Any]) -> None:
        self.client, self.name, self.params = client, name, params

    async def suggest(self, state: int, *, seed: int, step: int | None = None) -> int:
        extra = {} if step is None else {"step": step}
        return (await self.client.suggest(self.name, state, seed=seed, **self.params, **extra)).next_state


class ClientCaregiver:
    """The step's instructor when it is a caregiver robot of the instructor service: it advises this
    session (``session=ID``) and is told the session's start and each step (a :class:`Follower`)."""

    def __init__(self, client: InstructorsClient, name: str, session_id: str) -> None:
        self.client, self.name, self.session_id = client, name, session_id

    async def suggest(self, state: int, *, seed: int) -> int:
        return (await self.client.suggest(self.name, state, session=self.session_id)).next_state

    async def begin(self, state: int, seed: int) -> None:
        await self.client.create_caregiver(self.name, self.session_id, seed=seed, state=state)

    async def observe(self, record: StepRecord) -> None:
        await self.client.report_step(self.name, self.session_id, record.as_dict())


def client_world(robot: Robot, screen: ScreenClient, memory: MemoryClient, instructors: InstructorsClient,
                 config: SessionConfig, image_format: str = "pnm", session_id: str | None = None) -> World:
    """A session's world over the services' clients (``session_id``: the session a caregiver advises)."""
    if config.choosing:
        instructor = build_panel(config.instructors, config.trust_model,
                                 lambda name, params: ClientInstructor(instructors, name, params))
    elif config.instructor in CAREGIVERS and session_id is not None:
        instructor = ClientCaregiver(instructors, config.instructor, session_id)
    else:
        instructor = ClientInstructor(instructors, config.instructor, config.instructor_params)
    return World(robot, ClientScreen(screen), ClientMemory(memory, image_format), instructor)
