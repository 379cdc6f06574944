"""The study's full protocol (3 instructors x 5 runs x 500 steps) as a whole command: the wall
time of `trustlab experiment` from start to exit beside the protocol's own, for each way of
running it, side by side in one run.

Modes (``--transports``, comma-separated):

- ``http-running``: over HTTP against services already running (`trustlab up`, started by this
  benchmark on free ports before the timings: what a user who keeps the services up waits for);
- ``http``: over HTTP, the command starting the services itself (``make experiment``: nothing runs);
- ``inprocess``: the services' apps in the command's processes (``--transport inprocess``);
- ``core``: their core modules in the command's processes (``--transport core``).

Each timing runs `trustlab experiment` in a fresh process, as the console script `trustlab` runs it
(a script that calls the entry the tree declares, :func:`console_script`), with the tree's defaults
(in-process and core: its default workers). The protocol is read from the agent's database (its
experiment's first session created to its last step written: what the protocol targets are about);
the whole command is the process' wall time, and the rest the difference. Where the rest goes is
read from outside the command: the time of its first line (start-up: imports), of the line
announcing the services started (``http``), the protocol's bounds, and after its last step, the
times the run records, summary.json, the last figure and report.md were written, then the exit.

``--baseline REV`` times another tree too (checked out into a temporary git worktree and run with
the same virtual environment), the two alternated within each round (the order flipped from one
round to the next) so that both see the same machine; ``--rounds N`` repeats everything and prints
medians (and the range). A tree without ``--transport core`` has no core figure.

Before each command the benchmark reads the machine's pace on one core (:func:`machine_pace`: a
fixed pure-Python loop, and 200 steps of this tree's core as ``bench_step.py`` times them) and
prints it beside the command: on a shared host the same work's time drifts from minute to minute
and from one machine to the next, and a bar missed at a slow pace is read against that, not against
the code (the trees alternate, so both see the same paces). The core step is the yardstick of the
work itself: the loop tells the interpreter's speed only.

    .venv/bin/python bench/bench_protocol.py [--transports http-running,http,inprocess,core] [--rounds 3]
        [--baseline REV] [--iterations 500] [--runs 5]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import signal
import sqlite3
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from workload import free_port  # bench/ is on the path when run as a script

REPO = Path(__file__).resolve().parents[1]
MODES = ("http-running", "http", "inprocess", "core")
#: the whole command's targets on the idle 2-core machine, for the full protocol (seconds)
TARGETS = {"http-running": 20.0, "http": 25.0, "core": 6.0}
#: the protocol's own figures on the idle machine before the whole command was worked on (seconds)
PROTOCOL_BEFORE = {"http-running": 21.7, "http": 21.7, "inprocess": 12.1, "core": 3.5}
SERVICES = ("memory", "instructors", "screen", "agent")


def console_script(tree: Path) -> str:
    """The command as a user runs it: the console script pip writes for ``trustlab`` from the entry
    the tree declares (pyproject.toml), run as a script (not ``-m``: spawned children treat the two
    differently), the tree's package from PYTHONPATH."""
    entry = re.search(r'^trustlab\s*=\s*"([\w.]+):(\w+)"', (tree / "pyproject.toml").read_text(), re.MULTILINE)
    if entry is None:
        raise SystemExit(f"{tree / 'pyproject.toml'}: no `trustlab` console script declared")
    module, function = entry.groups()
    return f"import sys\nfrom {module} import {function}\nif __name__ == '__main__':\n    sys.exit({function}())\n"


#: what the command prints once the services it started answer
POSTED = "experiment "
LAUNCHING = "no services answer"


@dataclass(frozen=True)
class Pace:
    """The machine's speed this minute, read on one core in this process: a fixed pure-Python loop
    (best of 3) and the median of 200 steps of this tree's core (``bench_step``'s), which both trees'
    rounds share as their yardstick."""

    python: float  #: seconds of the loop
    step: float  #: milliseconds of a core step

    def __str__(self) -> str:
        return f"pace {self.python:.3f} s / {self.step:.3f} ms a core step"


