"""The core imports without the web framework: each module in a fresh interpreter, then a
look at what came with it."""

from __future__ import annotations

import json

import pytest
from probes import run_python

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
    "services.common.errors",
    "services.agent.configs",
    "services.agent.session",
    "trustlab.core",
]

PROBE = """
import importlib, json, sys
importlib.import_module(sys.argv[1])
print(json.dumps(sorted(m for m in sys.modules if m.split(".")[0] in {framework!r})))
"""


def framework_after_import(module: str) -> list[str]:
    """The framework's modules loaded once ``module`` is imported in a fresh interpreter of this tree."""
    return json.loads(run_python(PROBE.format(framework=set(FRAMEWORK)), module))


@pytest.mark.parametrize("module", CORE)
def test_a_core_module_imports_without_the_framework(module):
    loaded = framework_after_import(module)
    assert loaded == [], f"importing {module} brings in {loaded}"


def test_the_probe_sees_the_framework_where_it_is():
    assert {"fastapi", "starlette"} <= {m.split(".")[0] for m in framework_after_import("services.common.http")}


def test_the_core_transport_loads_no_web_stack():
    """A worker of `--transport core` imports its system without FastAPI, an HTTP client or matplotlib
    (docs/performance.md): what the server its workers are forked from preloads (trustlab/warm.py)."""
    probe = ("import json, sys; import trustlab.warm; "
             "print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in "
             "('fastapi', 'starlette', 'aiohttp', 'httpx', 'uvicorn', 'matplotlib'))))")
    assert json.loads(run_python(probe)) == []
