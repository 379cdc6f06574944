"""The agent's queue for its stepping slots: first come, first served; one session at a time per real robot."""

from __future__ import annotations

from services.agent.slots import Slots

PEPPER = "tcp://192.0.2.7:9559"


async def test_waiting_sessions_start_in_order_as_slots_and_robots_free_up():
    slots = Slots(2)
    assert slots.take("a", None) is None and slots.take("r1", PEPPER) is None  # two slots, both taken
    b, r2, c = slots.take("b", None), slots.take("r2", PEPPER), slots.take("c", None)
    assert slots.positions() == {"b": 1, "r2": 2, "c": 3} and slots.free() == 0
    slots.release("r1")  # one slot: b first; r2 waits (no room) though its robot is free
    assert b.done() and not r2.done() and not c.done()
    assert slots.positions() == {"r2": 1, "c": 2} and slots.position("b") is None
    slots.release("a")
    assert r2.done() and not c.done() and slots.position("c") == 1
    slots.release("c")  # leaves the queue (cancelled): nobody waits any more
    assert c.cancelled() and slots.waiting == {}


async def test_a_real_robot_steps_one_session_at_a_time_while_simulated_ones_pass():
    slots = Slots(4)
    assert slots.take("r1", PEPPER) is None
    r2 = slots.take("r2", PEPPER)
    assert r2 is not None and slots.position("r2") == 1
    assert slots.take("s1", None) is None  # a slot is free and a simulated robot shares nothing
    slots.release("s1")
    assert not r2.done()
    slots.release("r1")
    assert r2.done() and slots.stepping == {"r2": PEPPER}
