"""Median time of one film of the monitor by the simulated camera, four cameras side by side.

The frame is the screen service's ``/frame.png`` of the built-in scene as the simulated
robot decodes it (read-only, so the camera keeps its reduced luminance): the grid shown
before any command (836x806) and one cell (512x512). The cameras, each at 640x480 and
320x240:

- "gray": :class:`CameraModel`'s defaults (the study's set-up), kYuv luma: a camera that holds
  still under steady light, so after the first film of a frame its levels before the noise
  are kept and a look adds the noise;
- "bgr": the same camera in kBGR;
- "clean": the ``clean`` perception's camera (``PERCEPTIONS["clean"].camera`` over the
  defaults, gray): its pose, distance, blur, gain and tint drawn per look, so the room is
  encoded anew at every look's exposure (that cache misses every look; the frame's reduced
  luminance, the same size in every look, is still kept);
- "cold": "gray" filming a writeable copy of the frame (made before each timed film), so
  nothing of the frame is kept: the panel's table over the whole frame, the reduction by
  area, the warp, blur and exposure every film. "cold" minus "gray" is what keeping saves.

Rounds are interleaved (gray, bgr, clean, cold, ...) and the median of the round medians is
printed, since other work on the machine makes single timings noisy.

    .venv/bin/python bench/bench_camera.py [--films 200] [--rounds 7]
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from collections.abc import Callable

import cv2
import numpy as np

from clients.pepper.camera import CameraModel
from clients.pepper.sim import decode_frame
from domain.perception import PERCEPTIONS
from services.common.scene import default_scene
from services.screen.display import Display

#: a timing's film of a frame, and what each timed film is handed (the frame, or a fresh copy)
Film = Callable[[np.ndarray, np.random.Generator], np.ndarray]
Frame = Callable[[], np.ndarray]


def median_ms(film: Film, frame: Frame, films: int, seed: int) -> float:
    """The median ms of ``films`` films of ``frame()``, each made before its timing starts."""
    rng = np.random.default_rng(seed)
    times = []
    for _ in range(films):
        shown = frame()
        t = time.perf_counter()
        film(shown, rng)
        times.append(time.perf_counter() - t)
    return float(np.median(times)) * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--films", type=int, default=200, help="films per timing")
    parser.add_argument("--rounds", type=int, default=7, help="interleaved rounds")
    args = parser.parse_args()

    display = Display.of(default_scene())
    frames = {"grid": decode_frame(display.png(None)), "cell": decode_frame(display.png(1))}
    print(f"median ms per film ({args.films} films x {args.rounds} interleaved rounds); "
          f"cv2 {cv2.__version__}, {cv2.getNumThreads()} threads")
    print(f"{'frame':>5} {'size':>8} {'gray':>7} {'bgr':>7} {'clean':>7} {'cold':>7} {'kept saves':>11}")
    for width, height in ((640, 480), (320, 240)):
        gray = CameraModel(width=width, height=height)
        bgr = dataclasses.replace(gray, color="bgr")
        clean = dataclasses.replace(gray, **PERCEPTIONS["clean"].camera)
        for name, frame in frames.items():
            assert not frame.flags.writeable
            runs: dict[str, tuple[Film, Frame]] = {
                "gray": (gray.film, lambda frame=frame: frame),
                "bgr": (bgr.film, lambda frame=frame: frame),
                "clean": (clean.film, lambda frame=frame: frame),
                "cold": (gray.film, frame.copy),
            }
            for film, shown in runs.values():  # warm the caches
                median_ms(film, shown, 5, 0)
            rounds: dict[str, list[float]] = {k: [] for k in runs}
            for r in range(args.rounds):
                for key, (film, shown) in runs.items():
                    rounds[key].append(median_ms(film, shown, args.films, r))
            ms = {k: float(np.median(v)) for k, v in rounds.items()}
            print(f"{name:>5} {width:>4}x{height:<3} {ms['gray']:7.3f} {ms['bgr']:7.3f} {ms['clean']:7.3f} "
                  f"{ms['cold']:7.3f} {ms['cold'] - ms['gray']:8.3f} ms", flush=True)


if __name__ == "__main__":
    main()
