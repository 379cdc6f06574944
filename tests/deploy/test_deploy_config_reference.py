"""The README's configuration reference is the settings classes' own, and each variable sets its field."""

import os

import pytest
import typer.main
from config_reference import README, SETTINGS, SHARED, readme_section, render, settings, variable
from pydantic import ValidationError
from pydantic_settings import SettingsError

from services.common.serve import URL_ENV
from trustlab.cli import app

JUNK = "zz-not-a-value"


@pytest.fixture(autouse=True)
def _clean_env(monkeypatch):
    for var in list(os.environ):
        if var.startswith("TRUSTLAB_"):
            monkeypatch.delenv(var)


def test_readme_holds_the_generated_reference():
    section = readme_section(README.read_text(encoding="utf-8"))
    assert section is not None, "README.md lost its configuration reference markers"
    assert section == render(), "README is stale: run .venv/bin/python tests/deploy/config_reference.py --write"


def test_every_field_of_every_settings_class_is_listed():
    listed = {(s.service, s.field) for s in settings()}
    assert listed == {(svc, name) for svc, cls in SETTINGS.items() for name in cls.model_fields}
    text = render()
    for s in settings():
        assert f"`{s.variable}`" in text


@pytest.mark.parametrize("setting", settings(), ids=lambda s: s.variable)
def test_each_variable_reaches_its_field(monkeypatch, setting):
    """Set to junk, the variable either lands in the field or is refused naming it."""
    cls = SETTINGS[setting.service]
    monkeypatch.setenv(setting.variable, JUNK)
    try:
        value = getattr(cls(), setting.field)
    except ValidationError as exc:
        locs = {str(e["loc"][0]).upper() for e in exc.errors()}
        assert locs & {setting.field.upper(), setting.variable}, exc
    except SettingsError as exc:
        assert f'"{setting.field}"' in str(exc)
    else:
        assert str(value) == JUNK


def test_service_urls_are_the_shared_ones():
    for var in URL_ENV.values():
        assert var in SHARED
    agent = SETTINGS["agent"]
    assert variable(agent, "memory_url") == URL_ENV["memory"]


def test_up_reads_its_host_from_the_documented_variable():
    up = typer.main.get_command(app).commands["up"]
    host = next(p for p in up.params if p.name == "host")
    assert host.envvar == "TRUSTLAB_HOST" and "TRUSTLAB_HOST" in SHARED
