"""Which sessions step now and which wait: a first-come, first-served queue for the agent's slots.

At most ``capacity`` sessions step at once (TRUSTLAB_AGENT_MAX_CONCURRENT), and the sessions
of one real robot one at a time (one robot before one monitor: two at once would see each
other's frames). A session that cannot start waits in the queue, and its place there is what
``GET /sessions/{id}`` reports as ``queue_position``.

After every change the waiting sessions that can start are started, in order; so a waiting
session is always blocked (no slot, or its robot busy), and a new session may start at once
exactly when there is a slot and its robot is free.
"""

from __future__ import annotations

import asyncio


class Slots:
    def __init__(self, capacity: int) -> None:
        self.capacity = capacity
        self.stepping: dict[str, str | None] = {}  #: session -> its robot (None: simulated, shares nothing)
        self.waiting: dict[str, tuple[str | None, asyncio.Future]] = {}  #: in queue order

    def _free(self, robot: str | None) -> bool:
        return len(self.stepping) < self.capacity and (robot is None or robot not in self.stepping.values())

    def take(self, session_id: str, robot: str | None) -> asyncio.Future | None:
        """A slot for the session now (None), or a future that is done once it has one."""
        if self._free(robot):
            self.stepping[session_id] = robot
            return None
        admitted = asyncio.get_running_loop().create_future()
        self.waiting[session_id] = (robot, admitted)
        return admitted

    def release(self, session_id: str) -> None:
        """The session has ended (or left the queue): its slot goes to the next that can take it."""
        self.stepping.pop(session_id, None)
        _, admitted = self.waiting.pop(session_id, (None, None))
        if admitted is not None and not admitted.done():
            admitted.cancel()
        room, busy, chosen = self.capacity - len(self.stepping), set(self.stepping.values()), []
        for waiting_id, (robot, _) in self.waiting.items():  # in order, only as far as there is room
            if room <= 0:
                break
            if robot is None or robot not in busy:
                chosen.append(waiting_id)
                room -= 1
                busy.add(robot)
        for waiting_id in chosen:
            robot, admitted = self.waiting.pop(waiting_id)
            self.stepping[waiting_id] = robot
            if not admitted.done():
                admitted.set_result(None)

    def position(self, session_id: str) -> int | None:
        """1 for the session that starts next, ...; None when it is not waiting."""
        for place, waiting_id in enumerate(self.waiting, start=1):
            if waiting_id == session_id:
                return place
        return None

    def positions(self) -> dict[str, int]:
        return {session_id: place for place, session_id in enumerate(self.waiting, start=1)}

    def free(self) -> int:
        """Slots a new simulated session could take now."""
        return self.capacity - len(self.stepping)
