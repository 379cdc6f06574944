"""Parameter sweeps on Ray Tune: many experiments from one sweep file, one table and one plot.

``trustlab sweep CONFIG [--address A] [--out DIR]``: :func:`main`. The sweep file
(TOML or YAML, see :mod:`trustlab.sweep.config` and docs/sweeps.md) names a grid, a
random search or an optuna search over the learner's parameters, the instructors and their
parameters, the simulated camera, seeds and the protocol's size; Tune draws the points and
runs each trial, one experiment of the study's protocol on the in-process system, as a
trainable. Ray is imported when a sweep file is read (the ``sweep`` extra).
"""

from __future__ import annotations

from pathlib import Path

from rich.console import Console

from .config import Sweep, SweepConfigError, Trial, build_sweep, load_sweep, resolve, trial_id
from .runner import SweepError, SweepResult, run_sweep
from .trial import run_trial, trust_margin

__all__ = [
    "Sweep", "SweepConfigError", "SweepError", "SweepResult", "Trial", "build_sweep", "load_sweep", "main",
    "resolve", "run_sweep", "run_trial", "trial_id", "trust_margin",
]


def default_out(config: Path) -> Path:
    """Where a sweep writes unless told: stable, so rerunning the command resumes it."""
    return Path("results") / f"sweep-{config.stem}"


def main(config: Path, address: str | None = None, out: Path | None = None, *, parallel: int | None = None,
         cpus: int | None = None, console: Console | None = None, perception: str | None = None) -> int:
    """Run the sweep in ``config``; the exit code: 0 done, 1 some trials failed, 2 a bad
    sweep file or no Ray, 130 interrupted (finished trials kept: rerun to go on)."""
    console = console or Console()
    out = out or default_out(config)
    try:
        sweep = load_sweep(config, perception=perception)
        result = run_sweep(sweep, out, address=address, parallel=parallel, cpus=cpus, console=console)
    except (SweepConfigError, SweepError) as exc:
        console.print(f"[red]error: {exc}[/red]")
        return 2
    except KeyboardInterrupt:
        result = None
    if result is None or result.interrupted:
        console.print(f"[yellow]interrupted: the finished trials are kept in {out / 'tune'}; run the same "
                      "command again to run only the others[/yellow]")
        return 130
    console.print(f"{result.ran} trial(s) run, {len(result.rows)} in the table, {len(result.failed)} failed, "
                  f"in {result.seconds:.1f} s")
    for path in [*result.tables, *([result.plot] if result.plot else [])]:
        console.print(f"  {path}")
    if result.failed:
        console.print("[red]failed trials run again when the command is rerun[/red]")
        return 1
    return 0
