"""A session's configuration from its request, and an experiment's runs as sessions: plain
functions of the request, read by the agent's manager (over HTTP) and by the core
(trustlab/core.py) alike."""

from __future__ import annotations

from clients.pepper.camera import CameraModel
from clients.pepper.profiles import camera_model, run_camera
from domain.errors import Invalid
from domain.sarsa import LearnerParams
from domain.step import run_seed
from domain.trust import model_params
from domain.trust.panel import panel_entries

from .schemas import ExperimentCreate, SessionCreate, shard_positions
from .session import SessionConfig


def session_camera(config: SessionConfig) -> CameraModel:
    """The simulated camera of a session, under the perception of the memory it was created on."""
    return run_camera(config.camera, config.robot, config.memory.get("profile"), config.seed)


#: the statuses of a session the agent resumes when it starts
UNFINISHED = ("running", "paused", "queued")


def session_config(req: SessionCreate | ExperimentCreate, instructor: str, seed: int, scene: dict,
                   iterations: int, run: int | None = None, *, default_robot: str = "sim",
                   memory: dict | None = None) -> SessionConfig:
    """A session's configuration from its request (InvalidParams if its learner or camera are);
    ``memory`` the perception of the memory it runs on."""
    learner = req.learner_params() if isinstance(req, SessionCreate) else req.learner.model_dump()
    instructor_params = dict(req.instructor_params)
    if isinstance(req, ExperimentCreate):
        instructor_params |= req.params_by_instructor.get(instructor, {})
    params = LearnerParams(**learner)  # InvalidParams (an Invalid) naming what is wrong
    camera_model(req.camera, req.robot or default_robot)
    entries, trust_model = choosing(req)
    if trust_model is not None:
        instructor = trust_model["name"]
    return SessionConfig(instructor=instructor, iterations=iterations, seed=seed,
                         n_states=scene["rows"] * scene["cols"], scene=scene,
                         robot=req.robot or default_robot, learner=params,
                         instructor_params=instructor_params, run=run, camera=dict(req.camera),
                         memory=dict(memory or {}), instructors=entries, trust_model=trust_model)


def choosing(req: SessionCreate | ExperimentCreate) -> tuple[list[dict], dict | None]:
    """(instructors, trust model) of a choosing request, checked (Invalid naming what is wrong);
    ([], None) for one instructor a session."""
    if isinstance(req, ExperimentCreate):
        if req.trust_model is None:
            return [], None
        raw = [{"name": name, "params": req.instructor_params | req.params_by_instructor.get(name, {})}
               for name in dict.fromkeys(req.instructors)]
    else:
        if req.instructors is None and req.trust_model is None:
            return [], None
        if req.trust_model is None:
            raise Invalid("a session of several instructors needs the trust_model that chooses among them, "
                          'e.g. "trust_model": {"name": "thompson"}')
        if req.instructors is None:
            raise Invalid("trust_model chooses among instructors: give two or more in instructors")
        raw = req.instructors
    entries = panel_entries(raw)
    params = model_params(req.trust_model.name, req.trust_model.params)  # Invalid naming a bound
    return entries, {"name": req.trust_model.name, "params": dict(req.trust_model.params), "resolved":
                     {k: getattr(params, k) for k in params.__dataclass_fields__}}


def experiment_configs(req: ExperimentCreate, experiment_id: str, scene: dict, *, default_robot: str = "sim",
                       memory: dict | None = None) -> list[tuple[str, SessionConfig]]:
    """(session id, configuration) of each run of the experiment's shard, in the (instructor,
    run) order; each run seeded by its position alone (so a shard's runs are the whole's)."""
    configs = []
    sessions = 1 if req.trust_model is not None else len(req.instructors)  # a choosing session asks them all
    for k in shard_positions(sessions * req.runs, *(req.shard or (0, 1))):
        i, run = divmod(k, req.runs)
        configs.append((f"{experiment_id}-{i}-{run}", session_config(
            req, req.instructors[i], run_seed(req.seed, i, run), scene, req.iterations, run,
            default_robot=default_robot, memory=memory)))
    return configs
