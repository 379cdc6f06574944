"""The human instructor: the robot's questions wait here until a person answers one.

``ask`` parks a request and waits (bounded) for :meth:`Console.answer`, which the web
console (``GET /console``) calls when a person clicks a cell. Runs on the service's
event loop only (async route handlers), so no locking.
"""

from __future__ import annotations

import asyncio
import itertools
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import datetime, timedelta, timezone

from domain.errors import Invalid, NotFound, TimedOut

HUMAN = "human"
HUMAN_DESCRIPTION = "a person clicks the next cell in the web console (GET /console)"


class NoAnswer(TimedOut):
    """Nobody answered in the console in time."""


@dataclass
class Question:
    request: int
    state: int
    asked_at: datetime
    expires_at: datetime
    answer: asyncio.Future[int] = field(repr=False)


def _utc_now() -> datetime:
    return datetime.now(timezone.utc)


class Console:
    def __init__(self, *, clock: Callable[[], datetime] = _utc_now) -> None:
        self._clock = clock
        self._ids = itertools.count(1)
        self._waiting: dict[int, Question] = {}  # in the order asked

    def pending(self) -> list[Question]:
        return list(self._waiting.values())

    async def ask(self, state: int, timeout: float) -> int:
        """Wait up to ``timeout`` seconds for a person's answer; :class:`NoAnswer` (504) if none."""
        now = self._clock()
        question = Question(
            request=next(self._ids),
            state=state,
            asked_at=now,
            expires_at=now + timedelta(seconds=timeout),
            answer=asyncio.get_running_loop().create_future(),
        )
        self._waiting[question.request] = question
        try:
            return await asyncio.wait_for(question.answer, timeout)
        except TimeoutError:
            raise NoAnswer(
                f"no one answered in the human console within {timeout:g} s "
                f"(request {question.request}, state {state}); open GET /console to advise the robot"
            ) from None
        finally:
            self._waiting.pop(question.request, None)

    def answer(self, next_state: int, n_cells: int, request: int | None = None) -> Question:
        """Answer ``request`` (or the oldest waiting one) with ``next_state``."""
        if not 0 <= next_state < n_cells:
            raise Invalid(f"next_state {next_state} is out of range: the scene has cells 0 to {n_cells - 1}")
        if request is None:
            if not self._waiting:
                raise NotFound("no one is waiting for advice right now")
            request = next(iter(self._waiting))
        question = self._waiting.pop(request, None)
        if question is None:
            raise NotFound(f"no request {request} is waiting (answered already, timed out, or never asked)")
        question.answer.set_result(next_state)
        return question
