"""Reading the compose files as docker compose does (merge keys, ``${VAR:-default}``)."""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]
BRIDGE, HOST = ROOT / "docker-compose.yml", ROOT / "docker-compose.host.yml"
FILES = {"bridge": BRIDGE, "host": HOST}

_VAR = re.compile(r"\$(?:\{(?P<name>[A-Za-z_][A-Za-z0-9_]*)(?P<op>:-)?(?P<default>[^}]*)\}|(?P<other>.))")


def variables(path: Path) -> set[str]:
    """The names of the variables a compose file interpolates."""
    return {m["name"] for m in _VAR.finditer(path.read_text()) if m["name"]}


def interpolate(value, environ: Mapping[str, str]):
    """``${VAR}`` and ``${VAR:-default}`` in every string of ``value`` (other forms are refused)."""
    if isinstance(value, dict):
        return {k: interpolate(v, environ) for k, v in value.items()}
    if isinstance(value, list):
        return [interpolate(v, environ) for v in value]
    if not isinstance(value, str):
        return value

    def one(m: re.Match) -> str:
        if m["name"] is None:
            raise ValueError(f"unsupported interpolation ${m['other']} in {value!r}")
        if m["op"] is None and m["default"]:
            raise ValueError(f"unsupported interpolation in {value!r}")
        got = environ.get(m["name"])
        return got if got else (m["default"] or "")

    return _VAR.sub(one, value)


def load(path: Path, environ: Mapping[str, str] | None = None) -> dict:
    """The file as compose sees it with ``environ`` (empty: every default)."""
    return interpolate(yaml.safe_load(path.read_text()), environ or {})
