"""The two-robot task of the successor study as a PettingZoo parallel environment.

A learner robot (a simulated Nao) and a caregiver robot (a simulated Pepper) on the core's
world (trustlab/core.py), each with its own camera, memory draws and energies, as in
``trustlab scaffold``; here either robot's policy is the caller's, so other learners can be
tried as caregiver or learner.

    from trustlab.envs.scaffolding import ScaffoldingEnv
    env = ScaffoldingEnv(max_steps=298)
    observations, infos = env.reset(seed=1)
    while env.agents:
        actions = {"learner": ..., "caregiver": ...}
        observations, rewards, terminations, truncations, infos = env.step(actions)

Needs the ``gym`` extra (``pip install 'trustlab[gym]'``).
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces

from clients.pepper.profiles import is_simulated, run_camera
from domain.caregiver import caregiver_seed
from domain.sarsa import reward
from domain.step import StepDraws, asks, initial_state, perceive, run_sync
from services.common.scene import Scene, default_scene, load_scene
from trustlab.core import CoreSystem

try:
    from pettingzoo import ParallelEnv
except ImportError as exc:  # pragma: no cover - depends on the installed extras
    raise ImportError("trustlab.envs.scaffolding needs pettingzoo: pip install 'trustlab[gym]'") from exc

AGENTS = ("learner", "caregiver")


class ScaffoldingEnv(ParallelEnv):
    """A caregiver robot scaffolding a learner robot on the monitor's grid.

    **Agents** ``learner`` and ``caregiver``. **Observations** ``Discrete(n_cells)``, for
    both: the cell the learner looks at (both robots look at it). **Actions**
    ``Discrete(n_cells)``: the learner's the cell it proposes to look at next, the
    caregiver's the cell it suggests.

    **The protocol** (the study's rule, as in ``trustlab scaffold``): the learner's
    proposal is taken, unless its last reward was negative: then it takes the caregiver's
    suggestion (``infos["learner"]["asked"]``). Both robots then look at that cell, each
    with its own camera (``learner_robot``, default ``sim:nao``; ``caregiver_robot``,
    ``sim:pepper``) and its own draws.

    **Rewards**: each robot's own Eq. 4 reward, +1 when its energy of the new cell is at most
    its energy of the cell before, else -1. ``infos[agent]`` holds ``step``, ``cell`` (the cell
    looked at), ``energy``, ``previous_energy``, ``relation``, ``recalled``, ``overlap``, ``frame``, ``asked``,
    ``proposed`` (the learner's action) and ``suggested`` (the caregiver's).

    **Episode**: never terminates; truncated after ``max_steps`` steps (298, a run of the
    study). ``reset(options={"start": k})`` starts both at cell ``k``, else at the run's
    drawn initial state.

    **Randomness**: ``reset(seed=s)``: the learner's draws are the seed tree of ``s`` (as an
    agent's session of seed ``s``), the caregiver's the tree of its child ``caregiver`` (as
    ``trustlab scaffold``'s caregiver of a run of seed ``s``).
    """

    metadata = {"name": "trustlab_scaffolding_v0", "render_modes": []}

    def __init__(self, *, max_steps: int = 298, scene: Scene | str | Path | None = None,
                 learner_robot: str = "sim:nao", caregiver_robot: str = "sim:pepper",
                 system: CoreSystem | None = None) -> None:
        if max_steps < 1:
            raise ValueError(f"max_steps must be at least 1, got {max_steps}")
        for name, spec in (("learner_robot", learner_robot), ("caregiver_robot", caregiver_robot)):
            if not is_simulated(spec):
                raise ValueError(f"{name} must be a simulated robot (sim:nao, sim:pepper), not {spec!r}")
        if system is None:
            if scene is not None and not isinstance(scene, Scene):
                scene = load_scene(scene)
            system = CoreSystem.of(scene or default_scene())
        self.system = system
        self.n_cells = system.view.n_cells
        self.max_steps = max_steps
        self.robots = {"learner": learner_robot, "caregiver": caregiver_robot}
        self.possible_agents = list(AGENTS)
        self.agents: list[str] = []
        self.run_seed: int | None = None
        self._seeds: dict[str, int] = {}
        self._worlds: dict[str, Any] = {}
        self._energy: dict[str, int] = {}
        self._cell = 0
        self._steps = 0
        self._learner_reward = 1

    @functools.cache  # noqa: B019 - one space per agent, as PettingZoo asks
    def observation_space(self, agent: str) -> spaces.Discrete:
        return spaces.Discrete(self.n_cells)

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> spaces.Discrete:
        return spaces.Discrete(self.n_cells)

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is None:
            seed = int(np.random.default_rng().integers(2**63))
        self.run_seed = int(seed)
        self._seeds = {"learner": self.run_seed, "caregiver": caregiver_seed(self.run_seed)}
        start = (options or {}).get("start")
        if start is None:
            start = initial_state(self.run_seed, self.n_cells)
        elif not 0 <= int(start) < self.n_cells:
            raise ValueError(f"options['start'] must be a cell 0..{self.n_cells - 1}, got {start!r}")
        self._worlds = {a: self.system.robot_world(None, robot=self.robots[a], camera=run_camera(
            {}, self.robots[a], self.system.bank.perception, self._seeds[a])) for a in AGENTS}
        self.agents = list(AGENTS)
        self._cell, self._steps, self._learner_reward = int(start), 0, 1
        seen = {a: self._look(a, self._cell) for a in AGENTS}
        self._energy = {a: s.energy for a, s in seen.items()}
        infos = {a: self._info(s, s.energy, asked=False, proposed=None, suggested=None) for a, s in seen.items()}
        return {a: self._cell for a in AGENTS}, infos

    def step(self, actions: dict[str, int]):
        if not self.agents:
            raise RuntimeError("the episode is over: call reset()")
        missing = [a for a in AGENTS if a not in actions]
        if missing:
            raise ValueError(f"actions for {', '.join(missing)} missing: each step takes both robots' actions")
        proposed, suggested = (int(actions[a]) for a in AGENTS)
        for agent, cell in zip(AGENTS, (proposed, suggested)):
            if not 0 <= cell < self.n_cells:
                raise ValueError(f"{agent}'s action must be a cell 0..{self.n_cells - 1}, got {cell}")
        asked = asks(self._learner_reward)
        cell = suggested if asked else proposed
        self._steps += 1
        seen = {a: self._look(a, cell) for a in AGENTS}
        rewards = {a: float(reward(self._energy[a], seen[a].energy)) for a in AGENTS}
        infos = {a: self._info(seen[a], self._energy[a], asked=asked, proposed=proposed, suggested=suggested)
                 for a in AGENTS}
        self._energy = {a: seen[a].energy for a in AGENTS}
        self._cell, self._learner_reward = cell, rewards["learner"]
        truncated = self._steps >= self.max_steps
        observations = {a: cell for a in AGENTS}
        terminations = {a: False for a in AGENTS}
        truncations = {a: truncated for a in AGENTS}
        if truncated:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def _look(self, agent: str, cell: int):
        draws = StepDraws(self._seeds[agent], self._steps, self.n_cells)
        return run_sync(perceive(self._worlds[agent], cell, draws))

    def _info(self, seen, previous: int, *, asked: bool, proposed: int | None, suggested: int | None) -> dict:
        return {"step": self._steps, "cell": seen.cell, "energy": seen.energy, "previous_energy": previous,
                "relation": seen.relation, "recalled": seen.recalled, "overlap": seen.overlap, "frame": seen.frame,
                "asked": asked, "proposed": proposed,
                "suggested": suggested}

    def close(self) -> None:
        self._worlds = {}
