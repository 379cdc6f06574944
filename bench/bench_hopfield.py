"""Recalls per second of the numba kernel beside the plain-numpy reference, in one run.

N = 1024 (32x32), P = 5: the built-in scene's own stored patterns, both orders,
inputs with 0/10/20/40% of their bits flipped and an occluded input (the scene's
most occluded cell). Prints microseconds per recall and the speed-up.

    .venv/bin/python bench/bench_hopfield.py [--repeat 2000]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from services.common.scene import default_scene
from services.memory.hopfield import HopfieldMemory, recall
from services.memory.preprocess import pattern_vectors, to_bipolar
from services.memory.reference import recall_reference


def inputs(scene, vectors, rng):
    out = []
    for rate in (0.0, 0.1, 0.2, 0.4):
        s = vectors[0].copy()
        s[rng.random(s.shape[0]) < rate] *= -1
        out.append((f"{int(rate * 100)}% noise", s))
    occluded = [c for c in scene.cells if c.kind == "occluded"]
    if occluded:
        worst = max(occluded, key=lambda c: (c.params["box"][2] - c.params["box"][0]) *
                    (c.params["box"][3] - c.params["box"][1]))
        out.append((f"occluded cell {worst.id}", to_bipolar(scene.images[worst.id])))
    return out


def timed(fn, repeat):
    fn(0)
    t = time.perf_counter()
    for k in range(repeat):
        fn(k)
    return (time.perf_counter() - t) / repeat


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=2000)
    ap.add_argument("--ref-repeat", type=int, default=5)
    args = ap.parse_args()
    scene = default_scene()
    names, vectors = pattern_vectors(scene)
    rng = np.random.default_rng(0)
    print(f"N = {vectors.shape[1]}, P = {vectors.shape[0]} ({', '.join(names)})")
    print(f"{'order':>5} {'input':>18} {'energy':>6} {'numba us':>9} {'recall() us':>11} "
          f"{'numpy ref us':>12} {'speed-up':>8}")
    for order in (3, 2):
        memory = HopfieldMemory(vectors, order=order)
        for label, state in inputs(scene, vectors, rng):
            fast = timed(lambda k: memory.recall(state, seed=k), args.repeat)
            oneshot = timed(lambda k: recall(vectors, state, order=order, seed=k), args.repeat)
            ref = timed(lambda k: recall_reference(vectors, state, order=order, seed=k), args.ref_repeat)
            energy = memory.recall(state, seed=0).energy
            print(f"{order:>5} {label:>18} {energy:>6} {fast * 1e6:>9.1f} {oneshot * 1e6:>11.1f} "
                  f"{ref * 1e6:>12.0f} {ref / fast:>7.0f}x")


if __name__ == "__main__":
    main()
