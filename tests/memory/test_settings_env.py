"""Every variable of the README's configuration reference, set as a string in a real
environment (a fresh interpreter's os.environ), is accepted by its settings class and
lands in its field; and the memory settings' perception profiles."""

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from domain.perception import Pipeline
from services.memory.hopfield import DEFAULT_WINDOW
from services.memory.settings import DEFAULT_PERCEPTION, PERCEPTIONS, MemorySettings

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests/deploy"))
import config_reference as reference  # noqa: E402  (the README's reference, beside the deploy tests)

READ_ALL = """
import json
from config_reference import SETTINGS
print(json.dumps({name: cls().model_dump(mode="json") for name, cls in SETTINGS.items()}))
"""


def environment_value(setting) -> str:
    return reference.EXAMPLES.get(setting.variable, setting.default)


def expected(text: str):
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def test_every_documented_variable_is_accepted_from_a_real_environment():
    settings = reference.settings()
    missing = [s.variable for s in settings if s.default == "unset" or s.default.startswith("(")]
    missing = [v for v in missing if v not in reference.EXAMPLES]
    assert not missing, f"add a value a shell would set for {missing} to EXAMPLES in config_reference.py"
    env = {k: v for k, v in os.environ.items() if not k.startswith("TRUSTLAB_")}
    env |= {s.variable: environment_value(s) for s in settings}
    env |= {name: reference.EXAMPLES.get(name, default) for name, (default, _) in reference.SHARED.items()}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "tests/deploy"), str(ROOT)])
    done = subprocess.run([sys.executable, "-c", READ_ALL], env=env, capture_output=True, text=True,
                          cwd=ROOT, timeout=120)
    assert done.returncode == 0, done.stderr[-3000:]
    values = json.loads(done.stdout.splitlines()[-1])
    for s in settings:
        assert values[s.service][s.field] == expected(environment_value(s)), s.variable
    assert values["memory"]["order"] == 2  # the variable the README documents, refused before


@pytest.mark.parametrize("value", ["2", "3"])
def test_order_from_the_environment(monkeypatch, value):
    monkeypatch.setenv("TRUSTLAB_MEMORY_ORDER", value)
    assert MemorySettings().resolved().order == int(value)


def test_profiles_set_every_part_and_parts_override_them(monkeypatch):
    for var in list(os.environ):
        if var.startswith("TRUSTLAB_MEMORY_"):
            monkeypatch.delenv(var)
    assert MemorySettings().perception == DEFAULT_PERCEPTION == "study"
    monkeypatch.setenv("TRUSTLAB_MEMORY_PERCEPTION", "clean")
    clean = MemorySettings().resolved()
    assert clean == Pipeline(crop="screen", resize="area", threshold="otsu", order=3, energy="flips",
                             energy_window=DEFAULT_WINDOW)  # a profile that sets no U runs the memory's
    monkeypatch.setenv("TRUSTLAB_MEMORY_PERCEPTION", "study")
    study = MemorySettings().resolved()
    assert study == Pipeline(crop="fixed", resize="linear", threshold=125, order=2, energy="study",
                             energy_window=6858) == PERCEPTIONS["study"].pipeline
    monkeypatch.setenv("TRUSTLAB_MEMORY_ENERGY_WINDOW", "1500")
    assert MemorySettings().resolved().energy_window == 1500
    monkeypatch.delenv("TRUSTLAB_MEMORY_ENERGY_WINDOW")
    for var, value, part, parsed in [("ORDER", "3", "order", 3), ("THRESHOLD", "otsu", "threshold", "otsu"),
                                     ("CROP", "screen", "crop", "screen"), ("RESIZE", "area", "resize", "area"),
                                     ("ENERGY", "flips", "energy", "flips")]:
        monkeypatch.setenv(f"TRUSTLAB_MEMORY_{var}", value)
        assert getattr(MemorySettings().resolved(), part) == parsed
    # every part of clean's over study's: clean's pipeline, with study's U
    assert MemorySettings().resolved() == dataclasses.replace(clean, energy_window=study.energy_window)
    assert MemorySettings().perception == "study"


@pytest.mark.parametrize("var,value", [("PERCEPTION", "noisy"), ("ORDER", "4"), ("THRESHOLD", "256"),
                                       ("CROP", "middle"), ("ENERGY", "hops"), ("ENERGY_WINDOW", "0")])
def test_bad_values_are_refused_naming_the_setting(monkeypatch, var, value):
    from pydantic import ValidationError

    monkeypatch.setenv(f"TRUSTLAB_MEMORY_{var}", value)
    with pytest.raises(ValidationError, match=var.lower()):
        MemorySettings()
