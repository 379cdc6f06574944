"""Typed async client of the agent's control API (what `trustlab experiment` drives)."""

from __future__ import annotations

from services.common.client import ServiceClient

from .schemas import ExperimentCreate, ExperimentInfo, SessionCreate, SessionCreated, SessionInfo


class AgentClient(ServiceClient):
    service = "agent"

    async def create_session(self, req: SessionCreate) -> SessionCreated:
        r = await self.request("POST", "/sessions", json=req.model_dump(exclude_none=True))
        return SessionCreated.model_validate(r.json())

    async def session(self, session_id: str) -> SessionInfo:
        return SessionInfo.model_validate(await self.get_json(f"/sessions/{session_id}"))

    async def steps(self, session_id: str, offset: int = 0, limit: int | None = None) -> list[dict]:
        """The session's steps after step ``offset``, at most ``limit`` of them (None: all)."""
        params = {"offset": offset} if limit is None else {"offset": offset, "limit": limit}
        return await self.get_json(f"/sessions/{session_id}/steps", params=params)

    async def record(self, session_id: str) -> dict:
        """The finished session as a run record (trustlab.analysis.RunRecord.to_dict())."""
        return await self.get_json(f"/sessions/{session_id}/record")

    async def resume(self, session_id: str) -> SessionInfo:
        r = await self.request("POST", f"/sessions/{session_id}/resume")
        return SessionInfo.model_validate(r.json())

    async def create_experiment(self, req: ExperimentCreate) -> ExperimentInfo:
        r = await self.request("POST", "/experiments", json=req.model_dump(exclude_none=True))
        return ExperimentInfo.model_validate(r.json())

    async def experiment(self, experiment_id: str) -> ExperimentInfo:
        return ExperimentInfo.model_validate(await self.get_json(f"/experiments/{experiment_id}"))

    async def sessions(self, status: str | None = None) -> list[SessionInfo]:
        params = {"status": status} if status else None
        return [SessionInfo.model_validate(s) for s in await self.get_json("/sessions", params=params)]

    async def cancel(self, session_id: str) -> SessionInfo:
        r = await self.request("POST", f"/sessions/{session_id}/cancel")
        return SessionInfo.model_validate(r.json())

    async def cancel_experiment(self, experiment_id: str) -> ExperimentInfo:
        r = await self.request("POST", f"/experiments/{experiment_id}/cancel")
        return ExperimentInfo.model_validate(r.json())
