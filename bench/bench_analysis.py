"""``trustlab.analysis.analyze`` on a results folder: the previous figures beside the current ones.

The previous ``trustlab/analysis/figures.py`` is the one at git revision ``--baseline``
(default: the last one before the speed-up), loaded into a module of its own; each
analysis imports ``render_all`` from whichever of the two is installed as
``trustlab.analysis.figures`` for it, so both run in one process on the same folder. The
folder is PATH, or one made for the run in a temporary directory with ``trustlab
experiment --transport inprocess --runs 2 --iterations 100``.

Each round analyzes once with each (taking turns going first) into a fresh output folder,
after one untimed analysis each. Prints the median wall and CPU seconds of ``analyze``
and of its ``render_all`` (the figures), and the speed-ups.

    .venv/bin/python bench/bench_analysis.py [PATH] [--rounds 3] [--baseline 5c0dfbe]
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from types import ModuleType

from trustlab.analysis import figures as current
from trustlab.analysis.folder import analyze

ROOT = Path(__file__).resolve().parent.parent
MODULE = "trustlab/analysis/figures.py"
NAME = "trustlab.analysis.figures"
KEYS = ("wall", "cpu", "fig wall", "fig cpu")


def load_baseline(rev: str) -> ModuleType:
    """``MODULE`` as it was at git revision ``rev``, imported as a module of its own."""
    shown = subprocess.run(["git", "show", f"{rev}:{MODULE}"], cwd=ROOT, capture_output=True, text=True)
    if shown.returncode != 0:
        sys.exit(f"cannot read {MODULE} at {rev!r}: {shown.stderr.strip()}")
    name = "figures_baseline"
    with tempfile.NamedTemporaryFile("w", suffix=".py", delete=False) as f:
        f.write(shown.stdout)
    spec = importlib.util.spec_from_file_location(name, f.name)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    Path(f.name).unlink()
    return module


@contextlib.contextmanager
def installed(module: ModuleType, spent: list[tuple[float, float]]) -> Iterator[None]:
    """``module`` as ``trustlab.analysis.figures``, its ``render_all`` timed into ``spent`` (wall, CPU)."""
    render_all = module.render_all

    def timed(*args, **kwargs):
        wall, cpu = time.perf_counter(), time.process_time()
        try:
            return render_all(*args, **kwargs)
        finally:
            spent.append((time.perf_counter() - wall, time.process_time() - cpu))

    saved = sys.modules[NAME]
    sys.modules[NAME], module.render_all = module, timed
    try:
        yield
    finally:
        sys.modules[NAME], module.render_all = saved, render_all


def results_folder(path: str | None, scratch: Path) -> Path:
    if path is not None:
        return Path(path)
    out = scratch / "results"
    cmd = [sys.executable, "-m", "trustlab", "experiment", "--transport", "inprocess",
           "--runs", "2", "--iterations", "100", "--out", str(out)]  # fmt: skip
    print("making a results folder:", " ".join(cmd[1:]), flush=True)
    made = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if made.returncode != 0:
        sys.exit(f"trustlab experiment failed ({made.returncode}):\n{made.stderr[-2000:]}")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("path", nargs="?", help="results folder (default: one made for the run)")
    ap.add_argument("--rounds", type=int, default=3, help="timed analyses with each")
    ap.add_argument("--baseline", default="5c0dfbe", help="git revision of the previous figures.py")
    args = ap.parse_args()
    if args.rounds < 1:
        sys.exit("--rounds must be at least 1")

    impls = {f"previous ({args.baseline})": load_baseline(args.baseline), "current": current}
    with tempfile.TemporaryDirectory(prefix="bench_analysis_") as tmp:
        scratch = Path(tmp)
        results = results_folder(args.path, scratch)
        if not results.is_dir():
            sys.exit(f"{results}: no such folder")
        times: dict[str, dict[str, list[float]]] = {n: {k: [] for k in KEYS} for n in impls}
        for r in range(args.rounds + 1):  # round 0 warms both up, untimed
            order = list(impls.items())
            if r % 2:
                order.reverse()
            for name, module in order:
                figures: list[tuple[float, float]] = []
                out = scratch / f"out-{r}-{module.__name__}"
                with installed(module, figures):
                    wall, cpu = time.perf_counter(), time.process_time()
                    analyze(results, out)
                    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
                if r:
                    for key, value in zip(KEYS, (wall, cpu, *figures[0])):
                        times[name][key].append(value)
        pngs = sorted((scratch / f"out-{args.rounds}-{current.__name__}" / "figures").glob("*.png"))

    print(f"{results}: {len(pngs)} figures, {args.rounds} rounds, medians in seconds")
    print(f"{'figures.py':>20} {'analyze wall':>12} {'cpu':>6} {'render_all wall':>15} {'cpu':>6}")
    med = {n: {k: statistics.median(v) for k, v in t.items()} for n, t in times.items()}
    for name, m in med.items():
        print(f"{name:>20} {m['wall']:>12.2f} {m['cpu']:>6.2f} {m['fig wall']:>15.2f} {m['fig cpu']:>6.2f}")
    old, new = med.values()
    print(f"speed-up: analyze {old['wall'] / new['wall']:.1f}x (cpu {old['cpu'] / new['cpu']:.1f}x), "
          f"render_all {old['fig wall'] / new['fig wall']:.1f}x (cpu {old['fig cpu'] / new['fig cpu']:.1f}x)")


if __name__ == "__main__":
    main()
