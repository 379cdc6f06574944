"""What the monitor shows, frame numbers, and change notification (no HTTP)."""

from datetime import datetime, timezone

import pytest

from domain.errors import Invalid
from services.screen.monitor import WATCHER_BACKLOG, Monitor


def test_starts_on_the_grid_and_numbers_every_open():
    ticks = iter(datetime(2021, 8, 23, 12, 0, s, tzinfo=timezone.utc) for s in range(10))
    monitor = Monitor(20, clock=lambda: next(ticks))
    assert (monitor.shown.cell, monitor.shown.frame, monitor.shown.at.second) == (None, 0, 0)
    first = monitor.open(13)
    again = monitor.open(13)  # the same cell again is a new frame
    assert (first.cell, first.frame, first.at.second) == (13, 1, 1)
    assert (again.cell, again.frame, again.at.second) == (13, 2, 2)
    assert monitor.shown == again


@pytest.mark.parametrize("cell", [-1, 20, 99])
def test_refuses_a_cell_outside_the_grid_and_keeps_showing(cell):
    monitor = Monitor(20)
    monitor.open(4)
    with pytest.raises(Invalid, match=f"no cell {cell}; the grid has cells 0 to 19"):
        monitor.open(cell)
    assert (monitor.shown.cell, monitor.shown.frame) == (4, 1)


async def test_a_watcher_gets_the_current_frame_then_one_event_per_change():
    monitor = Monitor(20)
    monitor.open(2)
    watch = monitor.watch()
    assert (await anext(watch)).frame == 1
    assert monitor.watchers == 1
    monitor.open(5)
    monitor.open(5)
    monitor.open(7)
    got = [await anext(watch) for _ in range(3)]
    assert [(s.cell, s.frame) for s in got] == [(5, 2), (5, 3), (7, 4)]
    await watch.aclose()
    assert monitor.watchers == 0


async def test_a_stuck_watcher_keeps_only_the_latest_changes():
    monitor = Monitor(20)
    watch = monitor.watch()
    await anext(watch)
    for i in range(WATCHER_BACKLOG + 6):
        monitor.open(i % 20)
    got = [(await anext(watch)).frame for _ in range(WATCHER_BACKLOG)]
    assert got == list(range(7, WATCHER_BACKLOG + 7))
    await watch.aclose()
