"""A database written before steps held ``td_error_after``: migrated when opened, its sessions resume."""

from __future__ import annotations

import contextlib
import json
import shutil
import sqlite3

from services.agent.session import SessionConfig, SessionRunner
from services.agent.store import VERSION, Store
from trustlab.core import CoreSystem


def as_an_older_agent_wrote_it(path, cut_at: int) -> None:
    """The session ``cut`` of the database at ``path`` unfinished after ``cut_at`` steps, its steps
    without ``td_error_after``, the database without a user_version: what an older agent left."""
    with contextlib.closing(sqlite3.connect(path)) as db, db:
        db.execute("DELETE FROM steps WHERE session_id = 'cut' AND step > ?", (cut_at,))
        db.execute("UPDATE sessions SET status = 'running', final = NULL, steps_done = ? WHERE id = 'cut'",
                   (cut_at,))
        for step, text in db.execute("SELECT step, record FROM steps").fetchall():
            record = json.loads(text)
            del record["td_error_after"]
            db.execute("UPDATE steps SET record = ? WHERE step = ?", (json.dumps(record), step))
        db.execute("PRAGMA user_version = 0")


async def test_an_older_database_is_migrated_and_its_unfinished_session_resumes(tmp_path):
    system = CoreSystem.of()
    config = SessionConfig(instructor="less-reliable", iterations=60, seed=23, n_states=20)
    path = tmp_path / "agent.sqlite"
    store = Store(path)
    store.create_session("cut", config.as_dict())
    await SessionRunner("cut", config, store, system.session_world(config)).run()
    whole = store.steps("cut")
    store.close()
    older = tmp_path / "older.sqlite"
    shutil.copy(path, older)
    as_an_older_agent_wrote_it(older, 25)
    with contextlib.closing(sqlite3.connect(older)) as db:
        assert all("td_error_after" not in json.loads(t) for (t,) in db.execute("SELECT record FROM steps"))

    store = Store(older)
    assert store.db.execute("PRAGMA user_version").fetchone()[0] == VERSION
    migrated = store.steps("cut")
    assert migrated == whole[:25]  # key for key and in order: what the learner records today
    await SessionRunner("cut", config, store, system.session_world(config)).run()
    strip = lambda steps: [{k: v for k, v in s.items() if k != "frame"} for s in steps]  # noqa: E731
    assert store.session("cut")["status"] == "done"
    assert strip(store.steps("cut")) == strip(whole)
    store.close()
    again = Store(older)  # opened again: nothing left to migrate, nothing changed
    assert again.steps("cut")[:25] == migrated
    again.close()
