"""Disk faults: the agent's database or the results folder unwritable, the disk full mid-session.

"Unwritable" is a path under a regular file, and a read-only filesystem (a tmpfs mounted
``ro``; the tests run as root, for whom permission bits do not stop a write). "Full" is
a 256 KiB tmpfs holding the agent's database. Each is a clear error, never a corrupt
database: after the disk filled, SQLite's integrity check passes, the steps recorded are
contiguous, and once there is room the session resumes to its end.
"""

from __future__ import annotations

import contextlib
import sqlite3
import subprocess
import sys

import httpx
import pytest
from agent.test_session_http import check_records
from servers import free_port

from services.common.http import status_of

from .conftest import BODY, PATIENT
from .processes import wait_for, without_frames


@contextlib.contextmanager
def tmpfs(path, size: str, *, read_only: bool = False):
    path.mkdir()
    options = f"size={size}" + (",ro" if read_only else "")
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)], capture_output=True)
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({mounted.stderr.decode().strip()}): needs root")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], check=True)


@pytest.fixture(params=["under a file", "read-only filesystem"])
def unwritable(request, tmp_path):
    """A folder path nothing can be written to."""
    if request.param == "under a file":
        (tmp_path / "a-file").write_text("not a folder")
        yield tmp_path / "a-file" / "folder"
    else:
        with tmpfs(tmp_path / "ro", "64k", read_only=True) as ro:
            yield ro / "folder"


def trustlab(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    import os

    return subprocess.run([sys.executable, "-m", "trustlab", *args], capture_output=True, text=True, timeout=120,
                          env=os.environ | (env or {}))


def test_agent_database_unwritable_is_one_clear_error_at_start(unwritable):
    db = unwritable / "agent.sqlite"
    run = trustlab("serve", "agent", "--port", str(free_port()), "--log-level", "warning",
                   env={"TRUSTLAB_AGENT_DB": str(db)})
    output = run.stdout + run.stderr
    assert run.returncode != 0, output
    assert f"cannot open the agent's database {db}" in output and "TRUSTLAB_AGENT_DB" in output, output
    assert output.count("Traceback") <= 1, output  # one report, not a storm


def test_results_folder_unwritable_stops_the_experiment_with_a_message(unwritable):
    run = trustlab("experiment", "--out", str(unwritable), "--runs", "1", "--iterations", "3")
    assert run.returncode == 1, run.stdout + run.stderr
    assert f"error: cannot write results to {unwritable}" in run.stderr, run.stderr
    assert "Traceback" not in run.stdout + run.stderr


def test_disk_full_fails_the_session_clearly_and_corrupts_nothing(system, reference, tmp_path):
    with tmpfs(tmp_path / "disk", "256k") as disk:
        db = disk / "agent.sqlite"
        launcher = system.another_agent("on-a-small-disk", retry_for=PATIENT, db=db)
        try:
            with httpx.Client(base_url=launcher.urls["agent"], timeout=30) as http:
                session_id = http.post("/sessions", json=BODY).json()["id"]
                failed = wait_for(http, session_id, ("failed", "done"))
                assert failed["status"] == "failed", "\n".join(system.output[-60:])  # the agent's last words
                assert "disk is full" in failed["error"] and str(db) in failed["error"], failed["error"]
                with contextlib.closing(sqlite3.connect(db)) as con:
                    assert con.execute("PRAGMA integrity_check").fetchall() == [("ok",)]
                    numbers = [n for (n,) in con.execute("SELECT step FROM steps WHERE session_id = ? ORDER BY step",
                                                         (session_id,))]
                assert numbers == list(range(1, failed["steps_done"] + 1)) and 0 < len(numbers) < BODY["iterations"]
                kept = http.get(f"/sessions/{session_id}/steps").json()
                check_records(kept, failed["steps_done"])
                # room again: the session picks up after its last recorded step
                subprocess.run(["mount", "-o", "remount,size=16m", str(disk)], check=True)
                assert http.post(f"/sessions/{session_id}/resume").status_code == 200
                info = wait_for(http, session_id, ("done", "failed"))
                assert info["status"] == "done", info
                steps = http.get(f"/sessions/{session_id}/steps").json()
        finally:
            launcher.stop()
    check_records(steps, BODY["iterations"])
    assert without_frames(steps) == without_frames(reference)


def test_a_status_the_full_disk_refuses_is_still_reported(tmp_path):
    from services.agent.store import Store, StoreError

    with tmpfs(tmp_path / "disk", "128k") as disk:
        store = Store(disk / "agent.sqlite")
        try:
            store.create_session("s", {"iterations": 3})
            with contextlib.suppress(OSError), open(disk / "filler", "wb") as filler:
                while True:  # take every byte left
                    filler.write(b"\0" * 4096)
                    filler.flush()
            record = {"step": 1, "cumulative_reward": 1, "asked": False}
            with pytest.raises(StoreError, match="disk is full") as refused:
                store.record_step("s", record)
            assert status_of(refused.value) == 503
            with pytest.raises(StoreError):
                store.set_status("s", "failed", error="StoreError: disk is full")
            assert store.session("s")["status"] == "failed" and "disk is full" in store.session("s")["error"]
            assert [s["status"] for s in store.sessions()] == ["failed"]
            (disk / "filler").unlink()
            store.set_status("s", "running")  # room again: written, and what is read is the database
            assert store.session("s")["status"] == "running" and store.steps("s") == []
            assert store.db.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        finally:
            store.close()
