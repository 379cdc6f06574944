"""`POST /recall` latency over loopback HTTP: p50/p99 at a fixed request count.

The memory service runs as its own uvicorn process (as `trustlab serve memory` does);
one keep-alive client sends the built-in scene's patterns with 20% of their bits
flipped, JSON. Also `POST /recall/image` with a gray 640x480 camera image as raw PGM (what the agent sends).

    .venv/bin/python bench/bench_recall_http.py [--requests 2000]
"""

from __future__ import annotations

import argparse
import time

import httpx
import numpy as np
from workload import IMAGE_TYPE, free_port, recall_workload  # bench/ is on the path when run as a script

from trustlab.launcher import Launcher


def percentiles(samples: list[float]) -> str:
    ms = np.array(samples) * 1e3
    return (f"p50 {np.percentile(ms, 50):.2f} ms  p99 {np.percentile(ms, 99):.2f} ms  "
            f"mean {ms.mean():.2f} ms  ({len(ms) / ms.sum() * 1e3:.0f} req/s)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--requests", type=int, default=2000)
    args = ap.parse_args()
    rng = np.random.default_rng(0)
    bodies, images = recall_workload(rng)
    with Launcher(ports={"memory": free_port()}, log=None) as launcher:
        url = launcher.start(["memory"])["memory"]
        with httpx.Client(base_url=url, timeout=10) as http:
            for body in bodies[:20]:
                http.post("/recall", json=body).raise_for_status()
            json_times, image_times = [], []
            for k in range(args.requests):
                t = time.perf_counter()
                http.post("/recall", json=bodies[k % len(bodies)]).raise_for_status()
                json_times.append(time.perf_counter() - t)
            for k in range(args.requests // 4):
                t = time.perf_counter()
                http.post("/recall/image", content=images[k % len(images)],
                          headers={"content-type": IMAGE_TYPE}).raise_for_status()
                image_times.append(time.perf_counter() - t)
    print(f"POST /recall (JSON, N=1024, 20% noise), {len(json_times)} requests: {percentiles(json_times)}")
    print(f"POST /recall/image (640x480 gray PGM), {len(image_times)} requests: {percentiles(image_times)}")


if __name__ == "__main__":
    main()
