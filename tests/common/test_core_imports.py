"""The core imports without the web framework: each module in a fresh interpreter, then a
look at what came with it."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

FRAMEWORK = ("fastapi", "starlette", "httpx")

CORE = [
    "domain.errors",
    "services.common.scene",
    "domain.imaging",
    "services.memory.hopfield",
    "services.memory.kernels",
    "services.memory.reference",
    "services.memory.preprocess",
    "services.memory.bank",
    "services.memory.permutation",
    "domain.sarsa",
    "domain.step",
    "domain.records",
    "domain.metrics",
    "domain.stats",
    "services.instructors.strategies",
    "services.screen.display",
    "domain.command",
    "clients.pepper.camera",
    "clients.pepper.robot",
    "clients.pepper.sim",
]

ROOT = Path(__file__).resolve().parents[2]
PROBE = """
import importlib, json, sys
importlib.import_module(sys.argv[1])
print(json.dumps(sorted(m for m in sys.modules if m.split(".")[0] in {framework!r})))
"""


def framework_after_import(module: str) -> list[str]:
    """The framework's modules loaded once ``module`` is imported in a fresh interpreter of this tree."""
    env = os.environ | {"PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    probe = subprocess.run([sys.executable, "-c", PROBE.format(framework=set(FRAMEWORK)), module],
                           capture_output=True, text=True, timeout=120, env=env)
    assert probe.returncode == 0, probe.stderr
    return json.loads(probe.stdout)


@pytest.mark.parametrize("module", CORE)
def test_a_core_module_imports_without_the_framework(module):
    loaded = framework_after_import(module)
    assert loaded == [], f"importing {module} brings in {loaded}"


def test_the_probe_sees_the_framework_where_it_is():
    assert {"fastapi", "starlette"} <= {m.split(".")[0] for m in framework_after_import("services.common.http")}


def test_the_core_transport_loads_no_web_stack():
    """A worker of `--transport core` imports its system without FastAPI or aiohttp (docs/performance.md)."""
    probe = ("import json, sys; import trustlab.workers, trustlab.core; "
             "print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in "
             "('fastapi', 'starlette', 'aiohttp', 'uvicorn', 'matplotlib'))))")
    env = os.environ | {"PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120, env=env)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout) == []
