"""Where one learning step's time goes, in-process, over loopback HTTP and on the core, side by side.

Replays what a session does each step (domain/step.py: `perceive`, and the
instructor on a negative reward) with one session, timing each part of the step's world:
the voice command to the screen, the robot fetching the monitor's frame, the simulated
film, the recall (over HTTP: the image's encoding, the request, the screen search, 32x32,
Hopfield) and the instructor's suggestion (asked on a negative reward, about a third of
the steps); then whole steps, as the session runs them (a turn of the learning loop,
`step.run_learner`, the learner's update included). Cells cycle over the whole grid. Medians
over the steps. Over HTTP the services run as their own processes, as `trustlab up` starts
them; in-process they are the same apps over ASGI; the core calls their core modules
(trustlab/core.py, `--transport core`).
Last, the least a step can cost in-process: the film, the recall's own work and an empty
FastAPI request, each repeated alone with warm caches, and what that means for 7500
steps on two cores; and a step's usual draws, numpy's ``SeedSequence`` made for each against
the seed tree held once a run (domain.seeds), side by side.

    .venv/bin/python bench/bench_step.py [--steps 600]
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import statistics
import time
from collections import defaultdict

import httpx
import numpy as np
from workload import free_port  # bench/ is on the path when run as a script

from clients.pepper.sim import SimulatedPepper
from domain.step import DRAWS, LearnerState, StepDraws, StepRecord, World, perceive, run_learner
from services.agent.session import SessionConfig, encode_camera_image
from services.agent.world import client_world
from services.instructors.client import InstructorsClient
from services.memory.client import MemoryClient
from services.screen.client import ScreenClient
from trustlab.core import CoreSystem
from trustlab.launcher import Launcher
from trustlab.system import BASE, inprocess_system

PARTS = ("command", "frame", "film", "recall", "suggest", "whole step")
CONFIG = SessionConfig(instructor="reliable", iterations=1, seed=1, n_states=20)


async def timed(world: World, n: int) -> dict[str, float]:
    """Median seconds of each part over ``n`` steps, and of a whole step."""
    robot: SimulatedPepper = world.robot
    times: dict[str, list[float]] = defaultdict(list)
    for k in range(n + 50):
        cell, draws = k % 20, StepDraws(CONFIG.seed, k, CONFIG.n_states)
        t = [time.perf_counter()]
        await world.screen.command(f"Open {cell}")
        t.append(time.perf_counter())
        png, _ = await robot.frames()
        t.append(time.perf_counter())
        image = robot.film(png, draws.camera_rng())
        t.append(time.perf_counter())
        await world.memory.recall(image, seed=draws.recall_seed)
        t.append(time.perf_counter())
        await world.instructor.suggest(cell, seed=draws.instructor_seed)
        t.append(time.perf_counter())
        if k >= 50:  # warm
            for part, t0, t1 in zip(PARTS, t, t[1:]):
                times[part].append(t1 - t0)
    learner = LearnerState(CONFIG.learner, CONFIG.n_states, CONFIG.seed)
    learner.begin(await perceive(world, learner.initial_state, learner.draws(0)))
    last = [time.perf_counter()]

    def lap(record: StepRecord) -> None:  # the time since the step before: one turn of the loop
        now = time.perf_counter()
        if record.step > 50:  # warm
            times["whole step"].append(now - last[0])
        last[0] = now

    await run_learner(world, learner, n + 50, on_step=lap)
    return {part: statistics.median(times[part]) for part in PARTS}


@contextlib.asynccontextmanager
async def client_session(urls: dict[str, str], http: dict[str, httpx.AsyncClient]):
    """A session's world over the services' clients (one monitor of its own)."""
    screen = ScreenClient(urls["screen"] + "/monitors/bench", http=http.get("screen"))
    memory = MemoryClient(urls["memory"], http=http.get("memory"))
    instructors = InstructorsClient(urls["instructors"], http=http.get("instructors"))
    robot = SimulatedPepper(screen.frame_png)
    try:
        yield client_world(robot, screen, memory, instructors, CONFIG)
    finally:
        for client in (screen, memory, instructors):
            await client.aclose()


async def inprocess(n: int) -> dict[str, float]:
    async with inprocess_system() as clients, client_session(BASE, clients) as world:
        return await timed(world, n)


def loopback(n: int) -> dict[str, float]:
    """The services as their own processes (as `trustlab up` runs them)."""
    names = ["memory", "screen", "instructors"]
    with Launcher(ports={name: free_port() for name in names}, log=None) as launcher:
        urls = launcher.start(names)

        async def go() -> dict[str, float]:
            async with client_session(urls, {}) as world:
                return await timed(world, n)

        return asyncio.run(go())


async def core(n: int) -> dict[str, float]:
    return await timed(CoreSystem.of().world(CONFIG.instructor, CONFIG.instructor_params), n)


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


def step_draws(n: int, rounds: int = 7) -> dict[str, float]:
    """Median seconds of one step's usual draws (its exploration, the recall's seed, the film's
    generator), a numpy ``SeedSequence`` made for each against the seed tree's run part held once
    (domain.seeds, what the step uses: the same values), alternated round by round."""
    seed = 2026122514

    def numpy_draws(k: int) -> tuple:
        def child(what: str) -> np.random.SeedSequence:
            return np.random.SeedSequence(seed, spawn_key=(k, DRAWS.index(what)))

        return (int(child("explore").generate_state(1, np.uint64)[0]),
                int(child("recall").generate_state(1, np.uint64)[0]),
                np.random.Generator(np.random.PCG64(child("camera"))))

    def held_draws(k: int) -> tuple:
        draws = StepDraws(seed, k, 20)
        return draws.explore, draws.recall_seed, draws.camera_rng()

    samples: dict[str, list[float]] = defaultdict(list)
    for _ in range(rounds):
        for name, fn in (("numpy's SeedSequence", numpy_draws), ("the seed tree held", held_draws)):
            start = time.perf_counter()
            for k in range(n):
                fn(k)
            samples[name].append((time.perf_counter() - start) / n)
    return {name: statistics.median(v) for name, v in samples.items()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=600)
    args = ap.parse_args()
    results = {"in-process": asyncio.run(inprocess(args.steps)), "loopback HTTP": loopback(args.steps),
               "core": asyncio.run(core(args.steps))}
    print(f"{'part of a step':>18} " + " ".join(f"{name:>14}" for name in results))
    for part in PARTS:
        print(f"{part:>18} " + " ".join(f"{r[part] * 1e3:11.3f} ms" for r in results.values()))
    # a suggestion is asked on about a third of the steps
    totals = {name: sum(r[p] for p in PARTS[:-1]) - 2 / 3 * r["suggest"] for name, r in results.items()}
    print(f"{'parts (~1/3 ask)':>18} " + " ".join(f"{v * 1e3:11.3f} ms" for v in totals.values()))
    whole = ", ".join(f"{name} {r['whole step'] * 7500:.1f} s" for name, r in results.items())
    print(f"7500 whole steps on one core would take {whole}")
    least = asyncio.run(floor(args.steps))
    requests = 3 + 1 / 3  # command, frame, recall, and a suggestion a third of the time
    per_step = least["film"] + least["recall (no HTTP)"] + requests * least["empty request"]
    print("the least a step costs in-process (each part alone, warm):")
    for part, v in least.items():
        print(f"{part:>18} {v * 1e3:8.3f} ms")
    print(f"film + recall + {requests:.2f} empty requests = {per_step * 1e3:.3f} ms a step: 7500 steps on "
          f"two cores in perfect parallel >= {7500 * per_step / 2:.1f} s")
    draws = step_draws(args.steps)
    (slow, t_slow), (fast, t_fast) = draws.items()
    print(f"a step's usual draws (exploration, recall seed, film generator): {slow} {t_slow * 1e6:.1f} us, "
          f"{fast} {t_fast * 1e6:.1f} us ({t_slow / t_fast:.2f}x)")


if __name__ == "__main__":
    main()
