"""The live track: one run of one trust model in one scenario, on the core (``trustlab.core``).

The robot learns as in the study's protocol and, on each negative reward, asks the instructor
its model chooses (``domain.trust.panel``). Every model of a scenario runs on the same seeds (a
run's seed is ``run_seed(seed, scenario index, run)``), and so does the oracle that always asks
the best instructor: paired runs, whose difference is the model's regret. A run returns a small
trace (per step: reward, whom it asked, each instructor's trust and interval) for the metrics.
Runs go to worker processes here, or to the tasks of an existing Ray cluster; each process
builds the core once.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from clients.pepper.profiles import run_camera
from domain.sarsa import LearnerParams
from domain.step import LearnerState, StepRecord, perceive, run_learner, run_seed, run_sync
from domain.trust import make_model
from domain.trust.oracle import Oracle
from domain.trust.panel import Panel

#: the label of the oracle's runs (not a model a session can name)
ORACLE = "oracle"


@dataclass(frozen=True)
class LiveJob:
    """One run: ``model`` a spec's (name, params) or the oracle; ``entries`` and ``schedule`` the scenario's."""

    scenario: str
    scenario_index: int
    model: str  #: the spec as given ("beta:forgetting=0.9"), or ORACLE
    model_name: str
    params: dict[str, Any]
    run: int
    seed: int  #: the compare's root seed
    iterations: int
    entries: tuple[dict[str, Any], ...]
    schedule: tuple[tuple[int, int], ...]

    @property
    def run_seed(self) -> int:
        return run_seed(self.seed, self.scenario_index, self.run)


_SYSTEM = None


def core_system():
    """This process's core (built on first use: the display, the memory bank warmed up)."""
    global _SYSTEM
    if _SYSTEM is None:
        from trustlab.core import CoreSystem

        _SYSTEM = CoreSystem.of()
    return _SYSTEM


def run_live(job: LiveJob) -> dict[str, Any]:
    """The run's trace: ``reward``, ``asked`` (an instructor's index, -1: nobody) and ``trust``
    (steps x instructors x (mean, low, high)) per step, the instructor trusted at the end."""
    from trustlab.core import CoreInstructor

    system = core_system()
    n = len(job.entries)
    model = Oracle(n, job.schedule) if job.model == ORACLE else make_model(job.model_name, n, job.params)
    panel = Panel({e["label"]: CoreInstructor(system.view, e["name"], e["params"]) for e in job.entries}, model)
    seed = job.run_seed
    world = system.robot_world(panel, robot="sim", camera=run_camera({}, "sim", system.bank.perception, seed))
    learner = LearnerState(LearnerParams(), system.view.n_cells, seed)
    learner.begin(run_sync(perceive(world, learner.initial_state, learner.draws(0))))
    rewards = np.zeros(job.iterations, dtype=np.int8)
    asked = np.full(job.iterations, -1, dtype=np.int8)
    trust = np.zeros((job.iterations, n, 3), dtype=np.float32)
    labels = panel.labels

    def keep(record: StepRecord) -> None:
        k = record.step - 1
        rewards[k] = record.reward
        if record.asked_instructor is not None:
            asked[k] = labels.index(record.asked_instructor)
        trust[k] = [[t["mean"], t["low"], t["high"]] for t in (record.trust[label] for label in labels)]

    run_sync(run_learner(world, learner, job.iterations, on_step=keep))
    return {"scenario": job.scenario, "model": job.model, "run": job.run, "seed": seed, "rewards": rewards,
            "asked": asked, "trust": trust, "trusted": model.trusted(), "labels": labels}
