"""From stored sessions to the API's answers and to the analysis' run records."""

from __future__ import annotations

import numpy as np

from domain.errors import Conflict, NotFound
from domain.metrics import summarize
from domain.records import RunRecord

from .schemas import STATUSES, ExperimentInfo, SessionInfo
from .store import Store


def session_info(row: dict, queue_position: int | None = None) -> SessionInfo:
    config = row["config"]
    return SessionInfo(
        id=row["id"], status=row["status"], steps_done=row["steps_done"], iterations=config["iterations"],
        cumulative_reward=row["cumulative_reward"], interactions=row["interactions"],
        instructor=config["instructor"], seed=config["seed"], robot=config["robot"],
        experiment_id=row["experiment_id"], error=row["error"],
        queue_position=queue_position if row["status"] == "queued" else None, config=config,
    )


def run_record(row: dict, steps: list[dict]) -> RunRecord:
    """A finished session as the analysis' RunRecord (traces from its step records)."""
    config, final = row["config"], row["final"]
    scene = config["scene"]
    if final is None:
        raise Conflict(f"session {row['id']} has not finished ({row['status']}, {row['steps_done']} steps): "
                       "its record is made when it is done")
    return RunRecord(
        instructor=config["instructor"], run=config.get("run") or 0, seed=config["seed"],
        cumulative=np.array([s["cumulative_reward"] for s in steps]),
        td_errors=np.array([s["td_error"] for s in steps]),
        td_errors_after=np.array([s["td_error_after"] for s in steps]),
        q=np.array(final["q"]), energy_total=np.array(final["energy_total"]),
        visits=np.array(final["visits"]), interactions=sum(1 for s in steps if s["asked"]),
        suggestions=[s["suggestion"] for s in steps if s["asked"]], stored_cells=scene["stored_cells"],
        rows=scene["rows"], cols=scene["cols"], meta={"session": row["id"], "learner": config["learner"],
                                    "robot": config["robot"], "start": row["start"],
                                    "perception": config.get("memory") or None,
                                    **({"instructors": config["instructors"], "trust_model": config["trust_model"]}
                                       if config.get("trust_model") else {})},
        cell_kinds=scene.get("cell_kinds"),
    )


def experiment_info(store: Store, experiment_id: str, with_summary: bool = False,
                    queue_positions: dict[str, int] | None = None) -> ExperimentInfo:
    """``queue_positions``: the waiting sessions' places in the agent's queue."""
    exp = store.experiment(experiment_id)
    if exp is None:
        raise NotFound(f"no experiment {experiment_id!r}")
    rows = [store.session(sid) for sid in exp["sessions"]]
    positions = queue_positions or {}
    infos = [session_info(r, positions.get(r["id"])) for r in rows]
    counts = {status: sum(1 for i in infos if i.status == status) for status in STATUSES}
    if counts["failed"]:
        status = "failed"
    elif counts["cancelled"]:
        status = "cancelled"
    elif all(i.status == "done" for i in infos):
        status = "done"
    else:
        status = "running"
    summary = None
    if with_summary and status == "done":
        runs: dict[str, list[RunRecord]] = {}
        for row in rows:
            record = run_record(row, store.steps(row["id"]))
            runs.setdefault(record.instructor, []).append(record)
        summary = summarize(runs)
    return ExperimentInfo(
        id=experiment_id, status=status, steps_done=sum(i.steps_done for i in infos),
        steps_total=sum(i.iterations for i in infos), counts=counts, sessions=infos, summary=summary,
    )
