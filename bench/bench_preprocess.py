"""to_bipolar on camera images (640x480 unless --size): the previous implementation
beside the current one, in one run.

The images are what the simulated robot films: the screen service's ``/frame.png`` of
every cell (``Display.png``, decoded by the robot's ``decode_frame``) through
``clients.pepper.camera.CameraModel``, gray (its default, NAOqi's kYuv) and BGR (kBGR)
with the same seeded draws. The previous implementation is
``services/memory/preprocess.py`` at git revision ``--baseline`` (default: the last one
before the speed-up), loaded into a module of its own, so both run in one process on
the same images.

Every call gets a fresh copy of its image (as a camera hands over a new frame), and the
two implementations take turns going first. Prints the median and 90th-percentile
microseconds per call, the speed-up, the share of the 1024 bits on which the two agree,
and each one's mean distance (bits) from the cell's own vector (the frame reduced
directly, no camera): where the two differ, the closer one is the more right.

    .venv/bin/python bench/bench_preprocess.py [--seeds 10] [--rounds 3] [--baseline c0d66db] [--size 640x480]
"""

from __future__ import annotations

import argparse
import importlib.util
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from clients.pepper.camera import CameraModel
from clients.pepper.sim import decode_frame
from services.common.scene import default_scene
from services.memory import preprocess
from services.screen.display import Display

ROOT = Path(__file__).resolve().parent.parent
MODULE = "services/memory/preprocess.py"
COLORS = ("gray", "bgr")


def load_baseline(rev: str):
    """``MODULE`` as it was at git revision ``rev``, imported as a module of its own."""
    shown = subprocess.run(
        ["git", "show", f"{rev}:{MODULE}"], cwd=ROOT, capture_output=True, text=True
    )
    if shown.returncode != 0:
        sys.exit(f"cannot read {MODULE} at {rev!r}: {shown.stderr.strip()}")
    name = "preprocess_baseline"
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"{name}.py"
        path.write_text(shown.stdout)
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module  # dataclasses look their module up while the class is made
        spec.loader.exec_module(module)
    return module


def films(seeds: int, width: int, height: int) -> list[tuple[int, dict[str, np.ndarray]]]:
    """(cell, {color: camera image}) for every cell and seed."""
    scene = default_scene()
    display = Display.of(scene)
    cameras = {color: CameraModel(width=width, height=height, color=color) for color in COLORS}
    out = []
    for cell in range(scene.n_cells):
        frame = decode_frame(display.png(cell))
        for seed in range(seeds):
            out.append((cell, {color: camera.film(frame, np.random.default_rng(1000 * cell + seed))
                               for color, camera in cameras.items()}))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=10, help="films per cell")
    ap.add_argument("--rounds", type=int, default=3, help="timed passes over all films")
    ap.add_argument("--baseline", default="c0d66db", help="git revision of the previous implementation")
    ap.add_argument("--size", default="640x480", help="camera image WIDTHxHEIGHT")
    args = ap.parse_args()
    width, height = (int(v) for v in args.size.split("x"))

    impls = {f"previous ({args.baseline})": load_baseline(args.baseline).to_bipolar,
             "current": preprocess.to_bipolar}
    scene = default_scene()
    own = np.stack([preprocess.to_bipolar(img) for img in scene.images])
    shots = films(args.seeds, width, height)
    cells = [cell for cell, _ in shots]
    print(f"{len(shots)} camera images of each color ({scene.n_cells} cells x {args.seeds} seeds), "
          f"{width}x{height}, {args.rounds} rounds")

    times = {(name, color): [] for name in impls for color in COLORS}
    for r in range(args.rounds):
        for i, (_, images) in enumerate(shots):
            for color, image in images.items():
                order = list(impls.items())
                if (i + r) % 2:
                    order.reverse()
                for name, fn in order:
                    fresh = image.copy()
                    t = time.perf_counter()
                    fn(fresh)
                    times[name, color].append(time.perf_counter() - t)

    print(f"{'implementation':>22} {'input':>5} {'median us':>9} {'p90 us':>7} {'7500 steps s':>12}")
    for (name, color), samples in times.items():
        median = float(np.median(samples))
        print(f"{name:>22} {color:>5} {median * 1e6:>9.0f} {np.percentile(samples, 90) * 1e6:>7.0f} "
              f"{7500 * median:>12.2f}")
    for color in COLORS:
        old, new = (float(np.median(times[name, color])) for name in impls)
        print(f"speed-up ({color}): {old / new:.1f}x")

    for color in COLORS:
        bits = {name: np.stack([fn(images[color]) for _, images in shots]) for name, fn in impls.items()}
        old, new = bits.values()
        differ = old != new
        print(f"{color}: bit agreement {(~differ).mean():.5f} ({int(differ.sum())} of {old.size} bits "
              f"differ, in {int(differ.any(axis=1).sum())} of {len(shots)} images)")
        for name, vectors in bits.items():
            apart = (vectors != own[cells]).sum(axis=1)
            right = int((differ & (vectors == own[cells])).sum())
            print(f"{name:>22}: bits from the cell's own vector: mean {apart.mean():.2f}, max {apart.max()}; "
                  f"right on {right} of the differing bits")


if __name__ == "__main__":
    main()
