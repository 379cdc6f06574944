"""The agent's HTTP client, side by side in one run: over loopback, httpx's own pool
(httpcore), aiohttp's pool under httpx's API (httpx-aiohttp), services.common.client's
DirectClient over that transport, and the DirectClient on aiohttp's pool directly (what the
services' clients use over the network); in-process (the screen app through httpx's ASGI
transport), httpx's AsyncClient and the DirectClient.

Over loopback the screen service runs as its own uvicorn process (as `trustlab serve
screen` does); one keep-alive client repeats what a session asks of it each step (POST
/monitors/m/command, GET /monitors/m/frame.png). Rounds alternate between the clients;
medians of the per-request latency and the client process's CPU time per request are
printed (in-process the two are one: the app runs in the client's process).

    .venv/bin/python bench/bench_client.py [--requests 1000] [--rounds 5]
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import time

import httpx
from httpx_aiohttp import AiohttpTransport

from services.common.client import DirectClient
from services.screen.app import create_app as screen_app
from trustlab.launcher import Launcher
from workload import free_port  # bench/ is on the path when run as a script


async def one_round(http: httpx.AsyncClient, requests: int) -> tuple[float, float]:
    """(median latency, CPU seconds per request) of ``requests`` command + frame pairs."""
    latencies = []
    cpu = time.process_time()
    for k in range(requests // 2):
        t = time.perf_counter()
        (await http.post("/monitors/bench/command", json={"text": f"Open {k % 20}"})).raise_for_status()
        latencies.append(time.perf_counter() - t)
        t = time.perf_counter()
        (await http.get("/monitors/bench/frame.png")).raise_for_status()
        latencies.append(time.perf_counter() - t)
    return statistics.median(latencies), (time.process_time() - cpu) / requests


async def compare(clients: dict[str, httpx.AsyncClient], requests: int, rounds: int) -> None:
    results: dict[str, list[tuple[float, float]]] = {name: [] for name in clients}
    try:
        for http in clients.values():
            await one_round(http, 100)  # warm the pools
        for _ in range(rounds):
            for name, http in clients.items():
                results[name].append(await one_round(http, requests))
    finally:
        for http in clients.values():
            await http.aclose()
    base = None
    for name, rows in results.items():
        latency = statistics.median(r[0] for r in rows) * 1e3
        cpu = statistics.median(r[1] for r in rows) * 1e3
        base = base or (latency, cpu)
        print(f"{name:>26}: latency p50 {latency:.3f} ms, client CPU {cpu:.3f} ms/request "
              f"({base[0] / latency:.2f}x, {base[1] / cpu:.2f}x of the first's)")


async def inprocess(requests: int, rounds: int) -> None:
    app = screen_app()
    async with app.router.lifespan_context(app):
        await compare({
            "AsyncClient (ASGI)": httpx.AsyncClient(base_url="http://screen", transport=httpx.ASGITransport(app=app)),
            "DirectClient (ASGI)": DirectClient(base_url="http://screen", transport=httpx.ASGITransport(app=app)),
        }, requests, rounds)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--requests", type=int, default=1000)
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    with Launcher(ports={"screen": free_port()}, log=None) as launcher:
        url = launcher.start(["screen"])["screen"]
        print("over loopback HTTP")
        asyncio.run(compare({
            "httpx (httpcore)": httpx.AsyncClient(base_url=url),
            "httpx + aiohttp": httpx.AsyncClient(base_url=url, transport=AiohttpTransport()),
            "DirectClient + aiohttp": DirectClient(base_url=url, transport=AiohttpTransport()),
            "DirectClient, aiohttp pool": DirectClient(base_url=url),
        }, args.requests, args.rounds))
    print("in-process")
    asyncio.run(inprocess(args.requests, args.rounds))


if __name__ == "__main__":
    main()
