"""The layers read top-down (``trustlab.layers``: domain, robot, services, trustlab, bench): no
import up the layers, none into another service's internals, no circle; lazy imports count."""

from __future__ import annotations

import subprocess
import sys

from trustlab import layers


def test_the_tree_keeps_its_layers():
    edges = layers.graph()
    assert layers.violations(edges) == [], "imports against the layers:\n" + "\n".join(
        f"{a} -> {b}: {why}" for a, b, why in layers.violations(edges))
    assert layers.circles(edges) == [], "modules importing each other: " + "; ".join(
        " <-> ".join(c) for c in layers.circles(edges))


def test_a_service_importing_another_services_internals_is_refused(tmp_path):
    """A made-up tree: the agent reaches into the instructors' strategies, lazily."""
    for path, text in {
        "domain/__init__.py": "", "domain/step.py": "",
        "services/__init__.py": "", "services/common/__init__.py": "", "services/common/http.py": "",
        "services/instructors/__init__.py": "", "services/instructors/strategies.py": "",
        "services/instructors/client.py": "from domain.step import x\n",
        "services/agent/__init__.py": "",
        "services/agent/session.py": ("from services.instructors.client import C\nfrom services.common.http import e\n"
                                      "def f():\n    from services.instructors.strategies import S\n"),
        "clients/__init__.py": "", "clients/pepper/__init__.py": "",
        "clients/pepper/sim.py": "from services.common.http import e\n",
        "domain/caregiver.py": "import typing\nif typing.TYPE_CHECKING:\n    from clients.pepper.sim import R\n",
    }.items():
        (tmp_path / path).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / path).write_text(text)
    # the packages whose __init__ an import runs count too (clients -> services, ...): the modules named here
    found = [v for v in layers.violations(layers.graph(tmp_path)) if v[1].count(".") >= 2]
    assert found == [
        ("clients.pepper.sim", "services.common.http", "up the layers (robot -> services)"),
        ("domain.caregiver", "clients.pepper.sim", "up the layers (domain -> robot)"),
        ("services.agent.session", "services.instructors.strategies",
         "into another service's internals (only its client and schemas)"),
    ]


def test_the_reader_finds_circles_and_imports():
    """The checks on a made-up graph, so a reader that found nothing cannot pass them."""
    edges = {"a.x": {"a.y"}, "a.y": {"a.z"}, "a.z": {"a.x"}, "a.w": {"a.x"}}
    assert layers.circles(edges) == [["a.x", "a.y", "a.z"]]
    assert layers.circles({"a.x": {"a.y"}, "a.y": set()}) == []
    real = layers.graph()
    assert "domain.records" in real["services.agent.results"]  # a top-level import
    assert "trustlab.system" in real["trustlab.experiment"]  # one inside a function
    assert "services.agent.store" in real["services.agent.app"]  # a relative one (from .store)


def test_python_m_prints_the_layer_graph():
    out = subprocess.run([sys.executable, "-m", "trustlab.layers"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
    lines = out.stdout.splitlines()
    assert lines[0].startswith("bench") and any(line.startswith("domain (domain/)") for line in lines)
    assert "0 against the layers, 0 circles" in out.stdout
