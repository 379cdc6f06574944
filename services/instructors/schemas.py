"""The instructor service's JSON, shared by the service and its client (``client.py``)."""

from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel, Field

#: header carrying a per-session seed, the same as ``?seed=`` (the query wins when both are sent)
SEED_HEADER = "X-TrustLab-Seed"


class InstructorInfo(BaseModel):
    name: str
    description: str
    params: dict[str, str] = Field(
        default_factory=dict, description="query parameters it takes -> what they mean"
    )


class InstructorList(BaseModel):
    """``GET /instructors``."""

    instructors: list[InstructorInfo]


class Suggestion(BaseModel):
    """``GET /instructors/{name}/suggest?state=S``: where the robot should look next."""

    instructor: str
    state: int
    next_state: int
    seed: int | None = Field(description="the seed that makes this answer repeat; null: a fresh draw")
    params: dict[str, float] = Field(
        default_factory=dict, description="the instructor's params, defaults filled"
    )
    scene: str = Field(description="fingerprint of the scene the advice is for")


class PendingQuestion(BaseModel):
    """A human suggestion waiting in the console."""

    request: int
    state: int
    asked_at: datetime
    expires_at: datetime


class ConsoleState(BaseModel):
    """``GET /console/pending``: the grid to draw and who is waiting."""

    rows: int
    cols: int
    pending: list[PendingQuestion]


class Answer(BaseModel):
    """``POST /console/answer``: a person's advice; ``request`` null answers the oldest question."""

    next_state: int
    request: int | None = None


class Answered(BaseModel):
    request: int
    state: int
    next_state: int


class Health(BaseModel):
    status: str = "ok"
    service: str = "instructors"
    screen_url: str
