"""The perception profiles are one registry (domain/perception.py): every place that names a
profile reads it, so adding one is the one entry docs/architecture.md shows.

The made-up profile is the page's own diff, applied to a copy of the module that a fresh
interpreter loads as ``domain.perception`` before anything else: the memory (its settings,
GET /memories and its OpenAPI document), the CLI, the simulated camera of a session, and the
experiment's and the sweep's options must then all take it.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

from typer.testing import CliRunner

from domain.perception import DEFAULT_PERCEPTION, PERCEPTIONS, PerceptionName
from services.memory.app import create_app
from services.memory.settings import MemorySettings
from trustlab.cli import app as cli

ROOT = Path(__file__).resolve().parents[2]
ARCHITECTURE = ROOT / "docs/architecture.md"
REGISTRY = ROOT / "domain/perception.py"


def documented_diff() -> tuple[str, str, str]:
    """(the registry's text the page's diff changes, what it becomes, the new profile's name)."""
    text = ARCHITECTURE.read_text()
    section = text[text.index("### Adding a perception profile"):]
    block = re.search(r"```diff\n(.*?)```", section, re.S).group(1)
    before, after = [], []
    for line in block.splitlines():
        if line.startswith("+"):
            after.append(line[1:])
        elif line.startswith(" "):
            before.append(line[1:])
            after.append(line[1:])
        elif line.startswith("@@") or not line:
            continue
        else:
            raise AssertionError(f"a line of the page's diff is neither context nor added: {line!r}")
    added = re.findall(r'PerceptionProfile\(\s*"([^"]+)"', "\n".join(after))
    name = next(n for n in added if n not in PERCEPTIONS)
    return "\n".join(before) + "\n", "\n".join(after) + "\n", name


CHECK = """
import importlib.util, json, sys
spec = importlib.util.spec_from_file_location("domain.perception", sys.argv[1])
registry = importlib.util.module_from_spec(spec)
sys.modules["domain.perception"] = registry
spec.loader.exec_module(registry)
import domain
domain.perception = registry

import dataclasses
from fastapi.testclient import TestClient
from typer.testing import CliRunner

from clients.pepper.camera import CameraModel
from clients.pepper.profiles import camera_model
from services.agent.configs import session_camera
from services.agent.session import SessionConfig
from services.memory.app import create_app
from services.memory.schemas import PerceptionInfo
from services.memory.settings import MemorySettings
from trustlab.cli import app as cli
from trustlab.experiment import ExperimentOptions
from trustlab.sweep.config import build_sweep

name = sys.argv[2]
profile = registry.PERCEPTIONS[name]
out = {}
settings = MemorySettings(perception=name)
out["resolved"] = dataclasses.asdict(settings.resolved()) == dataclasses.asdict(profile.pipeline)
out["described"] = f"`{name}`" in MemorySettings.model_fields["perception"].description
with TestClient(create_app(settings)) as http:
    info = http.get("/memories").json()
    document = http.get("/openapi.json").json()["components"]["schemas"]
out["memories"] = (info["perception"], info["pipeline"]["profile"], info["pipeline"]["threshold"])
out["document"] = [document["PerceptionInfo"]["properties"]["profile"]["enum"],
                   document["MemoriesInfo"]["properties"]["perception"]["enum"]]
out["info"] = PerceptionInfo(**info["pipeline"]).profile  # as the agent's memory client reads it
camera = dataclasses.replace(CameraModel(), **profile.camera)
out["camera"] = camera_model({}, "sim", name) == camera
config = SessionConfig(instructor="reliable", iterations=1, seed=3, n_states=20, memory={"profile": name})
out["session"] = session_camera(config) == camera_model({}, "sim", name).for_run(
    __import__("domain.step", fromlist=["draw_rng"]).draw_rng(3, 0, "lighting"))
runner = CliRunner()
out["help"] = name in " ".join(runner.invoke(cli, ["up", "--help"], terminal_width=400).output.split())
refused = runner.invoke(cli, ["serve", "screen", "--perception", name])
out["serve"] = (refused.exit_code, name in refused.output)
out["experiment"] = ExperimentOptions(perception=name, transport="core").processes()  # checks the name
out["sweep"] = build_sweep({"fixed": {"perception": name, "iterations": 1, "runs": 1}}).space["perception"]
print(json.dumps(out))
"""


def test_the_documented_diff_adds_a_profile_everywhere(tmp_path):
    before, after, name = documented_diff()
    source = REGISTRY.read_text()
    assert source.count(before) == 1, "the page's diff no longer applies to domain/perception.py: redo it"
    patched = tmp_path / "perception.py"
    patched.write_text(source.replace(before, after))
    done = subprocess.run([sys.executable, "-c", CHECK, str(patched), name], capture_output=True, text=True,
                          cwd=ROOT, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    out = json.loads(done.stdout.splitlines()[-1])
    names = [*PERCEPTIONS, name]
    assert out["resolved"] and out["described"]
    assert out["memories"][:2] == [name, name]
    assert out["document"] == [names, names]
    assert out["info"] == name
    assert out["camera"] and out["session"]
    assert out["help"], "the CLI's --perception help does not list the new profile"
    assert out["serve"] == [2, True]
    assert out["experiment"] == 1 and out["sweep"] == name


def test_the_memory_and_its_document_name_the_registrys_profiles():
    assert DEFAULT_PERCEPTION in PERCEPTIONS
    assert PerceptionName.__args__ == tuple(PERCEPTIONS)
    document = create_app(MemorySettings()).openapi()["components"]["schemas"]
    assert document["PerceptionInfo"]["properties"]["profile"]["enum"] == list(PERCEPTIONS)
    for name, profile in PERCEPTIONS.items():
        assert name == profile.name
        resolved = MemorySettings(perception=name).resolved()
        assert {k: v for k, v in vars(resolved).items() if k != "energy_window"} == {
            k: v for k, v in vars(profile.pipeline).items() if k != "energy_window"}
        assert profile.pipeline.energy_window in (None, resolved.energy_window)


def test_the_cli_offers_and_checks_the_registrys_profiles():
    runner = CliRunner()
    shown = " ".join(runner.invoke(cli, ["sweep", "--help"], terminal_width=400).output.split())
    assert "|".join(PERCEPTIONS) in shown and f"else {DEFAULT_PERCEPTION}" in shown
    refused = runner.invoke(cli, ["up", "--perception", "fuzzy"])
    assert refused.exit_code == 2
    assert f"--perception must be one of {', '.join(PERCEPTIONS)}, not 'fuzzy'" in refused.output
