"""The study's visual-recall task as a Gymnasium environment: look at a cell, pay its recall.

Built from the pieces the services use, called in-process (no HTTP, no event loop):
the screen's :class:`~services.screen.display.Display` gives each cell's monitor frame,
the simulated Pepper's :class:`~clients.pepper.camera.CameraModel` films it, the agent's
JPEG q95 hand-over is applied, and the memory's :class:`~services.memory.bank.MemoryBank`
preprocesses the image and runs the Hopfield recall whose flips are the energy. The
instructors' pure strategies give the advice. So a step does the work of one agent step
without its round trips: about 6 ms on this 2-core machine (3 ms with ``jpeg_quality=None``,
under 1 ms with ``camera=None``).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from clients.pepper.camera import CameraModel
from clients.pepper.sim import decode_frame
from services.agent.sarsa import reward
from services.common.imaging import encode_jpeg
from services.common.scene import Scene, default_scene, load_scene
from services.instructors.strategies import STRATEGIES, SceneView
from services.memory.bank import MemoryBank
from services.memory.hopfield import DEFAULT_MAX_SWEEPS
from services.memory.preprocess import Preprocessing, to_bipolar
from services.screen.display import Display

#: what the agent sends the memory service (session.World.perceive)
AGENT_JPEG_QUALITY = 95


class VisualRecallEnv(gym.Env):
    """The robot looks at one cell of the monitor's grid after another.

    **Observation** ``Discrete(n_cells)``: the cell the robot is looking at (0..19 in the
    built-in 4x5 scene). **Action** ``Discrete(n_cells)``: the cell to look at next; the
    next observation is that cell.

    **Reward** Eq. 4 of the study: ``+1`` if the energy of the current cell's perception
    is at least that of the next one's, else ``-1`` (``services.agent.sarsa.reward``).
    The energy is the number of unit flips the order-3 Hopfield memory makes recalling
    the camera image of the cell: low for clean stored patterns, higher for noisy or
    occluded ones. Each look films the cell anew (head pose, lighting, sensor noise), so
    one cell's energy varies a little from look to look.

    **info** (at reset and every step): ``energy`` (this perception), ``previous_energy``
    (the one the reward compared against; at reset equal to ``energy``), ``kind``
    (``stored``/``noisy``/``occluded``), ``relation`` and ``recalled`` (what the memory
    settled on), ``converged``, and ``advice``: the configured instructor's suggestion
    for the next cell, drawn every step whether the learner uses it or not (the study's
    learner follows it when its reward was negative, counting an interaction).

    **Episode** never terminates; it is truncated after ``max_steps`` steps (500, a run
    of the study). ``reset(options={"start": k})`` starts at cell ``k``; otherwise the
    start is drawn uniformly.

    **Randomness**: the start, every film, every recall's unit order and every advice
    come from ``self.np_random``, so ``reset(seed=s)`` and one action sequence give one
    trajectory.

    Arguments: ``instructor`` one of ``reliable``, ``less-reliable``, ``random``,
    ``mixed``, ``adversarial`` with its ``instructor_params`` (e.g. ``{"reliability":
    0.7}`` for mixed); ``scene`` a :class:`Scene` or a scene folder (default: the
    built-in scene); ``camera`` the camera model, or None to recall the cell image itself
    (no camera, no codec); ``jpeg_quality`` of the hand-over to the memory (None: the raw
    camera image); ``order`` and ``max_sweeps`` of the memory.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}

    def __init__(
        self,
        *,
        instructor: str = "reliable",
        instructor_params: Mapping[str, float] | None = None,
        max_steps: int = 500,
        scene: Scene | str | Path | None = None,
        camera: CameraModel | None = CameraModel(),
        jpeg_quality: int | None = AGENT_JPEG_QUALITY,
        order: int = 3,
        max_sweeps: int = DEFAULT_MAX_SWEEPS,
        render_mode: str | None = None,
    ) -> None:
        if instructor not in STRATEGIES:
            raise ValueError(f"unknown instructor {instructor!r}; choose one of {', '.join(STRATEGIES)}")
        if max_steps < 1:
            raise ValueError(f"max_steps must be at least 1, got {max_steps}")
        if jpeg_quality is not None and not 1 <= jpeg_quality <= 100:
            raise ValueError(f"jpeg_quality must be 1-100 or None, got {jpeg_quality}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if scene is None:
            scene = default_scene()
        elif not isinstance(scene, Scene):
            scene = load_scene(scene)
        strategy = STRATEGIES[instructor]
        self.instructor = instructor
        self.instructor_params = strategy.bind({k: str(v) for k, v in (instructor_params or {}).items()})
        self._choose = strategy.choose
        display = Display.of(scene)
        self._view = SceneView.of(display.layout)
        self.kinds = tuple(c.kind for c in scene.cells)
        # the frames exactly as the screen serves them to the simulated robot
        self._frames = tuple(decode_frame(display.png(c)) for c in range(scene.n_cells))
        self._bank = MemoryBank.from_scene(scene, order=order, prep=Preprocessing(), max_sweeps=max_sweeps)
        self.camera, self.jpeg_quality = camera, jpeg_quality
        self.max_steps, self.render_mode = max_steps, render_mode
        self.n_cells = scene.n_cells
        self.observation_space = spaces.Discrete(self.n_cells)
        self.action_space = spaces.Discrete(self.n_cells)
        self._cell: int | None = None
        self._energy = 0
        self._steps = 0
        self._image: np.ndarray | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        start = (options or {}).get("start")
        if start is None:
            start = int(self.np_random.integers(self.n_cells))
        elif not self.observation_space.contains(start):
            raise ValueError(f"options['start'] must be a cell 0..{self.n_cells - 1}, got {start!r}")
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
        info = self._perceive(cell)
        info["previous_energy"] = self._energy
        r = reward(self._energy, info["energy"])
        self._cell, self._energy = cell, info["energy"]
        self._steps += 1
        return cell, float(r), False, self._steps >= self.max_steps, info

    def render(self):
        if self.render_mode != "rgb_array" or self._image is None:
            return None
        image = self._image
        return np.repeat(image[:, :, None], 3, axis=2) if image.ndim == 2 else image[:, :, ::-1].copy()

    def _perceive(self, cell: int) -> dict[str, Any]:
        """Film ``cell``, recall it, and draw the advice for the next move (in this order)."""
        frame = self._frames[cell]
        image = frame if self.camera is None else self.camera.film(frame, self.np_random)
        seed = int(self.np_random.integers(2**31))
        if self.camera is not None and self.jpeg_quality is not None:
            answer = self._bank.recall_image(encode_jpeg(image, quality=self.jpeg_quality), seed=seed)
        else:
            answer = self._bank.recall(to_bipolar(image, self._bank.prep), seed=seed)
        self._image = image
        advice = self._choose(self._view, self.np_random, **self.instructor_params)
        return {
            "energy": answer.energy, "kind": self.kinds[cell], "relation": answer.relation,
            "recalled": answer.recalled, "converged": answer.converged,
            "advice": int(advice), "instructor": self.instructor,
        }
