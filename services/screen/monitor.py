"""What the monitor shows right now, and who wants to know when it changes.

The monitor starts on the grid (frame 0); every open, even of the cell already shown,
is a new frame with the next frame number, so a camera can tell a fresh frame from a
stale one. Watchers (the kiosk's server-sent events) get one notification per change.
All methods run on the service's event loop (async route handlers), so no locking.
"""

from __future__ import annotations

import asyncio
import re
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass
from datetime import datetime, timezone

from domain.errors import Invalid

#: changes kept for a watcher that has not read them yet; past this the oldest are dropped
#: (a stuck kiosk must not grow the service's memory; the latest frame always gets through).
WATCHER_BACKLOG = 64


def _utc_now() -> datetime:
    return datetime.now(timezone.utc)


@dataclass(frozen=True)
class Shown:
    """One frame: ``cell`` is the opened cell, or None for the whole grid."""

    cell: int | None
    frame: int
    at: datetime


class Monitor:
    def __init__(self, n_cells: int, *, clock: Callable[[], datetime] = _utc_now) -> None:
        self.n_cells = n_cells
        self._clock = clock
        self._shown = Shown(cell=None, frame=0, at=clock())
        self._watchers: set[asyncio.Queue[Shown]] = set()

    @property
    def shown(self) -> Shown:
        return self._shown

    def open(self, cell: int) -> Shown:
        """Show ``cell`` full-screen as the next frame."""
        if not 0 <= cell < self.n_cells:
            raise Invalid(f"there is no cell {cell}; the grid has cells 0 to {self.n_cells - 1}")
        self._shown = Shown(cell=cell, frame=self._shown.frame + 1, at=self._clock())
        for queue in self._watchers:
            if queue.full():
                queue.get_nowait()
            queue.put_nowait(self._shown)
        return self._shown

    async def watch(self) -> AsyncIterator[Shown]:
        """The current frame, then each new one as it is shown (until the caller stops)."""
        queue: asyncio.Queue[Shown] = asyncio.Queue(maxsize=WATCHER_BACKLOG)
        self._watchers.add(queue)
        try:
            yield self._shown
            while True:
                yield await queue.get()
        finally:
            self._watchers.discard(queue)

    @property
    def watchers(self) -> int:
        return len(self._watchers)


#: a monitor's name, as the OpenAPI document declares it (JSON Schema ``pattern``)
MONITOR_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$"
MONITOR_NAME = re.compile(MONITOR_PATTERN)
MAIN = "main"


class Monitors:
    """Named monitors over one scene: ``main`` is the physical one (kiosk page, a real robot);
    concurrent simulated sessions each look at their own, so they never see another's frame."""

    def __init__(self, n_cells: int, *, limit: int = 1024) -> None:
        self.n_cells = n_cells
        self.limit = limit
        self._monitors: dict[str, Monitor] = {MAIN: Monitor(n_cells)}

    def get(self, name: str) -> Monitor:
        monitor = self._monitors.get(name)
        if monitor is not None:
            return monitor
        if not MONITOR_NAME.fullmatch(name):
            raise Invalid(f"monitor name {name!r}: use 1-64 letters, digits, '_', '.' or '-'")
        if len(self._monitors) >= self.limit:
            idle = next((k for k, m in self._monitors.items() if k != MAIN and not m.watchers), None)
            if idle is None:
                raise Invalid(f"too many monitors ({self.limit}); reuse a name")
            del self._monitors[idle]
        monitor = self._monitors[name] = Monitor(self.n_cells)
        return monitor

    def __len__(self) -> int:
        return len(self._monitors)
