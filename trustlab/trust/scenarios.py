"""The scenarios of the trust comparison: named TOML files (``trustlab/trust/scenarios/``).

A scenario names its instructors (each an instructor of the instructor service, with a label
and params), the best instructor from the start (``best``) and, where it changes once, when and
to whom (``switch = {at, best}``). A parameter or ``at`` written ``"N%"`` is N % of the run's
steps, rounded: ``after = "50%"`` is step 250 of a 500-step run.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import tomllib

from domain.errors import Invalid
from domain.trust.panel import panel_entries
from services.instructors.strategies import STRATEGIES
from trustlab.trust import DEFAULT_SCENARIOS  # noqa: F401 (the scenarios' names, here too)

SCENARIO_DIR = Path(__file__).resolve().parent / "scenarios"


class ScenarioError(Invalid):
    """A scenario file that cannot be read or does not say what a scenario must."""


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str
    instructors: tuple[dict[str, Any], ...]  #: {"name", "label", "params"}, params as written ("50%" kept)
    best: str
    switch: dict[str, Any] | None  #: {"at", "best"} as written
    path: Path

    @property
    def labels(self) -> list[str]:
        return [e["label"] for e in self.instructors]

    def entries(self, iterations: int) -> list[dict[str, Any]]:
        """The instructors with their params resolved for a run of ``iterations`` steps."""
        return [e | {"params": {k: resolve(v, iterations) for k, v in e["params"].items()}} for e in self.instructors]

    def switch_at(self, iterations: int) -> int | None:
        return None if self.switch is None else int(resolve(self.switch["at"], iterations))

    def schedule(self, iterations: int) -> list[tuple[int, int]]:
        """(first step, index of the best instructor) pairs."""
        out = [(0, self.labels.index(self.best))]
        if self.switch is not None:
            out.append((self.switch_at(iterations), self.labels.index(self.switch["best"])))
        return out

    def best_at(self, step: int, iterations: int) -> int:
        return next(i for at, i in reversed(self.schedule(iterations)) if step >= at)


def resolve(value: Any, iterations: int) -> Any:
    """``"N%"`` -> round(N / 100 * iterations); anything else as it is."""
    if isinstance(value, str) and value.endswith("%"):
        try:
            return round(float(value[:-1]) / 100 * iterations)
        except ValueError:
            raise ScenarioError(f"{value!r} is not a share of the run (write e.g. \"50%\")") from None
    return value


def scenario_names() -> list[str]:
    return sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A scenario by name (one of :func:`scenario_names`) or from a TOML file."""
    path = Path(name_or_path)
    if path.suffix != ".toml":
        path = SCENARIO_DIR / f"{name_or_path}.toml"
        if not path.is_file():
            raise ScenarioError(f"unknown scenario {str(name_or_path)!r}; the scenarios are "
                                f"{', '.join(scenario_names())} (or give a .toml file)")
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ScenarioError(f"{path}: {exc}") from None
    where = f"scenario {path}"
    if not isinstance(raw.get("instructors"), list):
        raise ScenarioError(f"{where}: give its instructors as [[instructors]] tables (name, label, params)")
    entries = panel_entries(raw["instructors"])
    for e in entries:
        if e["name"] not in STRATEGIES:
            raise ScenarioError(f"{where}: unknown instructor {e['name']!r}; the instructors are "
                                f"{', '.join(STRATEGIES)}")
        probe = {k: resolve(v, 500) for k, v in e["params"].items()}
        STRATEGIES[e["name"]].bind({k: str(v) for k, v in probe.items()})  # Invalid naming a bad parameter
    labels = [e["label"] for e in entries]
    switch = raw.get("switch")
    for best in (raw.get("best"), (switch or {}).get("best")):
        if best is not None and best not in labels:
            raise ScenarioError(f"{where}: best instructor {best!r} is none of {', '.join(labels)}")
    if raw.get("best") is None:
        raise ScenarioError(f"{where}: say which instructor is best (best = \"label\")")
    if switch is not None and ("at" not in switch or "best" not in switch):
        raise ScenarioError(f"{where}: switch needs at (a step, or \"N%\") and best")
    return Scenario(str(raw.get("name", path.stem)), str(raw.get("description", "")), tuple(entries),
                    raw["best"], switch, path)
