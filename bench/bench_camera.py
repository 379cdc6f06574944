"""Median time of one film of the monitor by the simulated camera, old path beside new.

The frame is the screen service's ``/frame.png`` of the built-in scene as the simulated
robot decodes it (read-only, so the camera keeps its panel-levelled pixels): the grid
shown before any command (836x806) and one cell (512x512). "old" is the camera as it
was before gray films (kept below as :func:`old_film`: BGR, the panel levels run over
the whole frame every call, the whole image blurred, per-channel lookup tables merged,
noise added in a second pass); "new" is :class:`CameraModel` in gray (kYuv) and in BGR.
Rounds are interleaved (old, gray, bgr, ...) and the median of the round medians is
printed, since other work on the machine makes single timings noisy.

    .venv/bin/python bench/bench_camera.py [--films 200] [--rounds 7]
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import cv2
import numpy as np

from clients.pepper import camera as cam
from clients.pepper.camera import CameraModel
from clients.pepper.sim import decode_frame
from services.common.scene import default_scene
from services.screen.display import Display


def old_film(camera: CameraModel, frame: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The film path before gray films and caches, for a gray frame (same draws, same room)."""
    screen = cv2.LUT(frame, cam._PANEL_LUT)
    yaw, pitch, roll = rng.uniform(-1.0, 1.0, 3) * (camera.max_yaw_deg, camera.max_pitch_deg,
                                                   camera.max_roll_deg)
    scale = 1.0 + rng.uniform(-camera.max_scale_jitter, camera.max_scale_jitter)
    sigma = rng.uniform(*camera.blur_sigma)
    tint = 1.0 + rng.uniform(-camera.max_tint, camera.max_tint, 3)
    gain = rng.uniform(*camera.gain) * np.array(cam._WHITE_BALANCE) * tint
    offset = rng.uniform(*camera.offset)
    shift_y, shift_x = rng.integers(0, cam._NOISE_PAD, 2)

    fx, fy = camera.focal
    k = np.array([[fx, 0, camera.width / 2], [0, fy, camera.height / 2], [0, 0, 1]])
    r, _ = cv2.Rodrigues(np.radians([pitch, yaw, roll]))
    pose = k @ r @ np.linalg.inv(k)
    fh, fw = screen.shape
    h = camera.screen_fraction * camera.height * scale
    w = h * fw / fh
    sx, sy = w / fw, h / fh
    x0, y0 = (camera.width - w) / 2, (camera.height - h) / 2
    place = np.array([[sx, 0, x0 + 0.5 * sx - 0.5], [0, sy, y0 + 0.5 * sy - 0.5], [0, 0, 1]])
    b = camera.bezel_fraction * h
    bezel = np.array([[x0 - b, y0 - b], [x0 + w + b, y0 - b], [x0 + w + b, y0 + h + 1.6 * b],
                      [x0 - b, y0 + h + 1.6 * b]])
    bezel = cv2.perspectiveTransform(bezel.reshape(-1, 1, 2), pose).reshape(-1, 2)

    image = cam._room(camera.width, camera.height, True).copy()
    cv2.fillConvexPoly(image, np.round(bezel * 16).astype(np.int32), cam._BEZEL,
                       lineType=cv2.LINE_AA, shift=4)
    hom = pose @ place
    corners = np.array([[-0.5, -0.5], [fw - 0.5, -0.5], [fw - 0.5, fh - 0.5], [-0.5, fh - 0.5]])
    p = cv2.perspectiveTransform(corners.reshape(-1, 1, 2), hom).reshape(-1, 2)
    x0, y0 = np.maximum(np.floor(p.min(axis=0)).astype(int), 0)
    x1, y1 = np.minimum(np.ceil(p.max(axis=0)).astype(int) + 1, (camera.width, camera.height))
    to_roi = np.array([[1, 0, -x0], [0, 1, -y0], [0, 0, 1]], dtype=np.float64) @ hom
    cv2.warpPerspective(screen, to_roi, (x1 - x0, y1 - y0), dst=image[y0:y1, x0:x1],
                        flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_TRANSPARENT)
    if sigma > 0.05:
        image = cv2.GaussianBlur(image, (0, 0), sigma)
    lut = np.clip(np.round(np.arange(256.0)[:, None] * gain + offset), 0, 255).astype(np.uint8)
    image = cv2.merge([cv2.LUT(image, lut[:, c]) for c in range(3)])
    bank = _old_noise_bank(camera.width, camera.height, camera.noise_sigma)
    window = bank[shift_y:shift_y + camera.height, shift_x:shift_x + camera.width]
    return cv2.addWeighted(image, 1.0, window, 1.0, -cam._NOISE_BIAS)


_OLD_BANKS: dict[tuple[int, int, float], np.ndarray] = {}


def _old_noise_bank(width: int, height: int, sigma: float) -> np.ndarray:
    """The old interleaved (H, W, 3) bank: its three planes, side by side per pixel."""
    key = (width, height, sigma)
    if key not in _OLD_BANKS:
        _OLD_BANKS[key] = np.ascontiguousarray(np.moveaxis(cam._noise_bank(width, height, sigma, 3), 0, -1))
    return _OLD_BANKS[key]


def median_ms(film, frame: np.ndarray, films: int, seed: int) -> float:
    rng = np.random.default_rng(seed)
    times = []
    for _ in range(films):
        t = time.perf_counter()
        film(frame, rng)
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
    print(f"{'frame':>5} {'size':>8} {'old bgr':>8} {'new bgr':>8} {'new gray':>9} {'bgr x':>6} {'gray x':>7}")
    for width, height in ((640, 480), (320, 240)):
        gray = CameraModel(width=width, height=height)
        bgr = dataclasses.replace(gray, color="bgr")
        for name, frame in frames.items():
            runs = {
                "old": lambda f, rng, bgr=bgr: old_film(bgr, f, rng),
                "bgr": bgr.film,
                "gray": gray.film,
            }
            for film in runs.values():  # warm the caches
                median_ms(film, frame, 5, 0)
            rounds: dict[str, list[float]] = {k: [] for k in runs}
            for r in range(args.rounds):
                for key, film in runs.items():
                    rounds[key].append(median_ms(film, frame, args.films, r))
            old, new_bgr, new_gray = (float(np.median(rounds[k])) for k in ("old", "bgr", "gray"))
            print(f"{name:>5} {width:>4}x{height:<3} {old:8.3f} {new_bgr:8.3f} {new_gray:9.3f} "
                  f"{old / new_bgr:6.1f} {old / new_gray:7.1f}", flush=True)


if __name__ == "__main__":
    main()
