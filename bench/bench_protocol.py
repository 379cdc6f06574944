"""The study's full protocol (3 instructors x 5 runs x 500 steps), timed over loopback HTTP
and in-process, for this tree and for the first measured baseline, side by side in one run.

The baseline is the first commit at which both transports ran the protocol (394f2d6,
where the first full in-process protocol was timed); it is checked out into a temporary
git worktree and run with the same virtual environment, so both are measured on the
same machine in the same minutes. Each timing runs `trustlab experiment` in a fresh
process (services started by its launcher for HTTP), analysis included.

    .venv/bin/python bench/bench_protocol.py [--iterations 500] [--runs 5] [--baseline REV]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from services.common.testing import free_port

REPO = Path(__file__).resolve().parents[1]
BASELINE = "394f2d6"


def run(tree: Path, transport: str, args, out: Path) -> float:
    env = os.environ | {"PYTHONPATH": str(tree)}
    env |= {f"TRUSTLAB_{n.upper()}_URL": f"http://127.0.0.1:{free_port()}"
            for n in ("memory", "instructors", "screen", "agent")}
    cmd = [sys.executable, "-m", "trustlab", "experiment", "--runs", str(args.runs), "--iterations",
           str(args.iterations), "--transport", transport, "--out", str(out)]
    t = time.perf_counter()
    subprocess.run(cmd, cwd=tree, env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--iterations", type=int, default=500)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--baseline", default=BASELINE)
    args = ap.parse_args()
    steps = 3 * args.runs * args.iterations
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "baseline"
        subprocess.run(["git", "worktree", "add", "--detach", str(base), args.baseline], cwd=REPO, check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            print(f"protocol: 3 instructors x {args.runs} runs x {args.iterations} steps = {steps} steps")
            for transport in ("http", "inprocess"):
                before = run(base, transport, args, Path(tmp) / f"base-{transport}")
                now = run(REPO, transport, args, Path(tmp) / f"now-{transport}")
                print(f"{transport:>9}: {now:6.1f} s now ({steps / now:5.0f} steps/s), baseline {args.baseline} "
                      f"{before:6.1f} s: {before / now:4.2f}x", flush=True)
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(base)], cwd=REPO, check=False)


if __name__ == "__main__":
    main()
