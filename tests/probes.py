"""A fresh interpreter of this tree, for what only a new process shows (what an import loads, how
a process ends). Imported as ``probes`` (tests/ is on the path, as for every helper here)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run_python(code: str, *args: str, timeout: float = 120) -> str:
    """``python -c code args...`` with this tree on the path; its output, once it has exited with 0."""
    env = os.environ | {"PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=timeout,
                          env=env)
    assert done.returncode == 0, done.stderr
    return done.stdout
