"""The agent's control API models, shared with its client."""

from __future__ import annotations

from copy import copy
from typing import Annotated, Any, Literal

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    StrictInt,
    TypeAdapter,
    ValidationInfo,
    create_model,
    field_validator,
)

from domain.metrics import STUDY_INSTRUCTORS
from domain.params import bounds
from domain.sarsa import learner_fields
from domain.trust import MODELS
from domain.values import SAFE_INT, whole_number

#: queued: waiting for a slot; running: stepping; paused: waiting for a lost service;
#: done, failed, cancelled: ended (cancelled sessions are never resumed)
Status = Literal["queued", "running", "paused", "done", "failed", "cancelled"]
STATUSES: tuple[str, ...] = Status.__args__

#: requests are read strictly: ``"gamma": false`` or ``"iterations": "5"`` is a 422, not 0 or 5
STRICT = ConfigDict(strict=True)


#: an integer field of a request: 5 and 5.0, not "5" or true
Whole = Annotated[StrictInt, BeforeValidator(whole_number)]


def _camera_schema(schema: dict[str, Any]) -> None:
    """What the OpenAPI document says ``camera`` takes: CameraModel's fields, each of its type
    (the model's own checks across fields, e.g. a (low, high) range in order, answer 422)."""
    from clients.pepper.camera import CameraModel  # numpy, OpenCV: only for a document

    schema.update(properties=TypeAdapter(CameraModel).json_schema()["properties"], additionalProperties=False)


def _check_robot(spec: str) -> str:
    from clients.pepper.robot import check_robot_spec  # OpenCV (the simulated robots' cameras): only when named

    return check_robot_spec(spec)


def _robot_schema(schema: dict[str, Any]) -> None:
    """What the OpenAPI document says ``robot`` takes: the pattern of the same check."""
    from clients.pepper.robot import robot_spec_pattern

    schema["pattern"] = robot_spec_pattern()


#: a robot: a simulated one (``sim``, ``sim:nao``, ...) or a NAOqi URL, checked (and normalised)
#: by the robot's own check, clients.pepper.robot.check_robot_spec, whose pattern the document shows
RobotSpec = Annotated[str, AfterValidator(_check_robot), Field(json_schema_extra=_robot_schema)]
#: what a request's ``robot`` says of itself (its pattern names the simulated robots)
ROBOT_HELP = ('a simulated robot ("sim": Pepper, "sim:<profile>") or "tcp://HOST:PORT" (or tcps://) of a NAOqi '
              "robot; default: the agent's (TRUSTLAB_AGENT_ROBOT)")


#: the learner's parameters as the API takes them: LearnerParams' own fields (the one declaration:
#: defaults, bounds, help), read strictly (the set's own check, q_low < q_high, is the session's)
Learner = create_model("Learner", __config__=STRICT,
                       **{name: (info.annotation, copy(info)) for name, info in learner_fields().items()})


class InstructorEntry(BaseModel):
    """One instructor of a choosing session: a name the instructor service offers, its label in the
    records (default: its name; labels are distinct) and its query parameters."""

    model_config = STRICT

    name: str = Field(min_length=1, max_length=100, examples=["scheduled"])
    label: str | None = Field(None, min_length=1, max_length=100,
                              description="its name in the step records (asked_instructor, trust); default: name")
    params: dict[str, float | int | str] = Field(
        default_factory=dict, description='its query parameters, e.g. {"reliability": 1, "reliability_after": 0, '
        '"after": 250} for scheduled')


def _models_help() -> str:
    return "; ".join(f"{name}: {cls.summary} ({', '.join(_field_help(cls))})" for name, cls in MODELS.items())


def _field_help(cls) -> list[str]:
    from domain.params import fields_of, interval

    return [f"{k} {interval(bounds(f)) or f.annotation.__name__}, default {f.default}"
            for k, f in fields_of(cls.Params).items()]


class TrustModelSpec(BaseModel):
    """The trust model of a choosing session (domain.trust.MODELS) and its parameters."""

    model_config = STRICT

    name: Literal[tuple(MODELS)] = Field(description="the model: " + ", ".join(MODELS))  # type: ignore[valid-type]
    params: dict[str, float | int | bool] = Field(
        default_factory=dict, description="the model's parameters (defaults for those left out): " + _models_help())


def _shortcut(name: str) -> Any:
    return Field(None, description=f"shortcut for learner.{name}", **bounds(learner_fields()[name]))


