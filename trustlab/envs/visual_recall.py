"""The study's visual-recall task as a Gymnasium environment: look at a cell, pay its recall.

A step of the env is the look of the agent's step (domain/step.py ``perceive``), on the
core's world (trustlab/core.py: the screen's display and a monitor, the simulated Pepper's
camera, the memory's bank, the instructors' strategies, no HTTP), with the draws of the run's
seed tree. So :func:`study_learner`, the learning loop of the agent's own learner on this env,
gives for seed ``s`` the very records of an agent's session of seed ``s``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from clients.pepper.camera import CameraModel
from clients.pepper.profiles import camera_model
from domain.sarsa import LearnerParams, reward
from domain.step import (
    LearnerState,
    Perception,
    StepDraws,
    StepRecord,
    draw_rng,
    initial_state,
    perceive,
    run_learner,
    run_sync,
)
from services.common.scene import Scene, default_scene, load_scene
from services.instructors.strategies import STRATEGIES
from services.memory.hopfield import DEFAULT_MAX_SWEEPS
from services.memory.settings import PERCEPTIONS, memory_settings
from trustlab.core import CoreSystem


class _Filming:
    """The robot of the env's world, keeping its last camera image for ``render``."""

    def __init__(self, robot) -> None:
        self.robot, self.image = robot, None

    async def say(self, text: str) -> None:
        await self.robot.say(text)

    async def capture(self, rng: np.random.Generator | None = None) -> np.ndarray:
        self.image = await self.robot.capture(rng)
        return self.image


class VisualRecallEnv(gym.Env):
    """The robot looks at one cell of the monitor's grid after another.

    **Observation** ``Discrete(n_cells)``: the cell the robot is looking at (0..19 in the
    built-in 4x5 scene). **Action** ``Discrete(n_cells)``: the cell to look at next; the
    next observation is that cell.

    **Reward** Eq. 4 of the study: ``+1`` if the energy of the current cell's perception
    is at least that of the next one's, else ``-1`` (``domain.sarsa.reward``).
    The energy is the cost of recalling the camera image of the cell in the Hopfield memory
    (profile ``clean``: the unit flips of an order-3 network; ``study``: the study's rule):
    low for clean stored patterns, higher for noisy or occluded ones. Each look films the cell
    anew (head pose, lighting, sensor noise), so one cell's energy varies a little from look to look.

    **info** (at reset and every step): ``step`` (0 at reset), ``energy`` (this
    perception), ``previous_energy`` (the one the reward compared against; at reset equal
    to ``energy``), ``kind`` (``stored``/``noisy``/``occluded``), ``relation``,
    ``recalled`` and ``overlap`` (what the memory settled on), ``frame`` (the monitor's
    frame number), and ``advice``: the configured instructor's suggestion for the next
    cell, drawn every step whether the learner uses it or not (the study's learner follows
    it when its reward was negative, counting an interaction).

    **Episode** never terminates; it is truncated after ``max_steps`` steps (500, a run
    of the study). ``reset(options={"start": k})`` starts at cell ``k``; otherwise at the
    run's drawn initial state.

    **Randomness**: ``reset(seed=s)`` makes ``s`` the run's seed: the start and every
    film, recall and advice of step ``k`` come from ``SeedSequence(s, spawn_key=(k,))``'s
    children, as in an agent's session of seed ``s`` (``self.run_seed``; without a seed,
    one is drawn from ``self.np_random``). One seed and one action sequence give one
    trajectory.

    Arguments: ``instructor`` one of ``reliable``, ``less-reliable``, ``random``,
    ``mixed``, ``adversarial`` with its ``instructor_params`` (e.g. ``{"reliability":
    0.7}`` for mixed); ``scene`` a :class:`Scene` or a scene folder (default: the
    built-in scene); ``camera`` the camera model (default ``"session"``: the one an agent's session films with,
    the perception's camera), or None to recall the cell image itself; a model films in the run's light
    (:meth:`CameraModel.for_run`);
    ``image_format`` of the hand-over to the memory (``pnm``: the raw pixels, as the agent
    sends them; ``jpeg``: quality 95); ``perception`` the memory's perception profile
    (``clean`` or ``study``; None: ``TRUSTLAB_MEMORY_PERCEPTION``, else the default), and its
    ``order`` (None: the profile's) and ``max_sweeps``; ``self.perception`` is the perception
    that runs, part by part (the memory's PerceptionInfo).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        *,
        instructor: str = "reliable",
        instructor_params: Mapping[str, float] | None = None,
        max_steps: int = 500,
        scene: Scene | str | Path | None = None,
        camera: CameraModel | None | str = "session",
        image_format: str = "pnm",
        perception: str | None = None,
        order: int | None = None,
        max_sweeps: int = DEFAULT_MAX_SWEEPS,
        render_mode: str | None = None,
    ) -> None:
        if instructor not in STRATEGIES:
            raise ValueError(f"unknown instructor {instructor!r}; choose one of {', '.join(STRATEGIES)}")
        if max_steps < 1:
            raise ValueError(f"max_steps must be at least 1, got {max_steps}")
        if image_format not in ("pnm", "jpeg", "png"):
            raise ValueError(f"image_format must be pnm, jpeg or png, got {image_format!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if perception is not None and perception not in PERCEPTIONS:
            raise ValueError(f"perception must be one of {', '.join(PERCEPTIONS)}, got {perception!r}")
        if scene is None:
            scene = default_scene()
        elif not isinstance(scene, Scene):
            scene = load_scene(scene)
        parts = {"max_sweeps": max_sweeps} | ({"order": order} if order is not None else {})
        self.system = CoreSystem.of(scene, memory_settings(perception, **parts))
        self.perception = self.system.bank.pipeline()
        self.instructor = instructor
        self.instructor_params = dict(instructor_params or {})
        STRATEGIES[instructor].bind({k: str(v) for k, v in self.instructor_params.items()})  # refused here
        self.kinds = tuple(c.kind for c in scene.cells)
        self.camera, self.image_format = camera, image_format
        self.max_steps, self.render_mode = max_steps, render_mode
        self.n_cells = scene.n_cells
        self.observation_space = spaces.Discrete(self.n_cells)
        self.action_space = spaces.Discrete(self.n_cells)
        self.run_seed: int | None = None
        self._world = None
        self._robot: _Filming | None = None
        self._cell: int | None = None
        self._energy = 0
        self._steps = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        self.run_seed = int(seed) if seed is not None else int(self.np_random.integers(2**63))
        start = (options or {}).get("start")
        if start is None:
            start = initial_state(self.run_seed, self.n_cells)
        elif not self.observation_space.contains(start):
            raise ValueError(f"options['start'] must be a cell 0..{self.n_cells - 1}, got {start!r}")
        camera = self.camera
        if camera == "session":  # the agent's: the perception's camera
            camera = camera_model({}, "sim", self.perception.profile)
        if camera is not None:  # in the run's room, as an agent's session films
            camera = camera.for_run(draw_rng(self.run_seed, 0, "lighting"))
        self._world = self.system.world(self.instructor, self.instructor_params, camera=camera,
                                        image_format=self.image_format)
        self._robot = self._world.robot = _Filming(self._world.robot)
        self._cell, self._steps = int(start), 0
        info = self._perceive(self._cell)
        info["previous_energy"] = info["energy"]
        self._energy = info["energy"]
        return self._cell, info

    def step(self, action):
        if self._cell is None:
            raise RuntimeError("call reset() before step()")
        if not self.action_space.contains(action):
            raise ValueError(f"action must be a cell 0..{self.n_cells - 1}, got {action!r}")
        cell = int(action)
        self._steps += 1
        info = self._perceive(cell)
        info["previous_energy"] = self._energy
        r = reward(self._energy, info["energy"])
        self._cell, self._energy = cell, info["energy"]
        return cell, float(r), False, self._steps >= self.max_steps, info

    def render(self):
        if self.render_mode != "rgb_array" or self._robot is None or self._robot.image is None:
            return None
        image = self._robot.image
        return np.repeat(image[:, :, None], 3, axis=2) if image.ndim == 2 else image[:, :, ::-1].copy()

    def _perceive(self, cell: int) -> dict[str, Any]:
        """Look at ``cell`` with this step's draws, and ask for the advice at it."""
        draws = StepDraws(self.run_seed, self._steps, self.n_cells)
        seen = run_sync(perceive(self._world, cell, draws))
        advice = run_sync(self._world.instructor.suggest(cell, seed=draws.instructor_seed))
        return {
            "step": self._steps, "energy": seen.energy, "kind": self.kinds[cell], "relation": seen.relation,
            "recalled": seen.recalled, "overlap": seen.overlap, "frame": seen.frame,
            "advice": int(advice), "instructor": self.instructor,
        }


