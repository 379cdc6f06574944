"""Load held: 15 sessions at once, then a bounded load of /recall and /suggest, then the event loop.

All four services run as their own uvicorn processes on loopback (the launcher of
`trustlab up`, on free ports). Three parts, each with a fixed amount of work, so the
benchmark stops by itself:

1. the study's whole protocol concurrently: ``POST /experiments`` with 3 instructors x
   5 runs (15 sessions stepping at once); every session must finish with all its steps;
2. ``--requests`` calls each of ``POST /recall`` (a noisy stored pattern, JSON) and
   ``GET /instructors/{name}/suggest`` from ``--clients`` concurrent keep-alive clients;
3. the memory service's event loop: ``GET /healthz`` latency, idle and while
   ``POST /recall/image`` (gray camera images, raw PGM) and then ``POST /recall`` (JSON) are hammered.
   A route that computes on the event loop shows up as health checks waiting for it.

Prints errors (any non-2xx or transport error; must be 0), p50/p99 latency and throughput.

    .venv/bin/python bench/bench_load.py [--iterations 150] [--requests 2000] [--clients 4]
"""

from __future__ import annotations

import argparse
import asyncio
import tempfile
import time
from dataclasses import dataclass, field

import httpx
import numpy as np
from workload import IMAGE_TYPE, free_port, recall_workload  # bench/ is on the path when run as a script

from domain.metrics import STUDY_INSTRUCTORS as INSTRUCTORS
from trustlab.launcher import ORDER, Launcher


@dataclass
class Tally:
    """Latencies (s) of the successful calls and the errors, over a wall-clock span."""

    latencies: list[float] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    wall: float = 0.0

    def line(self, what: str) -> str:
        ms = np.array(self.latencies) * 1e3 if self.latencies else np.array([np.nan])
        n = len(self.latencies) + len(self.errors)
        return (f"{what}: {n} requests, {len(self.errors)} errors, p50 {np.percentile(ms, 50):.2f} ms, "
                f"p99 {np.percentile(ms, 99):.2f} ms, max {ms.max():.2f} ms, "
                f"{n / self.wall:.0f} req/s" + (f"  first error: {self.errors[0]}" if self.errors else ""))


async def hammer(make_request, count: int, clients: int, base_url: str) -> Tally:
    """``count`` requests (``make_request(http, k)``) from ``clients`` concurrent keep-alive clients."""
    tally = Tally()
    queue = iter(range(count))
    limits = httpx.Limits(max_connections=1, max_keepalive_connections=1)

    async def client() -> None:
        async with httpx.AsyncClient(base_url=base_url, timeout=60, limits=limits) as http:
            for k in queue:
                start = time.perf_counter()
                try:
                    r = await make_request(http, k)
                    ok = r.status_code < 300
                    if not ok:
                        tally.errors.append(f"{r.status_code} {r.text[:120]}")
                except httpx.HTTPError as exc:
                    ok = False
                    tally.errors.append(repr(exc))
                if ok:
                    tally.latencies.append(time.perf_counter() - start)

    start = time.perf_counter()
    await asyncio.gather(*(client() for _ in range(clients)))
    tally.wall = time.perf_counter() - start
    return tally


async def probe_health(base_url: str, until: asyncio.Event, every: float = 0.02) -> Tally:
    """``GET /healthz`` one at a time, ``every`` s apart, until ``until`` is set."""
    tally = Tally()
    start = time.perf_counter()
    async with httpx.AsyncClient(base_url=base_url, timeout=60) as http:
        while not until.is_set():
            t = time.perf_counter()
            try:
                r = await http.get("/healthz")
                (tally.latencies.append(time.perf_counter() - t) if r.status_code == 200
                 else tally.errors.append(str(r.status_code)))
            except httpx.HTTPError as exc:
                tally.errors.append(repr(exc))
            await asyncio.sleep(every)
    tally.wall = time.perf_counter() - start
    return tally


