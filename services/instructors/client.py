"""Typed async client of the instructor service (what the agent uses to ask for advice).

    async with InstructorsClient("http://127.0.0.1:8002") as instructors:
        advice = await instructors.suggest("mixed", 4, seed=7, reliability=0.7)
        advice.next_state

Failures are :class:`~services.common.errors.ServiceError` (``status`` None when the
service could not be reached).
"""

from __future__ import annotations

from services.common.client import ServiceClient
from services.instructors.schemas import (
    SEED_HEADER,
    Answered,
    CaregiverInfo,
    CaregiverStepInfo,
    ConsoleState,
    InstructorInfo,
    InstructorList,
    Suggestion,
)


class InstructorsClient(ServiceClient):
    service = "instructors"

    async def list(self) -> list[InstructorInfo]:
        return InstructorList.model_validate(await self.get_json("/instructors")).instructors

    async def suggest(
        self, name: str, state: int, *, seed: int | None = None, timeout: float | None = None, **params: float
    ) -> Suggestion:
        """Advice for the robot at ``state``; ``seed`` makes it repeat, ``params`` e.g. ``reliability``.

        ``timeout`` overrides the client's for this call: a ``human`` suggestion waits for a
        click, so give it more than the service's console timeout.
        """
        headers = {} if seed is None else {SEED_HEADER: str(seed)}
        extra = {} if timeout is None else {"timeout": timeout}
        response = await self.request(
            "GET", f"/instructors/{name}/suggest", params={"state": state, **params}, headers=headers, **extra
        )
        return Suggestion.model_validate(response.json())

    async def create_caregiver(self, name: str, session: str, *, seed: int, state: int,
                               trust: list[list[float]] | None = None) -> CaregiverInfo:
        """A caregiver for learner ``session`` (the same call again answers the one made before)."""
        body = {"session": session, "seed": seed, "state": state, "trust": trust}
        response = await self.request("POST", f"/instructors/{name}/sessions", json=body)
        return CaregiverInfo.model_validate(response.json())

    async def report_step(self, name: str, session: str, record: dict) -> CaregiverStepInfo:
        """One learner step (its step record) to its caregiver, which looks at the same cell and learns."""
        response = await self.request("POST", f"/instructors/{name}/sessions/{session}/steps", json=record)
        return CaregiverStepInfo.model_validate(response.json())

    async def caregiver(self, name: str, session: str) -> CaregiverInfo:
        return CaregiverInfo.model_validate(await self.get_json(f"/instructors/{name}/sessions/{session}"))

    async def pending(self) -> ConsoleState:
        """The human console's waiting questions."""
        return ConsoleState.model_validate(await self.get_json("/console/pending"))

    async def answer(self, next_state: int, *, request: int | None = None) -> Answered:
        """Answer a waiting human question (the oldest when ``request`` is None), as the console does."""
        body = {"next_state": next_state, "request": request}
        response = await self.request("POST", "/console/answer", json=body)
        return Answered.model_validate(response.json())
