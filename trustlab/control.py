"""`trustlab sessions` and `trustlab cancel`: look at the agent's work and stop it.

Both talk to the agent at ``TRUSTLAB_AGENT_URL`` (DESIGN's http://127.0.0.1:8004 when unset),
sending ``TRUSTLAB_TOKEN`` when it is set, as every client does.
"""

from __future__ import annotations

from domain.errors import Unavailable, UpstreamError
from services.agent.client import AgentClient
from services.agent.schemas import SessionInfo
from services.common.errors import ServiceError
from trustlab.experiment import configured_urls


class ControlError(UpstreamError):
    """The agent refused what was asked; the message is its answer."""


class AgentUnreachable(Unavailable, ControlError):
    """No agent answers at the URL configured."""


def agent_client() -> AgentClient:
    return AgentClient(configured_urls()["agent"], timeout=60)


def _unreachable(agent: AgentClient) -> AgentUnreachable:
    return AgentUnreachable(f"no agent answers at {agent.base_url}: start the services with `trustlab up`, "
                            "or point TRUSTLAB_AGENT_URL at yours")


async def list_sessions(status: str | None = None) -> list[SessionInfo]:
    async with agent_client() as agent:
        try:
            return await agent.sessions(status)
        except ServiceError as exc:
            if exc.unreachable:
                raise _unreachable(agent) from exc
            raise ControlError(str(exc.detail or exc)) from exc


def session_lines(sessions: list[SessionInfo]) -> list[str]:
    """One line a session: id, status (with its place in the queue), instructor, progress, reward, experiment."""
    lines = [f"{'id':<18} {'status':<12} {'instructor':<14} {'steps':>13} {'reward':>7}  experiment"]
    for s in sessions:
        status = f"queued #{s.queue_position}" if s.status == "queued" and s.queue_position else s.status
        steps = f"{s.steps_done}/{s.iterations}"
        lines.append(f"{s.id:<18} {status:<12} {s.instructor:<14} {steps:>13} {s.cumulative_reward:>+7d}  "
                     f"{s.experiment_id or '-'}")
    return lines


async def cancel(ids: list[str]) -> tuple[list[str], list[str]]:
    """Cancel each id, an experiment's or a session's; returns (what was cancelled, what could not be)."""
    done, refused = [], []
    async with agent_client() as agent:
        for target in ids:
            try:
                done.append(await _cancel_one(agent, target))
            except ServiceError as exc:
                if exc.unreachable:
                    raise _unreachable(agent) from exc
                refused.append(f"{target}: {exc.detail or exc}")
    return done, refused


async def _cancel_one(agent: AgentClient, target: str) -> str:
    try:
        experiment = await agent.cancel_experiment(target)
    except ServiceError as exc:
        if exc.status != 404:
            raise
    else:
        counts = ", ".join(f"{n} {status}" for status, n in experiment.counts.items() if n)
        return f"experiment {target}: {experiment.status} ({counts}; {experiment.steps_done} steps kept)"
    try:
        session = await agent.cancel(target)
    except ServiceError as exc:
        if exc.status == 404:
            raise ServiceError(f"no session or experiment {target!r} at {agent.base_url}", url=exc.url,
                               status=404, detail=f"no session or experiment {target!r} at {agent.base_url}") from exc
        raise
    return f"session {target}: {session.status} after {session.steps_done} of {session.iterations} steps (kept)"
