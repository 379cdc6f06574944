"""Runs sessions in the background: clients to the services, robots, tasks, progress feeds."""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import logging
import uuid
from collections import defaultdict

import httpx
import numpy as np
from pydantic import TypeAdapter, ValidationError

from clients.pepper.camera import CameraModel
from clients.pepper.robot import make_robot
from services.common.client import ServiceError
from services.common.http import Invalid, NotFound
from services.common.scene import category
from services.instructors.client import InstructorsClient
from services.memory.client import MemoryClient
from services.screen.client import ScreenClient

from .sarsa import LearnerParams
from .schemas import ExperimentCreate, SessionCreate, shard_positions
from .session import RetryPolicy, SessionConfig, SessionRunner, World
from .settings import AgentSettings
from .store import Store, StoreError

log = logging.getLogger("trustlab.agent")


def camera_model(fields: dict) -> CameraModel:
    """The simulated camera of a session, its fields checked against the model's own types
    (JSON lists become its (low, high) ranges)."""
    unknown = set(fields) - {f.name for f in dataclasses.fields(CameraModel)}
    if unknown:
        raise ValueError(f"unknown camera setting(s) {sorted(unknown)}; CameraModel has "
                         f"{[f.name for f in dataclasses.fields(CameraModel)]}")
    try:
        return _CAMERA.validate_python(fields)
    except ValidationError as exc:
        raise ValueError("camera: " + "; ".join(
            f"{'.'.join(map(str, e['loc'])) or 'model'}: {e['msg']}" for e in exc.errors())) from exc


_CAMERA = TypeAdapter(CameraModel)


def run_seed(seed: int, instructor_index: int, run: int) -> int:
    """The seed of one run of an experiment, derived from the experiment's seed."""
    return int(np.random.SeedSequence([seed, instructor_index, run]).generate_state(1)[0])


