"""Wall time of a sweep on Ray Tune (a local Ray instance), from a fresh folder (nothing to resume).

Prints the number of trials, the wall time (Ray's start included), the mean time of one
trial inside its worker, and trials per minute.

    .venv/bin/python bench/bench_sweep.py [--config bench/sweep_grid.toml] [--cpus 2]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from rich.console import Console

from trustlab.sweep import load_sweep, run_sweep


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", type=Path, default=Path(__file__).with_name("sweep_grid.toml"))
    parser.add_argument("--cpus", type=int, default=None, help="CPUs of the local Ray instance (default: all)")
    args = parser.parse_args()
    sweep = load_sweep(args.config)
    with tempfile.TemporaryDirectory(prefix="trustlab-bench-sweep-") as tmp:
        started = time.perf_counter()
        result = run_sweep(sweep, Path(tmp), cpus=args.cpus, console=Console(quiet=True))
        wall = time.perf_counter() - started
    per_trial = [row["elapsed_s"] for row in result.rows]
    p = sweep.trials[0].params
    print(f"{len(sweep.trials)} trials of {p['runs']} runs x {len(p['instructors'])} instructors x "
          f"{p['iterations']} steps, {len(result.failed)} failed")
    print(f"wall {wall:.1f} s (Ray start included); one trial {statistics.mean(per_trial):.2f} s on average "
          f"in its worker; {60 * len(per_trial) / wall:.1f} trials per minute")


if __name__ == "__main__":
    main()