@dataclass
class Timing:
    """One command: its wall time and, in seconds from its start, when each part ended."""

    wall: float
    first_line: float
    protocol: tuple[float, float]  #: first session created, last step written
    launched: tuple[float, float] | None  #: services started by the command: asked, answering
    written: dict[str, float] = field(default_factory=dict)  #: runs, summary, figures, report
    pace: Pace | None = None  #: the machine's pace just before it

    @property
    def protocol_seconds(self) -> float:
        return self.protocol[1] - self.protocol[0]


def machine_pace() -> Pace:
    """A :class:`Pace` read now (about 0.4 s; the first also loads the core, about 1.5 s)."""
    import asyncio

    import bench_step  # only here: the bench's own timings need none of the tree

    python = float("inf")
    for _ in range(3):
        start = time.perf_counter()
        sum(range(3_000_000))
        python = min(python, time.perf_counter() - start)
    return Pace(python, asyncio.run(bench_step.core(200))["whole step"] * 1e3)


def protocol_span(dbs: list[Path], experiments: set[str] | None) -> tuple[float, float]:
    """(first session created, last session updated) of the experiments (None: every one), epoch."""
    spans = []
    for db in dbs:
        with contextlib.closing(sqlite3.connect(db)) as con:
            rows = con.execute("SELECT experiment_id, created, updated FROM sessions").fetchall()
        spans += [(c, u) for e, c, u in rows if experiments is None or e in experiments]
    return min(c for c, _ in spans), max(u for _, u in spans)


def experiment_ids(out: Path) -> set[str]:
    note = json.loads((out / "experiment.json").read_text())
    return set(note.get("ids") or [note["id"]])


def urls_env() -> dict[str, str]:
    return {f"TRUSTLAB_{n.upper()}_URL": f"http://127.0.0.1:{free_port()}" for n in SERVICES}


class Tree:
    """A source tree to time: its environment, and its running services for ``http-running``."""

    def __init__(self, path: Path, label: str, tmp: Path, before: tuple[str, ...] = ()) -> None:
        """``before``: folders put before the tree on PYTHONPATH."""
        self.path, self.label, self.tmp = path, label, tmp
        self.env = os.environ | {"PYTHONPATH": os.pathsep.join([*before, str(path)]), "PYTHONUNBUFFERED": "1"}
        self.up: subprocess.Popen | None = None
        self.up_env: dict[str, str] = {}
        self.up_db = tmp / f"{label}-up-agent.sqlite"

    def warm(self) -> None:
        """One tiny experiment on the core, untimed: a fresh checkout compiles its kernels into its
        cache on the first use (~10 s), which no timing should include."""
        transport = "core" if self.has_core() else "inprocess"
        subprocess.run([sys.executable, "-m", "trustlab", "experiment", "--transport", transport, "--runs", "1",
                        "--iterations", "2", "--out", str(self.tmp / f"{self.label}-warm")],
                       cwd=self.path, env=self.env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)

    def has_core(self) -> bool:
        return "core" in (self.path / "trustlab" / "experiment.py").read_text()

    def start_services(self) -> None:
        """`trustlab up` on free ports, until it says the services are up."""
        self.up_env = self.env | urls_env() | {"TRUSTLAB_AGENT_DB": str(self.up_db)}
        self.up = subprocess.Popen([sys.executable, "-m", "trustlab", "up"], cwd=self.path, env=self.up_env,
                                   stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                   start_new_session=True)
        lines = []
        for line in self.up.stdout:
            lines.append(line)
            if "Ctrl-C stops them all" in line:
                return
        raise RuntimeError(f"`trustlab up` in {self.path} did not start:\n{''.join(lines[-20:])}")

    def stop_services(self) -> None:
        if self.up is not None and self.up.poll() is None:
            os.killpg(self.up.pid, signal.SIGINT)
            self.up.wait(timeout=60)

    def run(self, mode: str, args, out: Path) -> Timing:
        env = self.up_env if mode == "http-running" else self.env | urls_env()
        transport = "http" if mode.startswith("http") else mode
        script = self.tmp / f"{self.label}-trustlab-script.py"
        if not script.exists():
            script.write_text(console_script(self.path))
        cmd = [sys.executable, str(script), "experiment", "--runs", str(args.runs), "--iterations",
               str(args.iterations), "--transport", transport, "--seed", str(getattr(args, "seed", 1)),
               "--out", str(out)]
        lines: list[tuple[float, str]] = []
        t0 = time.time()
        proc = subprocess.Popen(cmd, cwd=self.path, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                text=True)
        for line in proc.stdout:
            lines.append((time.time() - t0, line))
        if proc.wait() != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed:\n" + "".join(line for _, line in lines[-30:]))
        wall = time.time() - t0
        dbs = [self.up_db] if mode == "http-running" else sorted(out.glob("agent*.sqlite"))
        first, last = protocol_span(dbs, experiment_ids(out) if mode == "http-running" else None)
        asked = next((t for t, line in lines if line.startswith(LAUNCHING)), None)
        posted = next((t for t, line in lines if line.startswith(POSTED)), None)
        written = {}
        for name, pattern in (("runs", "runs/*/*.json"), ("summary", "summary.json"), ("figures", "figures/*.png"),
                              ("report", "report.md")):
            times = [p.stat().st_mtime for p in out.glob(pattern)]
            if times:
                written[name] = max(times) - t0
        return Timing(wall=wall, first_line=lines[0][0] if lines else wall, protocol=(first - t0, last - t0),
                      launched=(asked, posted) if asked is not None and posted is not None else None,
                      written=written)