class SessionManager:
    def __init__(self, settings: AgentSettings, store: Store,
                 transports: dict[str, httpx.AsyncBaseTransport] | None = None) -> None:
        self.settings, self.store = settings, store
        transports = transports or {}
        timeout = httpx.Timeout(settings.request_timeout, connect=3.0)
        self.memory = MemoryClient(settings.memory_url, transport=transports.get("memory"), timeout=timeout)
        self.screen = ScreenClient(settings.screen_url, transport=transports.get("screen"), timeout=timeout)
        self.instructors = InstructorsClient(settings.instructors_url, transport=transports.get("instructors"),
                                             timeout=timeout)
        self.tasks: dict[str, asyncio.Task] = {}
        self.slots = asyncio.Semaphore(settings.max_concurrent)
        #: one physical robot before one physical monitor: its sessions run one at a time
        self.robot_locks: dict[str, asyncio.Lock] = defaultdict(asyncio.Lock)
        self.watchers: dict[str, set[asyncio.Queue]] = defaultdict(set)

    async def start(self) -> None:
        if self.settings.resume_on_start:
            for row in self.store.sessions(status="running") + self.store.sessions(status="paused"):
                log.info("resuming session %s found %s after step %d", row["id"], row["status"], row["steps_done"])
                self.launch(row["id"])

    async def stop(self) -> None:
        for task in self.tasks.values():
            task.cancel()
        await asyncio.gather(*self.tasks.values(), return_exceptions=True)
        for client in (self.memory, self.screen, self.instructors):
            await client.aclose()

    async def scene(self) -> dict:
        """What a session needs to know of the scene it will look at."""
        try:
            layout = await self.screen.scene()
        except ServiceError as exc:
            raise Invalid(f"cannot start a session: {exc}", status=503) from exc
        return {"rows": layout.rows, "cols": layout.cols, "stored_cells": layout.stored_cells,
                "fingerprint": layout.fingerprint, "cell_kinds": [category(c) for c in layout.cells]}

    async def check_instructor(self, name: str) -> None:
        try:
            known = {i.name for i in await self.instructors.list()}
        except ServiceError as exc:
            raise Invalid(f"cannot start a session: {exc}", status=503) from exc
        if name not in known:
            raise Invalid(f"unknown instructor {name!r}; the instructor service offers {sorted(known)}")

    def config_for(self, req: SessionCreate | ExperimentCreate, instructor: str, seed: int, scene: dict,
                   iterations: int, run: int | None = None) -> SessionConfig:
        learner = req.learner_params() if isinstance(req, SessionCreate) else req.learner.model_dump()
        instructor_params = dict(req.instructor_params)
        if isinstance(req, ExperimentCreate):
            instructor_params |= req.params_by_instructor.get(instructor, {})
        try:
            params = LearnerParams(**learner)
            camera_model(req.camera)
        except (TypeError, ValueError) as exc:
            raise Invalid(str(exc)) from exc
        return SessionConfig(instructor=instructor, iterations=iterations, seed=seed,
                             n_states=scene["rows"] * scene["cols"], scene=scene,
                             robot=req.robot or self.settings.robot, learner=params,
                             instructor_params=instructor_params, run=run, camera=dict(req.camera))

    async def create_session(self, req: SessionCreate) -> str:
        await self.check_instructor(req.instructor)
        config = self.config_for(req, req.instructor, req.seed, await self.scene(), req.iterations)
        session_id = uuid.uuid4().hex[:12]
        self.store.create_session(session_id, config.as_dict())
        self.launch(session_id)
        return session_id

    async def create_experiment(self, req: ExperimentCreate) -> tuple[str, list[str]]:
        for name in dict.fromkeys(req.instructors):
            await self.check_instructor(name)
        scene = await self.scene()
        experiment_id = uuid.uuid4().hex[:12]
        ids = []
        configs = []
        for k in shard_positions(len(req.instructors) * req.runs, *(req.shard or (0, 1))):
            i, run = divmod(k, req.runs)
            config = self.config_for(req, req.instructors[i], run_seed(req.seed, i, run), scene, req.iterations, run)
            configs.append((f"{experiment_id}-{i}-{run}", config))
        self.store.create_experiment(experiment_id, req.model_dump(), [c[0] for c in configs])
        for session_id, config in configs:
            self.store.create_session(session_id, config.as_dict(), experiment_id)
            ids.append(session_id)
        for session_id in ids:
            self.launch(session_id)
        return experiment_id, ids

    def launch(self, session_id: str) -> None:
        task = self.tasks.get(session_id)
        if task is not None and not task.done():
            return
        self.tasks[session_id] = asyncio.create_task(self._run(session_id), name=f"session-{session_id}")

    async def resume(self, session_id: str) -> dict:
        row = self.store.session(session_id)
        if row is None:
            raise NotFound(f"no session {session_id!r}")
        if row["status"] == "done":
            raise Invalid(f"session {session_id} is done ({row['steps_done']} steps); nothing to resume",
                          status=409)
        if row["status"] == "failed":
            self.store.set_status(session_id, "running")
        self.launch(session_id)
        return self.store.session(session_id)

    async def _run(self, session_id: str) -> None:
        row = self.store.session(session_id)
        config = SessionConfig.from_dict(row["config"])
        robot = None
        # a simulated robot has a monitor of its own; a real robot (or robot-sim) looks at the
        # main monitor, so two of its sessions at once would see each other's frames
        exclusive = self.robot_locks[config.robot] if config.robot != "sim" else contextlib.nullcontext()
        try:
            async with exclusive, self.slots:
                # a simulated robot looks at a monitor of its own (concurrent sessions never see
                # each other's frames); a real robot looks at the physical, main monitor
                monitor = f"/monitors/{session_id}" if config.robot == "sim" else ""
                screen = ScreenClient(self.settings.screen_url + monitor, http=self.screen.http)
                if config.robot == "sim":
                    options = {"camera": camera_model(config.camera)}
                else:  # NAOqi lets one name subscribe to the camera six times: one name per session
                    options = {"name": "trustlab_" + session_id.replace("-", "_")}
                robot = make_robot(config.robot, screen_url=screen.base_url, seed=config.seed,
                                   http=self.screen.http, **options)
                world = World(robot, screen, self.memory, self.instructors, self.settings.image_format)
                runner = SessionRunner(session_id, config, self.store, world,
                                       RetryPolicy(give_up_after=self.settings.retry_for),
                                       on_step=lambda record: self._publish(session_id, record))
                await runner.run()
        except asyncio.CancelledError:
            raise  # the agent is stopping: the session stays "running" and resumes next start
        except Exception as exc:  # noqa: BLE001 - any failure ends the session, its steps kept
            log.exception("session %s failed", session_id)
            try:
                self.store.set_status(session_id, "failed", error=f"{type(exc).__name__}: {exc}")
            except StoreError as unrecorded:  # reported from memory until it can be written
                log.error("session %s: its failure could not be recorded either: %s", session_id, unrecorded)
        finally:
            if robot is not None:
                await robot.close()
            self._publish(session_id, None)

    def _publish(self, session_id: str, record: dict | None) -> None:
        for queue in self.watchers.get(session_id, ()):
            queue.put_nowait(record)

    def watch(self, session_id: str) -> asyncio.Queue:
        queue: asyncio.Queue = asyncio.Queue()
        self.watchers[session_id].add(queue)
        return queue

    def unwatch(self, session_id: str, queue: asyncio.Queue) -> None:
        self.watchers[session_id].discard(queue)
        if not self.watchers[session_id]:
            del self.watchers[session_id]