def perception(cell: int, info: dict[str, Any]) -> Perception:
    """The step's perception of ``cell`` in an env's ``info``."""
    return Perception(cell, info["energy"], info["relation"], info["recalled"], info["overlap"], info["frame"])


class _Played:
    """The learning loop's :class:`~domain.step.Place` on the env: a look at a cell is the env's
    step to it (its film and recall with the step's draws of the run's seed tree), and the
    instructor, asked at that cell, answers the step's ``info["advice"]`` (drawn with the same
    step's instructor seed)."""

    def __init__(self, env: gym.Env, seed: int) -> None:
        self.env, self.seed, self.instructor = env, seed, self
        self._advice: tuple[int, int] | None = None

    async def perceive(self, cell: int, draws: StepDraws) -> Perception:
        cell, _, _, _, info = self.env.step(cell)
        if (draws.seed, draws.step) != (self.seed, info["step"]):
            raise RuntimeError(f"the learner's step {draws.step} of seed {draws.seed} is the env's step "
                               f"{info['step']} of seed {self.seed}: they went out of step")
        self._advice = (cell, int(info["advice"]))
        return perception(cell, info)

    async def suggest(self, state: int, *, seed: int) -> int:
        if self._advice is None or self._advice[0] != state:
            raise RuntimeError(f"the env's advice is at the cell it looked at last, not at {state}")
        return self._advice[1]


def study_learner(env: gym.Env, seed: int, params: LearnerParams = LearnerParams(), *,
                  learner: type[LearnerState] = LearnerState) -> list[StepRecord]:
    """The agent's learner (domain/step.py) for one run of ``max_steps`` on ``env``, seeded ``seed``:
    the learning loop (``run_learner``) with the env's steps as its looks. Epsilon-greedy by
    itself, the advice after a negative reward, SARSA; its records are those of an agent's
    session with this seed, instructor and scene. ``learner``: the agent's, or another rule
    (a subclass of ``LearnerState``: bench/gym_compare.py)."""
    cell, info = env.reset(seed=seed)
    state = learner(params, env.action_space.n, seed)
    state.begin(perception(cell, info))
    records: list[StepRecord] = []
    run_sync(run_learner(_Played(env, seed), state, env.unwrapped.max_steps, on_step=records.append))
    return records
