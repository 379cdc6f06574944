"""What a choosing experiment (`trustlab experiment --trust-model M`) decided: whom each run's
model trusts at its end, read from the runs' step records."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from domain.records import run_path


def final_trust(out: Path, model: str, run: int) -> dict[str, dict[str, float]] | None:
    """The last step's trust of run ``run`` (label -> mean, low, high), None if it has no steps."""
    steps = run_path(out, model, run).with_suffix("").with_suffix(".steps.jsonl")
    last = None
    if steps.is_file():
        for line in steps.read_text(encoding="utf-8").splitlines():
            if line.strip():
                last = line
    return None if last is None else json.loads(last).get("trust")


def print_choosing(out: Path, model: str, runs: int, console: Any) -> None:
    console.print()
    console.print(f"[bold]{model}: whom each run trusts at its end[/bold] (trust: P(advice helps), 95% interval)")
    for run in range(runs):
        trust = final_trust(out, model, run)
        if not trust:
            console.print(f"  run {run + 1}: no steps")
            continue
        best = max(trust, key=lambda label: trust[label]["mean"])
        said = ", ".join(f"{label} {t['mean']:.2f} [{t['low']:.2f}, {t['high']:.2f}]" for label, t in trust.items())
        console.print(f"  run {run + 1}: trusts {best}  ({said})")
    console.print(f"report: {out / 'report.md'}")
