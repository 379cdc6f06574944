"""The simulated robots against the studies', with the defaults, each figure beside its bar.

    .venv/bin/python bench/bench_study.py [--seeds 1,2,3,4,5] [--perception study|clean]
                                          [--study PATH] [--only builtin|study|nao]

- The built-in scene and the study's own scene (read from PATH's ``Assets/``, default
  ``../shared/icdl2021``): the full protocol (5 runs x 500 steps per instructor) on the core
  over each seed; per-instructor mean final reward within 20 % of Table I, interactions
  within 10 %, per-kind energy ratios within 20 % of the recorded ones, the reliable
  instructor trusted with at least 4 of 5 seeds; on the study's scene also the per-cell rank
  correlation with the recorded per-cell means (bar: 0.8 on average).
- The cross-validated per-cell rho of the shipped Pepper profile's calibration, where its
  report holds one (``trustlab/calibration/study-profile.json``; bar 0.6).
- The Nao (``sim:nao``'s shipped camera, perception alone, the study's scene): per-cell rho
  and kind ratios against each condition of ``../shared/tcds2022/Data`` (bar: rho 0.6 on the
  runs held back from its fit, kind ratios within 25 %).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from trustlab.analysis.against_study import KINDS, rank_correlation, recorded_statistics  # noqa: E402
from trustlab.analysis.published import TABLE_I  # noqa: E402
from trustlab.calibration.simulate import INSTRUCTORS, simulate  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"


class Bars:
    """Rows of figures beside their targets, counting the bars met."""

    def __init__(self) -> None:
        self.met: list[bool] = []

    def row(self, what: str, simulated: float, target: float, bar: float) -> None:
        gap = simulated / target - 1
        self.met.append(abs(gap) <= bar)
        print(f"{what:44s} {simulated:8.2f} {target:8.2f} {gap:+7.0%}  (bar {bar:.0%}) "
              f"{'met' if abs(gap) <= bar else 'NOT met'}")

    def at_least(self, what: str, value: float, bar: float) -> None:
        self.met.append(value >= bar)
        print(f"{what:44s} {value:8.2f} {'':8s} {'':7s}  (bar >= {bar}) {'met' if value >= bar else 'NOT met'}")


def protocol(name: str, scene, seeds: list[int], recorded, bars: Bars, per_cell: bool) -> None:
    from trustlab.analysis.against_study import statistics

    print(f"\n== {name}: the full protocol on the core, seeds {','.join(map(str, seeds))} ==")
    finals = {n: [] for n in INSTRUCTORS}
    interactions = {n: [] for n in INSTRUCTORS}
    ratios, negative, trusted, rhos = [], [], [], []
    started = time.perf_counter()
    for seed in seeds:
        runs = simulate({}, {}, seed=seed, scene=scene)
        stats = statistics(runs)
        means = {n: float(np.mean([r.cumulative[-1] for r in runs[n]])) for n in INSTRUCTORS}
        for n in INSTRUCTORS:
            finals[n].append(means[n])
            interactions[n].append(sum(r.interactions for r in runs[n]))
        ratios.append(stats["kind_ratios"])
        negative.append(stats["negative_share"])
        trusted.append(max(means, key=means.get))
        rho = rank_correlation(stats["per_cell_energy"], recorded["per_cell_energy"]) if recorded else None
        rhos.append(rho)
        print(f"seed {seed}: finals " + " / ".join(f"{means[n]:.1f}" for n in INSTRUCTORS)
              + f", trusted {trusted[-1]}" + (f", per-cell rho {rho:.2f}" if per_cell and rho is not None else ""),
              flush=True)
    print(f"{len(seeds)} seeds in {time.perf_counter() - started:.0f} s; instructors " + " / ".join(INSTRUCTORS))
    print(f"{'figure':44s} {'sim':>8s} {'study':>8s} {'gap':>7s}")
    for n in INSTRUCTORS:
        bars.row(f"mean final reward, {n}", float(np.mean(finals[n])), TABLE_I[n]["avg"], 0.20)
    for n in INSTRUCTORS:
        bars.row(f"interactions (5 runs), {n}", float(np.mean(interactions[n])), TABLE_I[n]["interactions"], 0.10)
    if recorded is not None:
        for kind, target in recorded["kind_ratios"].items():
            values = [r[kind] for r in ratios if r[kind] is not None]
            bars.row(f"energy ratio, {kind} / stored", float(np.mean(values)), target, 0.20)
        for n in INSTRUCTORS:
            print(f"{'share of negative rewards, ' + n:44s} {np.mean([s[n] for s in negative]):8.2f} "
                  f"{recorded['negative_share'][n]:8.2f}")
        if per_cell:
            bars.at_least("per-cell rho (mean over seeds)", float(np.mean([r for r in rhos if r is not None])), 0.8)
    reliable = sum(t == "reliable" for t in trusted)
    bars.at_least(f"reliable trusted (of {len(seeds)} seeds)", reliable, round(4 * len(seeds) / 5))


def cross_validated(bars: Bars) -> None:
    profile = json.loads((ROOT / "trustlab" / "calibration" / "study-profile.json").read_text())
    cv = profile.get("calibration", {}).get("cross_validation")
    print("\n== the shipped Pepper profile's calibration, out of sample ==")
    if not cv or cv.get("pooled_rho") is None:
        print("its report holds no cross-validation (a calibration on the study's scene writes one)")
        return
    bars.at_least("cross-validated per-cell rho (pooled)", float(cv["pooled_rho"]), 0.6)


def nao(scene, bars: Bars) -> None:
    from trustlab.calibration.robot import judge, recorded_nao_cells

    data = SHARED / "tcds2022" / "Data"
    print("\n== the Nao (sim:nao's shipped camera), perception alone, the study's scene ==")
    if not data.is_dir():
        print(f"{data}: absent; skipped")
        return
    judged = judge(scene, {}, recorded_nao_cells(data), robot="sim:nao", seed=0)
    simulated = judged["simulated"]["kind_ratios"]
    print(f"{'':24s} {'rho':>6s} " + " ".join(f"{k:>12s}" for k in KINDS))
    print(f"{'simulated':24s} {'':>6s} " + " ".join(f"{simulated[k]:12.2f}" for k in KINDS))
    for name, row in judged["conditions"].items():
        tag = "" if row["held_back"] else " (fitted)"
        print(f"{name + tag:24s} {row['rho']:6.2f} " + " ".join(f"{row['kind_ratios'][k]:12.2f}" for k in KINDS))
    pooled = judged["conditions"]["held back, pooled"]
    bars.at_least("Nao per-cell rho, held-back runs pooled", pooled["rho"], 0.6)
    for kind in KINDS:
        bars.row(f"Nao energy ratio, {kind} (held back)", simulated[kind], pooled["kind_ratios"][kind], 0.25)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="1,2,3,4,5")
    parser.add_argument("--perception", default=None, help="the memory's profile (default: its default)")
    parser.add_argument("--study", type=Path, default=SHARED / "icdl2021", help="the study's repository or folder")
    parser.add_argument("--only", choices=("builtin", "study", "nao"), action="append",
                        help="run only these parts (repeatable; default: all)")
    args = parser.parse_args()
    if args.perception:
        os.environ["TRUSTLAB_MEMORY_PERCEPTION"] = args.perception
    parts = set(args.only or ("builtin", "study", "nao"))
    seeds = [int(s) for s in args.seeds.split(",")]
    recorded = recorded_statistics()
    bars = Bars()
    if "builtin" in parts:
        protocol("the built-in scene", None, seeds, recorded, bars, per_cell=False)
    scene = None
    if parts & {"study", "nao"}:
        from trustlab.study_scene import study_scene

        try:
            scene = study_scene(args.study)
        except Exception as exc:  # the study's images are data the user names; say so and go on
            print(f"\nthe study's scene: {exc}; skipped")
    if scene is not None and "study" in parts:
        protocol("the study's scene", scene, seeds, recorded, bars, per_cell=True)
        cross_validated(bars)
    if scene is not None and "nao" in parts:
        nao(scene, bars)
    print(f"\nbars met: {sum(bars.met)} of {len(bars.met)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
