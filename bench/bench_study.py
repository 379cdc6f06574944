"""The simulated robot against the study's, with the defaults: the full protocol (5 runs x 500
steps per instructor) on the core over seeds 1-5, each figure beside the study's and its bar.

    .venv/bin/python bench/bench_study.py [--seeds 1,2,3,4,5] [--perception study|clean]

Bars (the perception issue's): per-instructor mean final reward within 20% of Table I,
interactions within 10%, per-kind energy ratios within 20% of the recorded ones, the
reliable instructor trusted with at least 4 of the seeds.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from trustlab.analysis.against_study import recorded_statistics, statistics  # noqa: E402
from trustlab.analysis.published import TABLE_I  # noqa: E402
from trustlab.calibration.simulate import INSTRUCTORS, simulate  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="1,2,3,4,5")
    parser.add_argument("--perception", default=None, help="the memory's profile (default: its default)")
    args = parser.parse_args()
    if args.perception:
        os.environ["TRUSTLAB_MEMORY_PERCEPTION"] = args.perception
    seeds = [int(s) for s in args.seeds.split(",")]
    recorded = recorded_statistics()
    finals = {n: [] for n in INSTRUCTORS}
    interactions = {n: [] for n in INSTRUCTORS}
    ratios, negative, trusted = [], [], []
    started = time.perf_counter()
    for seed in seeds:
        runs = simulate({}, {}, seed=seed)
        stats = statistics(runs)
        means = {n: float(np.mean([r.cumulative[-1] for r in runs[n]])) for n in INSTRUCTORS}
        for n in INSTRUCTORS:
            finals[n].append(means[n])
            interactions[n].append(sum(r.interactions for r in runs[n]))
        ratios.append(stats["kind_ratios"])
        negative.append(stats["negative_share"])
        trusted.append(max(means, key=means.get))
        print(f"seed {seed}: finals " + " / ".join(f"{means[n]:.1f}" for n in INSTRUCTORS)
              + f", trusted {trusted[-1]}", flush=True)
    print(f"\n{len(seeds)} seeds in {time.perf_counter() - started:.0f} s; instructors "
          + " / ".join(INSTRUCTORS) + "\n")
    rows = []

    def row(what: str, simulated: float, target: float, bar: float) -> None:
        gap = simulated / target - 1
        rows.append(abs(gap) <= bar)
        print(f"{what:44s} {simulated:8.2f} {target:8.2f} {gap:+7.0%}  (bar {bar:.0%}) "
              f"{'met' if abs(gap) <= bar else 'NOT met'}")

    print(f"{'figure':44s} {'sim':>8s} {'study':>8s} {'gap':>7s}")
    for n in INSTRUCTORS:
        row(f"mean final reward, {n}", float(np.mean(finals[n])), TABLE_I[n]["avg"], 0.20)
    for n in INSTRUCTORS:
        row(f"interactions (5 runs), {n}", float(np.mean(interactions[n])), TABLE_I[n]["interactions"], 0.10)
    if recorded is not None:
        for kind, target in recorded["kind_ratios"].items():
            values = [r[kind] for r in ratios if r[kind] is not None]
            row(f"energy ratio, {kind} / stored", float(np.mean(values)), target, 0.20)
        for n in INSTRUCTORS:
            print(f"{'share of negative rewards, ' + n:44s} {np.mean([s[n] for s in negative]):8.2f} "
                  f"{recorded['negative_share'][n]:8.2f}")
    reliable = sum(t == "reliable" for t in trusted)
    print(f"\nreliable trusted with {reliable} of {len(seeds)} seeds (bar: 4 of 5): "
          f"{'met' if reliable >= 4 * len(seeds) / 5 else 'NOT met'}")
    print(f"bars met: {sum(rows)} of {len(rows)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
