"""SQLite persistence of sessions, their steps and experiments (the embedded default).

WAL mode and one transaction per step: a crash loses at most the step in flight,
and a session resumes from its last recorded step. Steps are keyed by
(session, step), so a step can never be recorded twice.

The WAL is copied into the database (checkpointed) by a thread of the store's own, on a
connection of its own, every :data:`CHECKPOINT_EVERY` seconds, not by the commit that
happens to fill it: a checkpoint waits for the disk twice (its fsyncs), which in a step's
commit held up the event loop and every session on it.
"""

from __future__ import annotations

import json
import sqlite3
import threading
import time
from pathlib import Path
from typing import Any

from domain.errors import Unavailable
from domain.sarsa import LearnerParams, td_error_after

#: seconds between two checkpoints of a file database's WAL
CHECKPOINT_EVERY = 0.5

SCHEMA = """
CREATE TABLE IF NOT EXISTS sessions (
    id TEXT PRIMARY KEY,
    config TEXT NOT NULL,
    status TEXT NOT NULL,
    steps_done INTEGER NOT NULL DEFAULT 0,
    cumulative_reward INTEGER NOT NULL DEFAULT 0,
    interactions INTEGER NOT NULL DEFAULT 0,
    start TEXT,
    final TEXT,
    error TEXT,
    experiment_id TEXT,
    created REAL NOT NULL,
    updated REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS steps (
    session_id TEXT NOT NULL REFERENCES sessions(id),
    step INTEGER NOT NULL,
    record TEXT NOT NULL,
    PRIMARY KEY (session_id, step)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS experiments (
    id TEXT PRIMARY KEY,
    config TEXT NOT NULL,
    sessions TEXT NOT NULL,
    created REAL NOT NULL
);
"""


#: the shape of the stored records (SQLite's user_version); a database of an older shape is
#: migrated when opened. 1: each step holds ``td_error_after``
VERSION = 1


class StoreError(Unavailable):
    """The database cannot be opened or written (a full or read-only disk); answered as a 503."""


