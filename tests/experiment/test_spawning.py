"""Children spawned by the command as its console script runs it: the script is not run again in
each of them (multiprocessing's rule for a script, which it skips for a package's ``__main__``)."""

from __future__ import annotations

import os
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