def run(tree: Path, transport: str, args, out: Path, path: tuple[str, ...] = ()) -> tuple[float, float]:
    """(protocol seconds, whole command seconds) of one `trustlab experiment` in ``tree`` (over http:
    the services started by the command); ``path``: folders put before the tree on PYTHONPATH."""
    timing = Tree(tree, out.name, out.parent, before=path).run(transport, args, out)
    return timing.protocol_seconds, timing.wall


def median(values: list[float], digits: int = 1) -> str:
    """The median, with the range when there is more than one value."""
    if not values:
        return "-"
    if len(values) == 1:
        return f"{values[0]:.{digits}f}"
    return f"{statistics.median(values):.{digits}f} ({min(values):.{digits}f}-{max(values):.{digits}f})"


def report(mode: str, label: str, timings: list[Timing], steps: int) -> list[str]:
    whole = [t.wall for t in timings]
    proto = [t.protocol_seconds for t in timings]
    ratio = [t.wall / t.protocol_seconds for t in timings]
    rest = [t.wall - t.protocol_seconds for t in timings]
    lines = [f"{mode:>12} {label:>8}: whole command {median(whole)} s, protocol {median(proto)} s "
             f"({steps / statistics.median(proto):.0f} steps/s), the rest {median(rest)} s, "
             f"whole / protocol {median(ratio)}"]
    paces = [t.pace for t in timings if t.pace is not None]
    if paces:
        lines[0] += (f", the machine's pace {median([p.python for p in paces], 3)} s / "
                     f"{median([p.step for p in paces], 3)} ms a core step")
    before = [t.protocol[0] for t in timings]
    parts = [f"first line {median([t.first_line for t in timings])}"]
    launched = [t.launched[1] - t.launched[0] for t in timings if t.launched]
    if launched:
        parts.append(f"services started {median(launched)}")
    parts.append(f"protocol begins {median(before)}")
    after = []
    for name in ("runs", "summary", "figures", "report"):
        gaps = [t.written[name] - t.protocol[1] for t in timings if name in t.written]
        if gaps:
            after.append(f"{name} +{median(gaps)}")
    after.append(f"exit +{median([t.wall - t.protocol[1] for t in timings])}")
    lines.append(f"{'':>22}  before the protocol: {', '.join(parts)} s; after its last step: {', '.join(after)} s")
    return lines