class Store:
    """One connection, used from the event loop's thread (calls are short)."""

    def __init__(self, path: str | Path) -> None:
        self.path = str(path)
        try:
            if self.path != ":memory:":
                Path(self.path).parent.mkdir(parents=True, exist_ok=True)
            self.db = sqlite3.connect(self.path, check_same_thread=False, isolation_level=None)
            self.db.execute("PRAGMA journal_mode=WAL")
            self.db.execute("PRAGMA synchronous=NORMAL")
            self.db.execute("PRAGMA foreign_keys=ON")
            self.db.executescript(SCHEMA)
            self._migrate()
        except (OSError, sqlite3.Error) as exc:  # OSError: its folder cannot be made
            raise StoreError(f"cannot open the agent's database {self.path}: {exc} "
                             "(TRUSTLAB_AGENT_DB must name a file in a writable folder)") from None
        self.db.row_factory = sqlite3.Row
        self._lock = threading.Lock()
        self._checkpointer = None
        if self.path != ":memory:":
            self.db.execute("PRAGMA wal_autocheckpoint=0")  # the checkpointer's work
            self._checkpointer = _Checkpointer(self.path)
        # statuses that could not be written (the disk is full): reported until they can be
        self._unwritten: dict[str, dict] = {}

    def close(self) -> None:
        if self._checkpointer is not None:
            self._checkpointer.stop()
        self.db.close()  # the last connection to close checkpoints what is left

    def _migrate(self) -> None:
        """Bring a database written by an older agent to :data:`VERSION`, in one transaction."""
        if self.db.execute("PRAGMA user_version").fetchone()[0] >= VERSION:
            return
        self.db.execute("BEGIN IMMEDIATE")
        try:
            learners = {sid: LearnerParams(**json.loads(config)["learner"])
                        for sid, config in self.db.execute("SELECT id, config FROM sessions")}
            for session_id, step, text in self.db.execute("SELECT session_id, step, record FROM steps").fetchall():
                record = json.loads(text)
                if "td_error_after" not in record:
                    self.db.execute("UPDATE steps SET record = ? WHERE session_id = ? AND step = ?",
                                    (json.dumps(with_td_error_after(record, learners[session_id])), session_id, step))
            self.db.execute(f"PRAGMA user_version = {VERSION}")
            self.db.execute("COMMIT")
        except BaseException:
            self.db.execute("ROLLBACK")
            raise

    def _write(self, statements: list[tuple[str, tuple]]) -> None:
        with self._lock:
            try:
                self.db.execute("BEGIN IMMEDIATE")
                for sql, args in statements:
                    self.db.execute(sql, args)
                self.db.execute("COMMIT")
            except sqlite3.Error as exc:
                if self.db.in_transaction:
                    self.db.execute("ROLLBACK")
                raise StoreError(f"cannot write to {self.path}: {exc}") from exc

    # sessions -----------------------------------------------------------------
    def create_session(self, session_id: str, config: dict, experiment_id: str | None = None) -> None:
        """A new session, ``queued`` until the agent gives it a slot."""
        now = time.time()
        self._write([("INSERT INTO sessions (id, config, status, experiment_id, created, updated) "
                      "VALUES (?, ?, 'queued', ?, ?, ?)",
                      (session_id, json.dumps(config), experiment_id, now, now))])

    def set_start(self, session_id: str, start: dict) -> None:
        self._write([("UPDATE sessions SET start = ?, updated = ? WHERE id = ?",
                      (json.dumps(start), time.time(), session_id))])

    def set_status(self, session_id: str, status: str, error: str | None = None,
                   final: dict | None = None) -> None:
        sql = "UPDATE sessions SET status = ?, error = ?, updated = ?"
        args: list[Any] = [status, error, time.time()]
        if final is not None:
            sql += ", final = ?"
            args.append(json.dumps(final))
        try:
            self._write([(sql + " WHERE id = ?", (*args, session_id))])
        except StoreError:
            self._unwritten[session_id] = {"status": status, "error": error}
            raise
        self._unwritten.pop(session_id, None)

    def record_step(self, session_id: str, record: dict) -> None:
        """The step and the session's counters, in one transaction."""
        self._write([
            ("INSERT INTO steps (session_id, step, record) VALUES (?, ?, ?)",
             (session_id, record["step"], json.dumps(record))),
            ("UPDATE sessions SET steps_done = ?, cumulative_reward = ?, interactions = "
             "interactions + ?, updated = ? WHERE id = ?",
             (record["step"], record["cumulative_reward"], int(record["asked"]), time.time(), session_id)),
        ])

    def session(self, session_id: str) -> dict | None:
        row = self.db.execute("SELECT * FROM sessions WHERE id = ?", (session_id,)).fetchone()
        return self._session_dict(row) if row else None

    def sessions(self, status: str | tuple[str, ...] | None = None, experiment_id: str | None = None) -> list[dict]:
        """In the order they were created; ``status`` one or any of several."""
        sql, args = "SELECT * FROM sessions WHERE 1=1", []
        if status:
            statuses = (status,) if isinstance(status, str) else status
            sql += f" AND status IN ({', '.join('?' * len(statuses))})"
            args.extend(statuses)
        if experiment_id:
            sql += " AND experiment_id = ?"
            args.append(experiment_id)
        return [self._session_dict(r) for r in self.db.execute(sql + " ORDER BY created", args)]

    def steps(self, session_id: str, offset: int = 0, limit: int | None = None) -> list[dict]:
        rows = self.db.execute(
            "SELECT record FROM steps WHERE session_id = ? AND step > ? ORDER BY step LIMIT ?",
            (session_id, offset, -1 if limit is None else limit))
        return [json.loads(r[0]) for r in rows]

    # experiments --------------------------------------------------------------
    def create_experiment(self, experiment_id: str, config: dict, session_ids: list[str]) -> None:
        self._write([("INSERT INTO experiments (id, config, sessions, created) VALUES (?, ?, ?, ?)",
                      (experiment_id, json.dumps(config), json.dumps(session_ids), time.time()))])

    def experiment(self, experiment_id: str) -> dict | None:
        row = self.db.execute("SELECT * FROM experiments WHERE id = ?", (experiment_id,)).fetchone()
        if not row:
            return None
        return {"id": row["id"], "config": json.loads(row["config"]),
                "sessions": json.loads(row["sessions"]), "created": row["created"]}


    def _session_dict(self, row: sqlite3.Row) -> dict:
        d = dict(row)
        for key in ("config", "start", "final"):
            d[key] = json.loads(d[key]) if d[key] else None
        return d | self._unwritten.get(d["id"], {})


def with_td_error_after(record: dict, params: LearnerParams) -> dict:
    """A step recorded before steps held ``td_error_after``, with it (after ``td_error``): the
    value follows from the TD error before the update and the learner's mu and gamma."""
    same_pair = (record["state"], record["action"]) == (record["next_state"], record["next_action"])
    out = {}
    for key, value in record.items():
        out[key] = value
        if key == "td_error":
            out["td_error_after"] = td_error_after(value, same_pair, params)
    return out
class _Checkpointer(threading.Thread):
    """Checkpoints a WAL database every CHECKPOINT_EVERY seconds (passive: it never waits
    for the writer), off the writer's thread; sqlite releases the GIL meanwhile."""

    def __init__(self, path: str) -> None:
        super().__init__(name=f"checkpoint {path}", daemon=True)
        self.db = sqlite3.connect(path, check_same_thread=False, isolation_level=None)
        self._stopping = threading.Event()
        self.start()

    def run(self) -> None:
        try:
            while not self._stopping.wait(CHECKPOINT_EVERY):
                try:
                    self.db.execute("PRAGMA wal_checkpoint(PASSIVE)")
                except sqlite3.Error:  # busy or a full disk: the WAL keeps the commits, try again
                    pass
        finally:
            self.db.close()

    def stop(self) -> None:
        self._stopping.set()
        self.join()
