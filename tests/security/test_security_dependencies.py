"""Every dependency in pyproject.toml, optional ones included, has an upper version bound."""

from __future__ import annotations

from pathlib import Path

import tomllib
from packaging.requirements import Requirement

PYPROJECT = Path(__file__).resolve().parents[2] / "pyproject.toml"


def test_every_dependency_is_bounded_above():
    project = tomllib.loads(PYPROJECT.read_text())["project"]
    requirements = [*project["dependencies"], *(r for extra in project["optional-dependencies"].values()
                                                for r in extra)]
    assert len(requirements) > 10
    unbounded = [r for r in map(Requirement, requirements)
                 if not any(s.operator in ("<", "<=", "==", "~=") for s in r.specifier)]
    assert unbounded == []
    python = Requirement(f"python{project['requires-python']}").specifier
    assert python.contains("3.11") and any(s.operator == "<" for s in python)
