"""One trial: one experiment in the trial's process (its own SQLite file), and its table row.

:func:`run_trial` is Ray Tune's trainable: in its Ray worker it resolves the point Tune
drew into the trial's parameters, runs the services there (by default their core modules,
``trustlab.core.core_system``; ``inprocess``: the four FastAPI apps over ASGI,
``trustlab.system.inprocess_system``), posts the experiment to the agent, waits for it
and reports the agent's summary (the ``summary.json`` statistics and trust decision,
without the figures a full ``trustlab experiment`` draws) and the trust margin.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import tempfile
import time
from pathlib import Path
from typing import Any

from domain.errors import UpstreamError
from services.agent.client import AgentClient
from services.agent.schemas import ExperimentInfo
from trustlab.core import core_system
from trustlab.system import BASE, inprocess_system

from .config import Trial, resolve

POLL = 0.05
#: how a trial reaches the services: "core" (their core modules, called directly: the same
#: records, no ASGI) or "inprocess" (the FastAPI apps over httpx's ASGI transport)
TRANSPORTS = ("core", "inprocess")
DEFAULT_TRANSPORT = "core"


class TrialFailed(UpstreamError):
    """An experiment whose sessions failed in the agent; the message lists them."""


async def run_experiment(trial: Trial, db: Path, transport: str = DEFAULT_TRANSPORT) -> dict[str, Any]:
    if transport not in TRANSPORTS:
        raise ValueError(f"transport must be one of {', '.join(TRANSPORTS)}, not {transport!r}")
    async with contextlib.AsyncExitStack() as stack:
        if transport == "core":
            agent, _ = await stack.enter_async_context(core_system(scene=trial.scene, db=db,
                                                                   perception=trial.perception))
        else:
            clients = await stack.enter_async_context(inprocess_system(scene=trial.scene, db=db,
                                                                       perception=trial.perception))
            agent = AgentClient(BASE["agent"], http=clients["agent"])
        info: ExperimentInfo = await agent.create_experiment(trial.request())
        while info.status == "running":
            await asyncio.sleep(POLL)
            info = await agent.experiment(info.id)
    if info.status == "failed":
        failed = [f"{s.instructor} run {s.config.get('run', 0) + 1}: {s.error}" for s in info.sessions
                  if s.status == "failed"]
        raise TrialFailed(f"{len(failed)} session(s) failed: " + "; ".join(failed))
    return info.summary


def run_trial(config: dict[str, Any], reference: str, transport: str = DEFAULT_TRANSPORT) -> None:
    """Tune's trainable: run the trial at ``config`` and report its id and parameters, the agent's summary,
    its seconds and the reference's trust margin (what optuna maximizes; NaN when undefined)."""
    import cv2
    from ray import tune

    cv2.setNumThreads(1)  # one trial, one core: Tune runs as many trials as there are CPUs
    trial = resolve(config)
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="trustlab-trial-") as tmp:
        summary = asyncio.run(run_experiment(trial, Path(tmp) / "agent.sqlite", transport))
    margin, _ = trust_margin(summary, reference)
    tune.report({"trial": trial.id, "params": trial.params, "summary": summary,
                 "elapsed": time.perf_counter() - started, "margin": math.nan if margin is None else margin})


def trust_margin(summary: dict[str, Any], reference: str) -> tuple[float | None, str | None]:
    """(margin, best other): the reference instructor's mean final cumulative reward minus the
    highest mean among the other instructors of the experiment.

    Positive: the reference is trusted by that many reward points; negative: another
    instructor beat it. None when the reference was not in the experiment or was alone.
    """
    means = {name: s["avg"] for name, s in summary["instructors"].items()}
    if reference not in means or len(means) < 2:
        return None, None
    best_other = max((n for n in means if n != reference), key=lambda n: means[n])
    return means[reference] - means[best_other], best_other


def cell(value: Any) -> Any:
    """A parameter as the table shows it: a list (instructors, a camera range) joined by commas."""
    return ",".join(map(str, value)) if isinstance(value, list) else value


def trial_row(trial: Trial, result: dict[str, Any], reference: str, swept: tuple[str, ...]) -> dict[str, Any]:
    """The trial's line in the sweep table: swept params first, then the fixed ones, then results."""
    summary = result["summary"]
    margin, runner_up = trust_margin(summary, reference)
    test = summary.get("decision", {}).get("test") or {}
    row: dict[str, Any] = {"trial": trial.id}
    order = [*swept, *(k for k in trial.params if k not in swept)]
    for key in order:
        row[key] = cell(trial.params.get(key))
    row |= {"trusted": summary["trusted"], "reference": reference, "runner_up": runner_up, "margin": margin,
            "p_value": test.get("p_value")}
    for name in dict.fromkeys(trial.params["instructors"]):
        s = summary["instructors"][name]
        row[f"reward_{name}"] = s["avg"]
        row[f"reward_std_{name}"] = s["std"]
        row[f"interactions_{name}"] = s["interactions"]
    row["elapsed_s"] = round(result["elapsed"], 3)
    return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()}