def verdict(mode: str, whole: float, proto: float) -> str:
    """The full protocol's figures against the targets and against the protocol's figures before."""
    notes = []
    if mode in TARGETS:
        notes.append(f"whole command target < {TARGETS[mode]:.1f} s: {'met' if whole < TARGETS[mode] else 'NOT met'}")
    if mode in PROTOCOL_BEFORE:
        notes.append(f"protocol {PROTOCOL_BEFORE[mode]:.1f} s before: {PROTOCOL_BEFORE[mode] / proto:.2f}x")
    return f"{'':>22}  " + "; ".join(notes)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--transports", default=",".join(MODES), help=f"comma-separated, of {', '.join(MODES)}")
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--baseline", default=None, help="a git revision to time beside this tree")
    ap.add_argument("--iterations", type=int, default=500)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    modes = [m for m in args.transports.split(",") if m]
    unknown = set(modes) - set(MODES)
    if unknown:
        ap.error(f"unknown mode(s) {', '.join(sorted(unknown))}: choose from {', '.join(MODES)}")
    steps = 3 * args.runs * args.iterations
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        trees = [Tree(REPO, "now", tmp)]
        if args.baseline:
            base = tmp / "baseline"
            subprocess.run(["git", "worktree", "add", "--detach", str(base), args.baseline], cwd=REPO, check=True,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            trees.append(Tree(base, args.baseline[:10], tmp))
        timings: dict[tuple[str, str], list[Timing]] = {}
        try:
            for tree in trees:
                tree.warm()
                if "http-running" in modes:
                    tree.start_services()
            print(f"protocol: 3 instructors x {args.runs} runs x {args.iterations} steps = {steps} steps; "
                  f"{args.rounds} round(s)", flush=True)
            for r in range(args.rounds):
                for mode in modes:
                    order = trees if r % 2 == 0 else trees[::-1]
                    for tree in order:
                        if mode == "core" and not tree.has_core():
                            continue
                        out = tmp / f"{tree.label}-{mode}-{r}"
                        pace = machine_pace()
                        t = tree.run(mode, args, out)
                        t.pace = pace
                        timings.setdefault((mode, tree.label), []).append(t)
                        print(f"  round {r + 1} {mode:>12} {tree.label:>8}: whole command {t.wall:6.1f} s, "
                              f"protocol {t.protocol_seconds:6.1f} s, the rest {t.wall - t.protocol_seconds:5.1f} s "
                              f"({pace})", flush=True)
        finally:
            for tree in trees:
                tree.stop_services()
            if args.baseline:
                subprocess.run(["git", "worktree", "remove", "--force", str(tmp / "baseline")], cwd=REPO,
                               check=False)
        print()
        for mode in modes:
            for tree in trees:
                got = timings.get((mode, tree.label))
                if not got:
                    continue
                print("\n".join(report(mode, tree.label, got, steps)))
                if tree is trees[0] and steps == 7500:
                    print(verdict(mode, statistics.median(t.wall for t in got),
                                  statistics.median(t.protocol_seconds for t in got)))
            if len(trees) == 2 and all((mode, t.label) in timings for t in trees):
                now, base = (statistics.median(t.wall for t in timings[(mode, tr.label)]) for tr in trees)
                pnow, pbase = (statistics.median(t.protocol_seconds for t in timings[(mode, tr.label)])
                               for tr in trees)
                rnow, rbase = (statistics.median(t.wall - t.protocol_seconds for t in timings[(mode, tr.label)])
                               for tr in trees)
                print(f"{'':>22}  {trees[1].label} / now: whole command {base / now:.2f}x, "
                      f"protocol {pbase / pnow:.2f}x, the rest {rbase / rnow:.2f}x")


if __name__ == "__main__":
    main()
