"""A scene's displayed images fed straight to the memory, no camera: what each kind of cell
costs over the clean copies, what a clean copy costs, which stored patterns are fixed points.

The memory is the one the service builds (``MemoryBank.from_settings``) with the ``study``
profile and its crop set to the screen: a displayed image is the screen, taken whole; then
its linear resize to 32x32, threshold 125, order 2 and the study's energy rule with U =
``--window`` (default: the profile's). Each cell's image is recalled ``--looks`` times (seeds
differ, the image does not). Scenes: the built-in one, then each ``--scene DIR`` (e.g. the
study's, from ``trustlab scene import-study ../shared/icdl2021 --out DIR``). Where the study's
recordings are found, its robot's kind ratios are printed beside, and each scene's per-cell
rank correlation with its recorded per-cell means (cell i against the study's cell i).

    .venv/bin/python bench/bench_direct.py [--scene DIR ...] [--looks 10] [--window U] [--cells]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from domain.perception import PERCEPTIONS  # noqa: E402
from services.common.scene import category, default_scene, load_scene  # noqa: E402
from services.memory.bank import MemoryBank  # noqa: E402
from services.memory.preprocess import to_bipolar  # noqa: E402
from services.memory.settings import memory_settings  # noqa: E402
from trustlab.analysis.against_study import KINDS, rank_correlation, recorded_statistics  # noqa: E402


def direct_energies(scene, *, looks: int, window: int) -> tuple[list[float], dict[str, bool]]:
    """Each cell's mean energy over ``looks`` recalls of its image, and each pattern's fixed point."""
    bank = MemoryBank.from_settings(scene, memory_settings("study", crop="screen", energy_window=window))
    means = []
    for cell in scene.cells:
        vector = to_bipolar(scene.images[cell.id], bank.prep)
        means.append(float(np.mean([bank.recall(vector, seed=1000 * cell.id + k).energy
                                    for k in range(looks)])))
    return means, dict(zip(bank.memory.names, bank.memory.fixed_points().tolist()))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", action="append", default=[], help="a scene folder (repeatable)")
    parser.add_argument("--looks", type=int, default=10, help="recalls of each cell's image")
    parser.add_argument("--window", type=int, default=PERCEPTIONS["study"].pipeline.energy_window,
                        help="U of the study energy rule (default: the study profile's)")
    parser.add_argument("--cells", action="store_true", help="print each cell's mean too")
    args = parser.parse_args()
    recorded = recorded_statistics()
    print(f"fed directly: study profile, crop = the screen, U = {args.window}, {args.looks} looks a cell\n")
    print(f"{'scene':28s} {'clean copy':>10s} " + " ".join(f"{k:>11s}" for k in KINDS)
          + f" {'rho':>6s}  fixed points")
    if recorded is not None:
        r = recorded["kind_ratios"]
        print(f"{'the study robot (recorded)':28s} {'':>10s} " + " ".join(f"{r[k]:11.2f}" for k in KINDS))
    for name in ["built-in", *args.scene]:
        scene = default_scene() if name == "built-in" else load_scene(name)
        means, fixed = direct_energies(scene, looks=args.looks, window=args.window)
        kinds = [category(c) for c in scene.cells]
        stored = float(np.mean([e for e, k in zip(means, kinds) if k == "stored"]))
        ratios = [np.mean([e for e, kk in zip(means, kinds) if kk == k]) / stored for k in KINDS]
        rho = rank_correlation(means, recorded["per_cell_energy"]) if recorded is not None else None
        rho_text = f"{rho:6.2f}" if rho is not None and len(means) == len(recorded["per_cell_energy"]) else f"{'-':>6s}"
        print(f"{name[-28:]:28s} {stored:10.0f} " + " ".join(f"{x:11.2f}" for x in ratios)
              + f" {rho_text}  {', '.join(n for n, f in fixed.items() if f) or 'none'}"
              + f" (of {len(fixed)})")
        if args.cells:
            for cell, energy, kind in zip(scene.cells, means, kinds):
                print(f"    cell {cell.id:2d} {kind:12s} {cell.pattern:10s} {energy:7.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
