"""The system in one process without HTTP: sessions stepping on the services' core modules.

What ``trustlab experiment --transport core`` (and sweeps or a calibration) run, and what
the Gymnasium env steps on: the screen's :class:`~services.screen.display.Display` and a
:class:`~services.screen.monitor.Monitor` per session, the simulated Pepper filming that
monitor's frames through its camera model, the memory's :class:`~services.memory.bank.MemoryBank`
and the instructors' strategies, called directly: no ASGI, no sockets. The step
(domain/step.py), its seed tree and the agent's session loop and store are those
of the agent, each part configured as its service would be by its settings (so
``TRUSTLAB_MEMORY_*`` apply), so the same seed gives the same records as over HTTP.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from clients.pepper.camera import CameraModel
from clients.pepper.factory import make_robot
from clients.pepper.profiles import is_simulated
from domain.command import parse_command
from domain.errors import Invalid, NotFound
from domain.step import Instructor, World
from domain.trust.panel import build_panel
from services.agent.configs import UNFINISHED, experiment_configs, session_camera
from services.agent.results import experiment_info, run_record
from services.agent.schemas import ExperimentCreate, ExperimentInfo
from services.agent.session import SessionConfig, SessionRunner, encode_camera_image
from services.agent.store import Store
from services.common.scene import Scene, default_scene, load_scene, session_scene
from services.instructors.strategies import STRATEGIES, SceneView, advice_rng
from services.memory.bank import MemoryBank
from services.memory.preprocess import to_bipolar
from services.memory.schemas import RecallResponse
from services.memory.settings import MemorySettings, memory_settings
from services.screen.display import Display
from services.screen.monitor import Monitor
from services.screen.settings import ScreenSettings

log = logging.getLogger("trustlab.core")


class CoreScreen:
    """The step's screen: one monitor over the scene's display, as the screen service runs it."""

    def __init__(self, display: Display, monitor: Monitor | None = None) -> None:
        self.display = display
        self.monitor = monitor or Monitor(display.scene.n_cells)

    async def command(self, text: str) -> int:
        return self.monitor.open(parse_command(text, self.monitor.n_cells)).frame

    async def frame_png(self) -> tuple[bytes, int]:
        """What the monitor shows: its PNG and frame number (the simulated robot's frames)."""
        shown = self.monitor.shown
        return self.display.png(shown.cell), shown.frame


class CoreMemory:
    """The step's memory: the bank, handed the camera image as the memory service gets it."""

    def __init__(self, bank: MemoryBank, image_format: str = "pnm") -> None:
        self.bank, self.image_format = bank, image_format

    async def recall(self, image: np.ndarray, *, seed: int) -> RecallResponse:
        if self.image_format == "pnm" and image.ndim == 2:
            # a gray PGM decodes to these very pixels: skip the round trip
            return self.bank.recall(to_bipolar(image, self.bank.prep), seed=seed)
        data, _ = encode_camera_image(image, self.image_format)
        return self.bank.recall_image(data, seed=seed)


class CoreInstructor:
    """The step's instructor: one strategy with its params, bound as the service binds a query's
    (a strategy on a schedule is told the learner's step: ``takes_step``)."""

    def __init__(self, view: SceneView, name: str, params: dict[str, Any]) -> None:
        strategy = STRATEGIES.get(name)
        if strategy is None:
            raise Invalid(f"unknown instructor {name!r} for the core: it runs {', '.join(STRATEGIES)}")
        self.view, self.strategy = view, strategy
        self.takes_step = strategy.uses_step
        self.params = strategy.bind({k: str(v) for k, v in params.items()})

    async def suggest(self, state: int, *, seed: int, step: int | None = None) -> int:
        return self.strategy.advise(self.view, advice_rng(seed), self.params, step)


@dataclass(frozen=True)
class CoreSystem:
    """What the services hold, built once per process: the display, the memory, the scene's view."""

    display: Display
    bank: MemoryBank
    view: SceneView

    @classmethod
    def of(cls, scene: Scene | Path | None = None, memory: MemorySettings | None = None) -> CoreSystem:
        """The system on ``scene`` (a Scene or a scene folder; default: the screen's settings',
        else the built-in scene), the memory configured by ``memory`` (default: its settings)."""
        if scene is None:
            scene = ScreenSettings().scene
        if not isinstance(scene, Scene):
            scene = load_scene(scene) if scene else default_scene()
        memory = memory or MemorySettings()
        display = Display.of(scene)
        bank = MemoryBank.from_settings(scene, memory)
        bank.warm_up()
        return cls(display, bank, SceneView.of(display.layout))

    @property
    def scene(self) -> dict:
        """What a session needs to know of the scene (as the agent asks the screen for it)."""
        return session_scene(self.display.layout)

    def world(self, instructor: str, instructor_params: dict[str, Any], *,
              camera: CameraModel | None = CameraModel(), image_format: str = "pnm") -> World:
        """A session's world: a monitor of its own and a simulated robot filming it."""
        return self.robot_world(CoreInstructor(self.view, instructor, instructor_params), camera=camera,
                                image_format=image_format)

    def robot_world(self, instructor: Instructor | None, *, robot: str = "sim", camera: Any = "profile",
                    image_format: str = "pnm") -> World:
        """A world of the simulated robot ``robot`` (``sim``, ``sim:nao``, ...) on a monitor of its own,
        advised by ``instructor`` (any :class:`~domain.step.Instructor`, e.g. a caregiver;
        None: alone). ``camera``: a CameraModel, None (no camera), or the profile's."""
        screen = CoreScreen(self.display)
        cameras = {} if camera == "profile" else {"camera": camera}
        machine = make_robot(robot, frames=screen.frame_png, where="the core's monitor", **cameras)
        return World(machine, screen, CoreMemory(self.bank, image_format), instructor)

    def session_world(self, config: SessionConfig) -> World:
        if not is_simulated(config.robot):
            raise Invalid(f"the core runs the simulated robot only, not {config.robot}: use --transport http")
        if config.choosing:
            instructor = build_panel(config.instructors, config.trust_model,
                                     lambda name, params: CoreInstructor(self.view, name, params))
        else:
            instructor = CoreInstructor(self.view, config.instructor, config.instructor_params)
        return self.robot_world(instructor, robot=config.robot, camera=session_camera(config))


class CoreAgent:
    """The agent's experiment API (as ``AgentClient`` has it) over the core: the sessions run
    as tasks of this event loop, their records in the agent's store."""

    def __init__(self, system: CoreSystem, store: Store) -> None:
        self.system, self.store = system, store
        self.tasks: dict[str, asyncio.Task] = {}

    async def create_experiment(self, req: ExperimentCreate) -> ExperimentInfo:
        for name in dict.fromkeys(req.instructors):
            if name not in STRATEGIES:
                raise Invalid(f"unknown instructor {name!r}; the core runs {sorted(STRATEGIES)}")
        experiment_id = uuid.uuid4().hex[:12]
        configs = experiment_configs(req, experiment_id, self.system.scene,
                                     memory=self.system.bank.pipeline().model_dump())
        worlds = [self.system.session_world(config) for _, config in configs]  # refused before any is stored
        self.store.create_experiment(experiment_id, req.model_dump(), [sid for sid, _ in configs])
        for (session_id, config), world in zip(configs, worlds):
            self.store.create_session(session_id, config.as_dict(), experiment_id)
            self.tasks[session_id] = asyncio.create_task(self._run(session_id, config, world),
                                                         name=f"session-{session_id}")
        return experiment_info(self.store, experiment_id)

    async def _run(self, session_id: str, config: SessionConfig, world: World) -> None:
        try:
            await SessionRunner(session_id, config, self.store, world).run()
        except asyncio.CancelledError:
            raise
        except Exception as exc:  # noqa: BLE001 - any failure ends the session, its steps kept
            log.exception("session %s failed", session_id)
            self.store.set_status(session_id, "failed", error=f"{type(exc).__name__}: {exc}")

    async def experiment(self, experiment_id: str) -> ExperimentInfo:
        return experiment_info(self.store, experiment_id, with_summary=True)

    async def cancel_experiment(self, experiment_id: str) -> ExperimentInfo:
        """Stop the experiment's unfinished sessions where they await (between two steps: a step
        is recorded with no await inside), their steps kept, their status ``cancelled``."""
        experiment = self.store.experiment(experiment_id)
        if experiment is None:
            raise NotFound(f"no experiment {experiment_id!r}")
        tasks = [task for sid in experiment["sessions"] if (task := self.tasks.get(sid)) and not task.done()]
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        for session_id in experiment["sessions"]:
            if self.store.session(session_id)["status"] in UNFINISHED:
                self.store.set_status(session_id, "cancelled")
        return experiment_info(self.store, experiment_id)

    async def steps(self, session_id: str, offset: int = 0, limit: int | None = None) -> list[dict]:
        return self.store.steps(session_id, offset=offset, limit=limit)

    async def record(self, session_id: str) -> dict:
        row = self.store.session(session_id)
        if row is None:
            raise NotFound(f"no session {session_id!r}")
        return run_record(row, self.store.steps(session_id)).to_dict()

    async def aclose(self) -> None:
        for task in self.tasks.values():
            task.cancel()
        await asyncio.gather(*self.tasks.values(), return_exceptions=True)


class CoreScreenInfo:
    """The screen's answers the experiment runner asks for (the scene's picture)."""

    def __init__(self, display: Display) -> None:
        self.display = display

    async def scene_png(self) -> bytes:
        return self.display.grid_png


@contextlib.asynccontextmanager
async def core_system(*, scene: Path | None = None, db: Path | str = ":memory:", perception: str | None = None):
    """Yields (agent, screen) of the core, as ``trustlab.experiment.connected`` yields clients;
    ``perception`` the memory's profile (default: its settings')."""
    system = CoreSystem.of(scene, memory_settings(perception))
    store = Store(db)
    agent = CoreAgent(system, store)
    try:
        yield agent, CoreScreenInfo(system.display)
    finally:
        await agent.aclose()
        store.close()
