"""Wall time of `trustlab trust compare` with its defaults (5 models, 4 scenarios, 10 runs x 500
steps, the oracle's runs, the offline track), from a fresh folder, and its live steps per second.

The issue's target is under 5 minutes on a 2-core machine. Prints the wall time, the live runs'
time and rate, and the load average when it started (another job on the machine slows it).

    .venv/bin/python bench/bench_trust.py [--runs 10] [--iterations 500] [--workers 2] [--address A]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

from rich.console import Console

from trustlab.trust.compare import CompareOptions, run_compare

TARGET_S = 300.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--iterations", type=int, default=500)
    parser.add_argument("--workers", type=int, default=None, help="local worker processes (default: the cores)")
    parser.add_argument("--address", default=None, help="an existing Ray cluster instead of local processes")
    args = parser.parse_args()
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="trustlab-bench-trust-") as tmp:
        opts = CompareOptions(runs=args.runs, iterations=args.iterations, out=Path(tmp), workers=args.workers,
                              address=args.address)
        started = time.perf_counter()
        run_compare(opts, Console(quiet=True))
        wall = time.perf_counter() - started
        timing = json.loads((Path(tmp) / "metrics.json").read_text())["timing"]
    steps = timing["live_steps"]
    print(f"trust compare: {len(opts.models)} models x {len(opts.scenarios)} scenarios x {args.runs} runs x "
          f"{args.iterations} steps (+ the oracle's runs: {steps:,} live steps), "
          f"{'Ray at ' + args.address if args.address else str(timing['workers']) + ' worker processes'}; "
          f"load average {load:.1f} at the start on {os.cpu_count()} cores")
    print(f"wall {wall:.1f} s (target < {TARGET_S:.0f} s: {'met' if wall < TARGET_S else 'NOT met'}); live runs "
          f"{timing['live_seconds']:.1f} s, {steps / timing['live_seconds']:,.0f} steps/s; the rest (offline track, "
          f"metrics, figures) {wall - timing['live_seconds']:.1f} s")


if __name__ == "__main__":
    main()
