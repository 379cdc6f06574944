"""Recall speed: the plain-numpy reference, the one-shot ``recall(patterns, state)`` and
the prepared ``HopfieldMemory.recall``, side by side in one run.

N = 1024 (32x32), P = 5: the built-in scene's own stored patterns, both orders,
inputs with 0/10/20/40% of their bits flipped and an occluded input (the scene's
most occluded cell). Prints microseconds per recall (median of interleaved rounds, so
that a load change on the machine hits every path alike; the benchmarking thread's CPU
time by default, so that the time other processes hold the cores does not count, or
wall time with --clock wall) and each fast path's speed-up over the reference, then
whether the bars hold at 20% noise: one-shot at least 200x,
prepared at least 300x. The one-shot call finds the memory it prepared on its first call
in its cache; the cost of preparing one (a cache miss) is printed too.

    .venv/bin/python bench/bench_hopfield.py [--repeat 300] [--rounds 15] [--clock cpu|wall]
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

BARS = {"one-shot": 200.0, "prepared": 300.0}
BAR_INPUT = "20% noise"
CLOCKS = {"cpu": time.thread_time, "wall": time.perf_counter}
clock = CLOCKS["cpu"]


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
    t = clock()
    for k in range(offset, offset + repeat):
        fn(k)
    return (clock() - t) / repeat


def side_by_side(paths, repeats, rounds):
    """Median seconds per call of each path, timed in interleaved rounds. Round r of every
    path starts at seed r * max(repeats): the reference's one recall of the round has the
    seed (the visiting orders) of the fast paths' first."""
    for fn, _ in zip(paths, repeats):
        fn(0)
    samples = [[] for _ in paths]
    stride = max(repeats)
    for r in range(rounds):
        for i, (fn, repeat) in enumerate(zip(paths, repeats)):
            samples[i].append(timed(fn, repeat, offset=r * stride))
    return [float(np.median(s)) for s in samples]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=300, help="fast recalls per round")
    ap.add_argument("--rounds", type=int, default=15, help="interleaved rounds (one reference recall each)")
    ap.add_argument("--clock", choices=CLOCKS, default="cpu", help="the thread's CPU time, or wall time")
    args = ap.parse_args()
    global clock
    clock = CLOCKS[args.clock]
    scene = default_scene()
    names, vectors = pattern_vectors(scene)
    rng = np.random.default_rng(0)
    print(f"N = {vectors.shape[1]}, P = {vectors.shape[0]} ({', '.join(names)}); "
          f"median us ({args.clock} time) per recall over {args.rounds} interleaved rounds")
    print(f"{'order':>5} {'input':>18} {'energy':>6} {'reference':>10} {'one-shot':>9} {'prepared':>9} "
          f"{'one-shot x':>10} {'prepared x':>10}")
    verdicts = []
    for order in (3, 2):
        memory = HopfieldMemory(vectors, order=order)
        for label, state in inputs(scene, vectors, rng):
            ref, oneshot, fast = side_by_side(
                [lambda k, state=state, order=order: recall_reference(vectors, state, order=order, seed=k),
                 lambda k, state=state, order=order: recall(vectors, state, order=order, seed=k),
                 lambda k, state=state, memory=memory: memory.recall(state, seed=k)],
                [1, args.repeat, args.repeat], args.rounds)
            energy = memory.recall(state, seed=0).energy
            print(f"{order:>5} {label:>18} {energy:>6} {ref * 1e6:>10.0f} {oneshot * 1e6:>9.1f} "
                  f"{fast * 1e6:>9.1f} {ref / oneshot:>9.0f}x {ref / fast:>9.0f}x")
            if label == BAR_INPUT:
                verdicts += [(order, "one-shot", ref / oneshot), (order, "prepared", ref / fast)]
    prepare = side_by_side([lambda k: HopfieldMemory(vectors, order=3)], [args.repeat // 10 or 1], args.rounds)[0]
    print(f"preparing a memory (a one-shot cache miss): {prepare * 1e6:.1f} us")
    for order, path, ratio in verdicts:
        bar = BARS[path]
        print(f"bar: order {order}, {BAR_INPUT}, {path:>8} {ratio:5.0f}x the reference "
              f"(bar {bar:.0f}x): {'met' if ratio >= bar else 'NOT met'}")


if __name__ == "__main__":
    main()
