"""Learning steps per second over loopback HTTP: one session, then 15 at once.

All four services run as separate uvicorn processes (the launcher of `trustlab up`,
on free ports), the agent drives the simulated Pepper. 15 sessions at once is the
study's whole protocol (3 instructors x 5 runs) running concurrently.

    .venv/bin/python bench/bench_sessions.py [--iterations 200] [--full]

``--full`` also times the full protocol (3 x 5 x 500 steps) over HTTP and in-process.
"""

from __future__ import annotations

import argparse
import asyncio
import tempfile
import time
from pathlib import Path

import httpx
from rich.console import Console
from workload import free_port  # bench/ is on the path when run as a script

from trustlab.experiment import ExperimentOptions
from trustlab.launcher import ORDER, Launcher
from trustlab.protocol import run_experiment


def wait(http: httpx.Client, path: str) -> dict:
    while True:
        info = http.get(path).json()
        if info["status"] in ("done", "failed"):
            if info["status"] == "failed":
                raise RuntimeError(info)
            return info
        time.sleep(0.05)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--iterations", type=int, default=200)
    ap.add_argument("--full", action="store_true")
    args = ap.parse_args()
    n = args.iterations
    with tempfile.TemporaryDirectory() as tmp:
        ports = {name: free_port() for name in ORDER}
        launcher = Launcher(ports=ports, env={"TRUSTLAB_AGENT_DB": f"{tmp}/agent.sqlite"}, log=None)
        with launcher:
            urls = launcher.start()
            with httpx.Client(base_url=urls["agent"], timeout=60) as http:
                t = time.perf_counter()
                sid = http.post("/sessions", json={"instructor": "reliable", "iterations": n, "seed": 1}).json()["id"]
                wait(http, f"/sessions/{sid}")
                one = time.perf_counter() - t
                print(f"1 session, {n} steps over HTTP: {one:.1f} s, {n / one:.0f} steps/s")
                t = time.perf_counter()
                exp = http.post("/experiments", json={"runs": 5, "iterations": n, "seed": 1}).json()
                info = wait(http, f"/experiments/{exp['id']}")
                many = time.perf_counter() - t
                print(f"15 sessions at once, {info['steps_total']} steps over HTTP: {many:.1f} s, "
                      f"{info['steps_total'] / many:.0f} steps/s ({info['steps_total'] / many / (n / one):.1f}x one)")
        if args.full:
            timings = {}
            for transport in ("http", "inprocess"):
                out = Path(tmp) / transport
                t = time.perf_counter()
                asyncio.run(run_experiment(ExperimentOptions(transport=transport, out=out), Console(quiet=True)))
                timings[transport] = time.perf_counter() - t
                print(f"full protocol (3 x 5 x 500 steps + analysis), {transport}: {timings[transport]:.1f} s")


if __name__ == "__main__":
    main()