class SessionCreate(BaseModel):
    model_config = STRICT

    instructor: str = Field("reliable", min_length=1, max_length=100,
                            examples=list(STUDY_INSTRUCTORS))
    iterations: Whole = Field(500, ge=1, le=1_000_000)
    seed: Whole = Field(1, ge=0, le=SAFE_INT)
    robot: RobotSpec | None = Field(None, description=ROBOT_HELP)
    learner: Learner = Field(default_factory=Learner)
    instructor_params: dict[str, float | int | str] = Field(
        default_factory=dict, description='extra query parameters, e.g. {"reliability": 0.7} for mixed')
    camera: dict[str, Any] = Field(
        default_factory=dict, description='the simulated camera\'s model, e.g. {"noise_sigma": 8, '
        '"max_yaw_deg": 6} (fields of clients.pepper.camera.CameraModel)', json_schema_extra=_camera_schema)
    epsilon: float | None = _shortcut("epsilon")
    mu: float | None = _shortcut("mu")
    gamma: float | None = _shortcut("gamma")
    instructors: list[str | InstructorEntry] | None = Field(
        None, min_length=2, max_length=20, description="a choosing session: the instructors the robot chooses "
        "among on each negative reward (names, or entries with a label and params), with trust_model; "
        "`instructor` is then ignored. Default: one instructor, the study's protocol")
    trust_model: TrustModelSpec | None = Field(
        None, description="the trust model that chooses whom to ask, with instructors", examples=[{"name": "thompson"}])

    def learner_params(self) -> dict:
        overrides = {k: v for k, v in (("epsilon", self.epsilon), ("mu", self.mu), ("gamma", self.gamma))
                     if v is not None}
        return self.learner.model_dump() | overrides


class SessionCreated(BaseModel):
    id: str
    status: Status


class SessionInfo(BaseModel):
    id: str
    status: Status
    steps_done: int
    iterations: int
    cumulative_reward: int
    interactions: int
    instructor: str
    seed: int
    robot: str
    experiment_id: str | None = None
    error: str | None = None
    queue_position: int | None = Field(None, description="while queued: its place in the queue (1 starts next)")
    config: dict[str, Any]


def shard_positions(total: int, index: int, count: int) -> range:
    """The runs of shard [index, count]: their positions k in the (instructor, run) order of
    an experiment of ``total`` runs (k = instructor * runs + run), those with k % count == index."""
    return range(index, total, count)


class ExperimentCreate(BaseModel):
    model_config = STRICT

    instructors: list[str] = Field(list(STUDY_INSTRUCTORS), min_length=1, max_length=50)
    runs: Whole = Field(5, ge=1, le=1000)
    iterations: Whole = Field(500, ge=1, le=1_000_000)
    seed: Whole = Field(1, ge=0, le=SAFE_INT)
    robot: RobotSpec | None = Field(None, description=ROBOT_HELP)
    learner: Learner = Field(default_factory=Learner)
    instructor_params: dict[str, float | int | str] = Field(
        default_factory=dict, description="query parameters for every instructor of the experiment")
    params_by_instructor: dict[str, dict[str, float | int | str]] = Field(
        default_factory=dict, description='per instructor, on top: {"mixed": {"reliability": 0.7}}')
    trust_model: TrustModelSpec | None = Field(
        None, description="choosing sessions: each run is one session over all the instructors, this model "
        "choosing whom to ask (runs sessions, not instructors x runs)")
    camera: dict[str, Any] = Field(default_factory=dict, description="the simulated camera's model",
                                   json_schema_extra=_camera_schema)
    shard: tuple[Whole, Whole] | None = Field(  # lax for the pair: JSON has arrays, not tuples
        None, strict=False, examples=[[0, 2]], json_schema_extra={"prefixItems": [
            {"type": "integer", "minimum": 0, "maximum": 999}, {"type": "integer", "minimum": 1, "maximum": 1000}]},
        description="[index, count]: only the runs at the positions k of the "
        "(instructor, run) order with k % count == index, each seeded and configured as in the whole "
        "experiment (count processes, one shard each, give the whole experiment); default: every run")

    @field_validator("shard")
    @classmethod
    def _shard(cls, v: tuple[int, int] | None, info: ValidationInfo) -> tuple[int, int] | None:
        if v is None:
            return v
        index, count = v
        if not 0 <= index < count <= 1000:
            raise ValueError(f"shard [{index}, {count}]: give [index, count] with 0 <= index < count <= 1000")
        sessions = 1 if info.data.get("trust_model") is not None else len(info.data.get("instructors", ()))
        total = sessions * info.data.get("runs", 0)
        if total and index >= total:  # (instructors and runs are checked first; absent if invalid)
            raise ValueError(f"shard [{index}, {count}] holds no run: the experiment has {total} run(s), "
                             f"at positions 0 to {total - 1}")
        return v


class ExperimentInfo(BaseModel):
    id: str
    status: Literal["running", "done", "failed", "cancelled"]
    steps_done: int
    steps_total: int
    counts: dict[Status, int] = Field(default_factory=dict, description="how many of its sessions are queued, "
                                      "running, paused, done, failed, cancelled")
    sessions: list[SessionInfo]
    summary: dict[str, Any] | None = Field(None, description="summary.json once every session is done")