async def health_under(load, base_url: str) -> tuple[Tally, Tally]:
    """Health-check latency while ``load`` (a coroutine returning a Tally) runs."""
    done = asyncio.Event()
    probe = asyncio.create_task(probe_health(base_url, done))
    try:
        loaded = await load
    finally:
        done.set()
    return loaded, await probe


def protocol(urls: dict[str, str], iterations: int) -> tuple[dict, float]:
    """The 15 sessions at once; returns the experiment's final info and the wall time."""
    with httpx.Client(base_url=urls["agent"], timeout=60) as http:
        start = time.perf_counter()
        created = http.post("/experiments", json={"instructors": list(INSTRUCTORS), "runs": 5,
                                                  "iterations": iterations, "seed": 1})
        created.raise_for_status()
        experiment = created.json()["id"]
        while (info := http.get(f"/experiments/{experiment}").json())["status"] == "running":
            time.sleep(0.25)
        wall = time.perf_counter() - start
        complete = 0
        for s in info["sessions"]:
            steps = http.get(f"/sessions/{s['id']}/steps").json()
            complete += [r["step"] for r in steps] == list(range(1, iterations + 1))
        info["complete_sessions"] = complete
    return info, wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--iterations", type=int, default=150, help="steps of each of the 15 sessions")
    ap.add_argument("--requests", type=int, default=2000, help="requests to each of /recall and /suggest")
    ap.add_argument("--clients", type=int, default=4, help="concurrent clients")
    args = ap.parse_args()

    rng = np.random.default_rng(0)
    bodies, images = recall_workload(rng)

    async def recall(http, k):
        return await http.post("/recall", json=bodies[k % len(bodies)])

    async def recall_image(http, k):
        return await http.post("/recall/image", content=images[k % len(images)], params={"seed": k},
                               headers={"content-type": IMAGE_TYPE})

    async def suggest(http, k):
        return await http.get(f"/instructors/{INSTRUCTORS[k % 3]}/suggest", params={"state": k % 20, "seed": k})

    failures = 0
    with tempfile.TemporaryDirectory() as tmp:
        launcher = Launcher(ports={name: free_port() for name in ORDER},
                            env={"TRUSTLAB_AGENT_DB": f"{tmp}/agent.sqlite"}, log=None)
        with launcher:
            urls = launcher.start()
            info, wall = protocol(urls, args.iterations)
            failed = sum(s["status"] != "done" for s in info["sessions"])
            failures += failed + (15 - info["complete_sessions"])
            print(f"15 sessions at once (3 instructors x 5 runs x {args.iterations} steps): {wall:.1f} s, "
                  f"{info['steps_done']} of {info['steps_total']} steps, {info['steps_done'] / wall:.0f} steps/s, "
                  f"{failed} failed, {info['complete_sessions']} of 15 with every step exactly once")

            async def loads() -> None:
                nonlocal failures
                memory, instructors = urls["memory"], urls["instructors"]
                await hammer(recall, 50, 1, memory)  # warm-up (numba, caches)
                for what, request, url in (("POST /recall (JSON, N=1024, 20% noise)", recall, memory),
                                           ("GET /instructors/{name}/suggest", suggest, instructors)):
                    for clients in (1, args.clients):
                        tally = await hammer(request, args.requests, clients, url)
                        failures += len(tally.errors)
                        print(tally.line(f"{what}, {clients} client(s)"))
                idle = await health_under(asyncio.sleep(2), memory)
                print(idle[1].line("GET /healthz of memory, idle"))
                for what, request, count in (
                        ("POST /recall/image (640x480 gray PGM)", recall_image, args.requests // 4),
                        ("POST /recall (JSON)", recall, args.requests)):
                    loaded, health = await health_under(hammer(request, count, args.clients, memory), memory)
                    failures += len(loaded.errors) + len(health.errors)
                    print(loaded.line(f"{what}, {args.clients} clients"))
                    print(health.line("    GET /healthz of memory meanwhile"))

            asyncio.run(loads())
    print(f"errors in all: {failures}")
    if failures:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
