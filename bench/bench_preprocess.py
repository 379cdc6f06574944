"""to_bipolar on camera images (640x480 unless --size): the previous implementation beside the current one.

The images are what the simulated robot films: the screen service's ``/frame.png`` of
every cell (``Display.png``, decoded by the robot's ``decode_frame``) through
``clients.pepper.camera.CameraModel`` with seeded draws, each timed as gray (H, W) and
as BGR (H, W, 3) (whichever the camera hands out, the other one converted from it).
The previous implementation is ``services/memory/preprocess.py`` at git revision
``--baseline`` (default: the last one before the speed-up), loaded into a temporary
module, so both run in one process on the same images.

Every call gets a fresh copy of its image (as a camera hands over a new frame), and the
two implementations take turns going first. Prints the median and 90th-percentile
microseconds per call, the speed-up, the share of the 1024 bits on which the two agree,
and each one's mean distance (bits) from the cell's own vector (the frame reduced
directly, no camera).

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

import cv2
import numpy as np

from clients.pepper.camera import CameraModel
from clients.pepper.sim import decode_frame
from services.common.scene import default_scene
from services.memory import preprocess
from services.screen.display import Display

ROOT = Path(__file__).resolve().parent.parent
MODULE = "services/memory/preprocess.py"


def load_baseline(rev: str):
    """``MODULE`` as it was at git revision ``rev``, imported as a module of its own."""
    shown = subprocess.run(
        ["git", "show", f"{rev}:{MODULE}"], cwd=ROOT, capture_output=True, text=True
    )
    if shown.returncode != 0:
        sys.exit(f"cannot read {MODULE} at {rev!r}: {shown.stderr.strip()}")
    name = "preprocess_baseline"
    with tempfile.NamedTemporaryFile("w", suffix=".py", delete=False) as f:
        f.write(shown.stdout)
    spec = importlib.util.spec_from_file_location(name, f.name)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up while the class is made
    spec.loader.exec_module(module)
    Path(f.name).unlink()
    return module


def films(seeds: int, width: int, height: int) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """(cell, gray, bgr) for every cell and seed."""
    scene = default_scene()
    display = Display.of(scene)
    camera = CameraModel(width=width, height=height)
    out = []
    for cell in range(scene.n_cells):
        frame = decode_frame(display.png(cell))
        for seed in range(seeds):
            image = camera.film(frame, np.random.default_rng(1000 * cell + seed))
            if image.ndim == 2:
                out.append((cell, image, cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)))
            else:
                out.append((cell, cv2.cvtColor(image, cv2.COLOR_BGR2GRAY), image))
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
    own = [preprocess.to_bipolar(img) for img in scene.images]
    shots = films(args.seeds, width, height)
    print(f"{len(shots)} camera images ({scene.n_cells} cells x {args.seeds} seeds), "
          f"{shots[0][1].shape[1]}x{shots[0][1].shape[0]}, {args.rounds} rounds")

    times = {(name, color): [] for name in impls for color in ("gray", "bgr")}
    for r in range(args.rounds):
        for i, (_, gray, bgr) in enumerate(shots):
            for color, image in (("gray", gray), ("bgr", bgr)):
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
    for color in ("gray", "bgr"):
        old, new = (float(np.median(times[name, color])) for name in impls)
        print(f"speed-up ({color}): {old / new:.1f}x")

    bits = {name: np.stack([fn(g) for _, g, _ in shots]) for name, fn in impls.items()}
    old, new = bits.values()
    print(f"bit agreement: {(old == new).mean():.5f} ({int((old != new).sum())} of {old.size} bits differ, "
          f"in {int((old != new).any(axis=1).sum())} of {len(shots)} images)")
    cells = [cell for cell, _, _ in shots]
    for name, vectors in bits.items():
        apart = [int((v != own[c]).sum()) for c, v in zip(cells, vectors)]
        print(f"{name:>22}: bits from the cell's own vector: mean {np.mean(apart):.2f}, max {max(apart)}")
    same = all(np.array_equal(preprocess.to_bipolar(b), preprocess.to_bipolar(g)) for _, g, b in shots[:20])
    print(f"current: gray and BGR inputs give the same bits: {same}")


if __name__ == "__main__":
    main()
