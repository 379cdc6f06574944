"""The instructor service's JSON, shared by the service and its client (``client.py``)."""

from __future__ import annotations

from datetime import datetime
from typing import Literal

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


class CaregiverSuggestion(Suggestion):
    """A caregiver's advice: also the session it advises and where the advice came from."""

    session: str = Field(description="the learner session it advises")
    source: Literal["tom", "q"] = Field(description='"tom": its theory of mind of the learner (the learner\'s '
                                        'best rewarded transition); "q": its own Q matrix')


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


#: a session id as the agent makes them (and what a caregiver accepts)
SESSION_PATTERN = r"^[A-Za-z0-9_.-]{1,64}$"


class CaregiverCreate(BaseModel):
    """``POST /instructors/{caregiver}/sessions``: a caregiver for a learner session; it looks at ``state``."""

    model_config = {"extra": "forbid"}

    session: str = Field(pattern=SESSION_PATTERN, description="the learner session's id")
    seed: int = Field(ge=0, le=2**53 - 1, description="the learner run's seed (the agent's are below 2**53, "
                      "what every JSON reader keeps exactly): the caregiver's draws are a child of its seed tree")
    state: int = Field(ge=0, description="the learner's initial cell (the caregiver's first look)")
    trust: list[list[float]] | None = Field(
        None, description="the trust component (caregiver-trust, caregiver-tom): an n x n Q matrix; default "
        "the service's TRUSTLAB_INSTRUCTORS_TRUST_FILE")


class CaregiverReport(BaseModel):
    """``POST /instructors/{caregiver}/sessions/{session}/steps``: one learner step (fields of its step record)."""

    model_config = {"extra": "ignore"}  # a whole step record may be posted as it is

    step: int = Field(ge=1, description="1-based, in order")
    state: int = Field(ge=0)
    action: int = Field(ge=0, description="the cell the learner looked at")
    next_action: int = Field(ge=0, description="its next action (taken or suggested)")
    reward: Literal[-1, 1] = Field(description="the learner's reward of the step, +1 or -1")
    asked: bool = Field(False, description="the learner asked (took a suggestion)")
    suggestion: int | None = Field(None, ge=0)


class CaregiverStepInfo(BaseModel):
    """The caregiver's record of a learner step: its own look, reward and update."""

    step: int
    state: int
    action: int
    next_action: int
    learner_reward: int
    suggestion: int | None
    source: str | None
    energy_state: int
    energy_next: int
    reward: int
    cumulative_reward: int
    td_error: float
    relation: str
    recalled: str | None
    frame: int


class CaregiverInfo(BaseModel):
    """``GET /instructors/{caregiver}/sessions/{session}``: a caregiver's state."""

    instructor: str
    kind: str
    session: str
    steps: int = Field(description="learner steps reported")
    state: int = Field(description="the cell it looked at last")
    cumulative_reward: int = Field(description="its own cumulative reward")
    suggestions: int
    q: list[list[float]]
    tom: list[list[float]] = Field(description="the learner's rewards summed per transition s -> a")
