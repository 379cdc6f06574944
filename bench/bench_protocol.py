"""The study's full protocol (3 instructors x 5 runs x 500 steps), timed over loopback HTTP,
in-process and on the core, for this tree and for the first measured baseline, side by side
in one run (the baseline has no core transport: the core row has no baseline figure).

The baseline is the first commit at which both transports ran the protocol (394f2d6,
where the first full in-process protocol was timed); it is checked out into a temporary
git worktree and run with the same virtual environment, so both are measured on the
same machine in the same minutes. Each timing runs `trustlab experiment` in a fresh
process (services started by its launcher for HTTP) with each tree's defaults (today:
the in-process runs spread over one worker process per core).

Two figures per run: the protocol (from the first session's creation to the last step
written, read from the agent's databases: what the targets are about) and the whole
command (start-up, the protocol, the analysis and its figures).

    .venv/bin/python bench/bench_protocol.py [--iterations 500] [--runs 5] [--baseline REV]
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sqlite3
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from workload import free_port  # bench/ is on the path when run as a script

REPO = Path(__file__).resolve().parents[1]
BASELINE = "394f2d6"
TARGETS = {"http": 30.0, "inprocess": 5.0, "core": 5.0}
#: the transports the baseline tree has
BASELINE_TRANSPORTS = ("http", "inprocess")


def protocol_seconds(out: Path) -> float:
    """First session created to last session updated (its last step), over the agent's databases."""
    spans = []
    for db in out.glob("agent*.sqlite"):
        with contextlib.closing(sqlite3.connect(db)) as con:
            spans.append(con.execute("SELECT MIN(created), MAX(updated) FROM sessions").fetchone())
    return max(s[1] for s in spans) - min(s[0] for s in spans)


def run(tree: Path, transport: str, args, out: Path, path: tuple[str, ...] = ()) -> tuple[float, float]:
    """(protocol seconds, whole command seconds); ``path``: folders put before the tree on PYTHONPATH."""
    env = os.environ | {"PYTHONPATH": os.pathsep.join([*path, str(tree)])}
    env |= {f"TRUSTLAB_{n.upper()}_URL": f"http://127.0.0.1:{free_port()}"
            for n in ("memory", "instructors", "screen", "agent")}
    cmd = [sys.executable, "-m", "trustlab", "experiment", "--runs", str(args.runs), "--iterations",
           str(args.iterations), "--transport", transport, "--out", str(out)]
    t = time.perf_counter()
    subprocess.run(cmd, cwd=tree, env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    return protocol_seconds(out), time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--iterations", type=int, default=500)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--baseline", default=BASELINE)
    ap.add_argument("--transports", default="http,inprocess,core", help="comma-separated, of http, inprocess, core")
    args = ap.parse_args()
    steps = 3 * args.runs * args.iterations
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "baseline"
        subprocess.run(["git", "worktree", "add", "--detach", str(base), args.baseline], cwd=REPO, check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            print(f"protocol: 3 instructors x {args.runs} runs x {args.iterations} steps = {steps} steps")
            for transport in args.transports.split(","):
                before = None
                if transport in BASELINE_TRANSPORTS:
                    before = run(base, transport, args, Path(tmp) / f"base-{transport}")
                now = run(REPO, transport, args, Path(tmp) / f"now-{transport}")
                target = TARGETS[transport] if steps == 7500 else TARGETS[transport] * steps / 7500
                line = (f"{transport:>9}: protocol {now[0]:6.1f} s now ({steps / now[0]:5.0f} steps/s; target < "
                        f"{target:.1f} s: {'met' if now[0] < target else 'NOT met'})")
                if before is not None:
                    line += (f", baseline {args.baseline} {before[0]:6.1f} s: {before[0] / now[0]:5.2f}x | whole "
                             f"command {now[1]:6.1f} s now, baseline {before[1]:6.1f} s: {before[1] / now[1]:5.2f}x")
                else:
                    line += f" | whole command {now[1]:6.1f} s now"
                print(line, flush=True)
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(base)], cwd=REPO, check=False)


if __name__ == "__main__":
    main()
