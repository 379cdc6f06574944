"""Recalls per second of the numba kernel beside the plain-numpy reference, in one run.

N = 1024 (32x32), P = 5: the built-in scene's own stored patterns, both orders,
inputs with 0/10/20/40% of their bits flipped and an occluded input (the scene's
most occluded cell). Prints microseconds per recall (median of interleaved rounds) and
the speed-up of the prepared memory over the reference; recall() also validates and
lays out the patterns on every call.

    .venv/bin/python bench/bench_hopfield.py [--repeat 300] [--rounds 15]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from services.common.scene import default_scene
from services.instructors.strategies import degradation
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
        worst = max(occluded, key=degradation)
        out.append((f"occluded cell {worst.id}", to_bipolar(scene.images[worst.id])))
    return out


def timed(fn, repeat, offset=0):
    t = time.perf_counter()
    for k in range(offset, offset + repeat):
        fn(k)
    return (time.perf_counter() - t) / repeat


def side_by_side(paths, repeats, rounds):
    """Median seconds per call of each path, timed in interleaved rounds so that a load
    change on the machine hits every path alike."""
    for fn, _ in zip(paths, repeats):
        fn(0)
    samples = [[] for _ in paths]
    for r in range(rounds):
        for i, (fn, repeat) in enumerate(zip(paths, repeats)):
            samples[i].append(timed(fn, repeat, offset=r * repeat))
    return [float(np.median(s)) for s in samples]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=300, help="fast recalls per round")
    ap.add_argument("--rounds", type=int, default=15, help="interleaved rounds (one reference recall each)")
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
            fast, oneshot, ref = side_by_side(
                [lambda k: memory.recall(state, seed=k), lambda k: recall(vectors, state, order=order, seed=k),
                 lambda k: recall_reference(vectors, state, order=order, seed=k)],
                [args.repeat, args.repeat, 1], args.rounds)
            energy = memory.recall(state, seed=0).energy
            print(f"{order:>5} {label:>18} {energy:>6} {fast * 1e6:>9.1f} {oneshot * 1e6:>11.1f} "
                  f"{ref * 1e6:>12.0f} {ref / fast:>7.0f}x")


if __name__ == "__main__":
    main()
