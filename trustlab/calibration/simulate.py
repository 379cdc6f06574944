"""The study's protocol on the core, for a calibration's trials: run records per instructor.

One trial is one experiment of :class:`~trustlab.core.CoreAgent` on a system built with
the trial's memory settings, its sessions filming through the trial's camera: the very
records ``trustlab experiment --transport core`` writes for that profile and seed.
"""

from __future__ import annotations

import asyncio
from collections.abc import Mapping
from typing import Any

from domain.metrics import STUDY_INSTRUCTORS as INSTRUCTORS
from domain.records import RunRecord
from services.agent.schemas import ExperimentCreate
from services.agent.store import Store
from services.common.scene import Scene
from services.memory.settings import MemorySettings
from trustlab.core import CoreAgent, CoreSystem

_SYSTEMS: dict[tuple, CoreSystem] = {}


def system_for(memory: Mapping[str, Any], scene: Scene | None = None) -> CoreSystem:
    """The core system with these memory settings, built once per process and settings."""
    key = (tuple(sorted((k, str(v)) for k, v in memory.items())), id(scene))
    if key not in _SYSTEMS:
        _SYSTEMS[key] = CoreSystem.of(scene, MemorySettings(**memory))
    return _SYSTEMS[key]


async def _experiment(system: CoreSystem, request: ExperimentCreate) -> dict[str, list[RunRecord]]:
    store = Store(":memory:")
    agent = CoreAgent(system, store)
    try:
        info = await agent.create_experiment(request)
        await asyncio.gather(*agent.tasks.values())
        info = await agent.experiment(info.id)
        failed = [s for s in info.sessions if s.status != "done"]
        if failed:
            raise RuntimeError(f"{len(failed)} session(s) did not finish: {failed[0].error}")
        runs: dict[str, list[RunRecord]] = {}
        for session in info.sessions:
            record = RunRecord.from_dict(await agent.record(session.id))
            runs.setdefault(record.instructor, []).append(record)
        return runs
    finally:
        await agent.aclose()
        store.close()


def simulate(memory: Mapping[str, Any], camera: Mapping[str, Any], *, seed: int, runs: int = 5,
             iterations: int = 500, instructors: tuple[str, ...] = INSTRUCTORS,
             scene: Scene | None = None) -> dict[str, list[RunRecord]]:
    """The protocol's run records per instructor with this memory and camera."""
    request = ExperimentCreate(instructors=list(instructors), runs=runs, iterations=iterations, seed=seed,
                               camera=dict(camera))
    return asyncio.run(_experiment(system_for(memory, scene), request))
