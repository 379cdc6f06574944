"""Where one learning step's time goes, in-process and over loopback HTTP, side by side.

Replays what a session does each step (services/agent/session.py `World.perceive` and
`World.advice`) with one session, timing each part: the voice command to the screen, the camera's GET of
the monitor frame, the simulated film, the image's encoding, the recall (decode, screen
search, 32x32, Hopfield) and the instructor's suggestion (asked on a negative reward,
about a third of the steps). Cells cycle over the whole grid. Medians over the steps.
Over HTTP the services run as their own processes, as `trustlab up` starts them.
Last, the least a step can cost in-process: the film, the recall's own work and an empty
FastAPI request, each repeated alone with warm caches, and what that means for 7500
steps on two cores.

    .venv/bin/python bench/bench_step.py [--steps 600]
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import time
from collections import defaultdict

import httpx
import numpy as np

from clients.pepper.sim import SimulatedPepper
from services.agent.session import encode_camera_image
from services.instructors.client import InstructorsClient
from services.memory.client import MemoryClient
from services.screen.client import ScreenClient
from trustlab.launcher import Launcher
from trustlab.system import BASE, inprocess_system
from workload import free_port  # bench/ is on the path when run as a script

PARTS = ("command", "frame", "film", "encode", "recall", "suggest")


async def steps(urls: dict[str, str], http: dict[str, httpx.AsyncClient], n: int) -> dict[str, float]:
    """Median seconds of each part over ``n`` steps."""
    screen = ScreenClient(urls["screen"] + "/monitors/bench", http=http.get("screen"))
    memory = MemoryClient(urls["memory"], http=http.get("memory"))
    instructors = InstructorsClient(urls["instructors"], http=http.get("instructors"))
    robot = SimulatedPepper(screen.base_url, seed=1, http=http.get("screen"))
    times: dict[str, list[float]] = defaultdict(list)
    try:
        for k in range(n + 50):
            cell = k % 20
            t = [time.perf_counter()]
            await screen.command(f"Open {cell}")
            t.append(time.perf_counter())
            png, _ = await robot.screen.frame_png()
            t.append(time.perf_counter())
            image = robot._film(png, screen.base_url)
            t.append(time.perf_counter())
            data, media_type = encode_camera_image(image, "pnm")
            t.append(time.perf_counter())
            await memory.recall_image(data, media_type=media_type, seed=k)
            t.append(time.perf_counter())
            await instructors.suggest("reliable", cell, seed=k)
            t.append(time.perf_counter())
            if k >= 50:  # warm
                for part, t0, t1 in zip(PARTS, t, t[1:]):
                    times[part].append(t1 - t0)
    finally:
        for client in (screen, memory, instructors):
            await client.aclose()
        await robot.close()
    return {part: statistics.median(times[part]) for part in PARTS}


async def inprocess(n: int) -> dict[str, float]:
    async with inprocess_system() as clients:
        return await steps(BASE, clients, n)


def loopback(n: int) -> dict[str, float]:
    """The services as their own processes (as `trustlab up` runs them)."""
    names = ["memory", "screen", "instructors"]
    with Launcher(ports={name: free_port() for name in names}, log=None) as launcher:
        urls = launcher.start(names)
        return asyncio.run(steps(urls, {}, n))


async def floor(n: int) -> dict[str, float]:
    """The least a step can cost in-process, each part repeated alone (warm caches): the film,
    the recall's own work (decode, screen search, Hopfield: no HTTP) and one request through
    httpx's ASGI transport to a FastAPI route that does nothing."""
    from fastapi import FastAPI

    from clients.pepper.camera import CameraModel
    from clients.pepper.sim import FRAMES
    from services.common.scene import default_scene
    from services.memory.bank import MemoryBank
    from services.memory.preprocess import Preprocessing
    from services.screen.display import Display

    frame = FRAMES.decode(Display.of(default_scene()).png(3))
    camera, rng = CameraModel(), np.random.default_rng(1)
    bank = MemoryBank.from_scene(default_scene(), order=3, prep=Preprocessing(), max_sweeps=50)
    bank.warm_up()
    data, _ = encode_camera_image(camera.film(frame, rng), "pnm")
    empty = FastAPI()

    @empty.post("/nothing")
    async def nothing() -> dict:
        return {}

    async with httpx.AsyncClient(base_url="http://empty", transport=httpx.ASGITransport(app=empty)) as http:
        async def request() -> None:
            await http.post("/nothing")

        parts = {"film": lambda: camera.film(frame, rng),
                 "recall (no HTTP)": lambda: bank.recall_image(data, seed=7),
                 "empty request": request}
        out = {}
        for name, fn in parts.items():
            samples = []
            for k in range(n + 50):
                t = time.perf_counter()
                result = fn()
                if asyncio.iscoroutine(result):
                    await result
                if k >= 50:
                    samples.append(time.perf_counter() - t)
            out[name] = statistics.median(samples)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=600)
    args = ap.parse_args()
    results = {"in-process": asyncio.run(inprocess(args.steps)), "loopback HTTP": loopback(args.steps)}
    print(f"{'part of a step':>16} " + " ".join(f"{name:>14}" for name in results))
    for part in PARTS:
        print(f"{part:>16} " + " ".join(f"{r[part] * 1e3:11.3f} ms" for r in results.values()))
    # a suggestion is asked on about a third of the steps
    totals = {name: sum(r.values()) - 2 / 3 * r["suggest"] for name, r in results.items()}
    print(f"{'a step (~1/3 ask)':>16} " + " ".join(f"{v * 1e3:11.3f} ms" for v in totals.values()))
    print(f"7500 steps on one core would take {', '.join(f'{n} {v * 7500:.1f} s' for n, v in totals.items())}")
    least = asyncio.run(floor(args.steps))
    requests = 3 + 1 / 3  # command, frame, recall, and a suggestion a third of the time
    per_step = least["film"] + least["recall (no HTTP)"] + requests * least["empty request"]
    print("the least a step costs in-process (each part alone, warm):")
    for part, v in least.items():
        print(f"{part:>18} {v * 1e3:8.3f} ms")
    print(f"film + recall + {requests:.2f} empty requests = {per_step * 1e3:.3f} ms a step: 7500 steps on "
          f"two cores in perfect parallel >= {7500 * per_step / 2:.1f} s")


if __name__ == "__main__":
    main()
