"""Children spawned by the command as its console script runs it: the script is not run again in
each of them (multiprocessing's rule for a script, which it skips for a package's ``__main__``);
children forked from the preloaded server take on their starter's folder and environment."""

from __future__ import annotations

import json
import os
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

#: a script like the console script pip writes, that notes each time it is run in a child
SCRIPT = """\
import multiprocessing
import os
import sys

if __name__ != "__main__":
    with open(os.environ["RUNS_OF_THE_SCRIPT"], "a") as f:
        f.write(__name__ + "\\n")

from trustlab.spawning import spawning

if __name__ == "__main__":
    ctx = multiprocessing.get_context("spawn")
    child = ctx.Process(target=os.getpid)
    if sys.argv[1] == "spawning":
        with spawning():
            child.start()
    else:
        child.start()
    child.join()
    assert sys.modules["__main__"].__spec__ is None  # as it was
    sys.exit(child.exitcode)
"""


@pytest.mark.parametrize("how, runs", [("plain", ["__mp_main__"]), ("spawning", [])])
def test_a_spawned_child_does_not_run_the_console_script_again(tmp_path, how, runs):
    script, mark = tmp_path / "trustlab-script.py", tmp_path / "runs.txt"
    script.write_text(SCRIPT)
    mark.touch()
    env = os.environ | {"RUNS_OF_THE_SCRIPT": str(mark), "PYTHONPATH": str(REPO)}
    done = subprocess.run([sys.executable, str(script), how], env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert mark.read_text().split() == runs  # plain: multiprocessing's own rule, seen to hold


#: a command that starts the server its workers are forked from in one folder and environment, then
#: moves to another folder and profile, and runs an experiment over two workers into a relative folder
MOVED = """\
import asyncio
import os
import sys
from pathlib import Path

from rich.console import Console

from trustlab.experiment import ExperimentOptions
from trustlab.protocol import run_experiment
from trustlab.spawning import start_warm_server, warm_children

assert warm_children()
os.chdir(sys.argv[1])
start_warm_server()  # its folder and environment: these
os.chdir(sys.argv[2])
os.environ["TRUSTLAB_MEMORY_PERCEPTION"] = "clean"
opts = ExperimentOptions(transport="core", runs=1, iterations=5, instructors=("reliable", "random"), workers=2,
                         out=Path("results"))
asyncio.run(run_experiment(opts, Console(quiet=True)))
"""


@pytest.mark.skipif(sys.platform == "win32", reason="no forking server on Windows: children are spawned there")
def test_forked_workers_take_on_their_starters_folder_and_environment(tmp_path):
    """The server keeps the folder and environment it started with; each worker and figure process
    forked from it works in its starter's folder (multiprocessing's doing) and takes on its
    environment, as a spawned one inherits both."""
    first, then = tmp_path / "first", tmp_path / "then"
    first.mkdir()
    then.mkdir()
    script = tmp_path / "moved.py"
    script.write_text(MOVED)
    env = {k: v for k, v in os.environ.items() if k != "TRUSTLAB_MEMORY_PERCEPTION"} | {"PYTHONPATH": str(REPO)}
    done = subprocess.run([sys.executable, str(script), str(first), str(then)], env=env, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert not (first / "results").exists()
    out = then / "results"
    assert {p.name for p in out.glob("agent-*.sqlite")} == {"agent-0.sqlite", "agent-1.sqlite"}
    assert (out / "report.md").is_file() and list((out / "figures").glob("*.png"))
    with sqlite3.connect(out / "agent-0.sqlite") as db:
        (config,) = db.execute("SELECT config FROM sessions").fetchone()
    assert json.loads(config)["memory"]["profile"] == "clean", config


def test_a_process_that_imports_the_preload_keeps_its_exit_status():
    """Only the server ends at once: anything else that imports what it preloads (a test, a tool)
    exits with its own status."""
    done = subprocess.run([sys.executable, "-c", "import trustlab.warm, sys; sys.exit(3)"],
                          env=os.environ | {"PYTHONPATH": str(REPO)}, capture_output=True, text=True, timeout=120)
    assert done.returncode == 3, done.stderr
