"""The study's figures as PNG files (matplotlib's object API: headless, no global pyplot state).

Fig. 5 and 6 use the paper's colours: reliable red, less reliable green, random blue.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib
import matplotlib.image as mpimg
import numpy as np
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from trustlab.analysis.metrics import average_energy, greedy_policy, instructor_order, policy_cycles, running_mean
from trustlab.analysis.records import RunRecord

TD_WINDOW = 200
COLOURS = {"reliable": "tab:red", "less-reliable": "tab:green", "random": "tab:blue"}
_OTHER_COLOURS = ("tab:purple", "tab:orange", "tab:brown", "tab:pink", "tab:olive", "tab:cyan")
CYCLE_COLOURS = ("red", "darkorange", "magenta", "gold", "cyan")
PANELS_PER_ROW = 3
DPI = 110


def label(name: str) -> str:
    return {"less-reliable": "Less reliable"}.get(name, name.capitalize())


def colour(name: str, names: Sequence[str]) -> str:
    if name in COLOURS:
        return COLOURS[name]
    others = [n for n in names if n not in COLOURS]
    return _OTHER_COLOURS[others.index(name) % len(_OTHER_COLOURS)]


def render_all(
    runs: Mapping[str, Sequence[RunRecord]], out_dir: str | Path, *, scene_png: str | Path | None = None
) -> dict[str, Any]:
    """Write every figure into ``out_dir``; returns their paths by kind (and instructor)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    names = instructor_order(list(runs))
    runs = {n: sorted(runs[n], key=lambda r: r.run) for n in names}
    scene = _read_scene(scene_png)
    energy_norm = _energy_norm(runs)
    return {
        "cumulative": cumulative_runs(runs, out_dir / "cumulative_reward_runs.png"),
        "mean_cumulative": mean_cumulative(runs, out_dir / "fig5_mean_cumulative_reward.png"),
        "td_error": td_error(runs, out_dir / "fig6_td_error.png"),
        "energy": {n: energy_heatmaps(n, runs[n], out_dir / f"energy_{n}.png", energy_norm) for n in names},
        "q": {n: q_heatmaps(n, runs[n], out_dir / f"q_matrix_{n}.png") for n in names},
        "final_states": {n: final_states(n, runs[n], out_dir / f"final_states_{n}.png", scene) for n in names},
    }


def _save(fig: Figure, path: Path) -> Path:
    fig.savefig(path, dpi=DPI, bbox_inches="tight", pad_inches=0.15)
    return path


def _common(series: Sequence[np.ndarray]) -> np.ndarray:
    """Runs stacked over their common length (a stopped run may be shorter)."""
    n = min(len(s) for s in series)
    return np.stack([np.asarray(s[:n], dtype=np.float64) for s in series])


def cumulative_runs(runs: Mapping[str, Sequence[RunRecord]], path: Path) -> Path:
    names = list(runs)
    fig = Figure(figsize=(4.6 * len(names), 4.0), layout="constrained")
    axes = fig.subplots(1, len(names), sharey=True, squeeze=False)[0]
    for ax, name in zip(axes, names):
        c = colour(name, names)
        for r in runs[name]:
            ax.plot(np.arange(1, r.cumulative.size + 1), r.cumulative, lw=0.9, alpha=0.45, label=f"run {r.run + 1}")
        mean = _common([r.cumulative for r in runs[name]]).mean(axis=0)
        ax.plot(np.arange(1, mean.size + 1), mean, color=c, lw=2.6, label="mean")
        ax.set_title(f"{label(name)} instructor ({len(runs[name])} runs)")
        ax.set_xlabel("iteration step")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper left")
    axes[0].set_ylabel("cumulative reward")
    fig.suptitle("Cumulative reward of each run and their mean")
    return _save(fig, path)


def mean_cumulative(runs: Mapping[str, Sequence[RunRecord]], path: Path) -> Path:
    names = list(runs)
    fig = Figure(figsize=(7.5, 4.8), layout="constrained")
    ax = fig.subplots()
    for name in names:
        mean = _common([r.cumulative for r in runs[name]]).mean(axis=0)
        ax.plot(np.arange(1, mean.size + 1), mean, color=colour(name, names), lw=2, label=f"{label(name)}")
    ax.set_xlabel("iteration step")
    ax.set_ylabel("mean cumulative reward over runs")
    ax.set_title("Mean cumulative reward per instructor (Fig. 5)")
    ax.grid(alpha=0.3)
    ax.legend(title="instructor")
    return _save(fig, path)


def td_error(runs: Mapping[str, Sequence[RunRecord]], path: Path) -> Path:
    names = list(runs)
    fig = Figure(figsize=(7.5, 4.8), layout="constrained")
    ax = fig.subplots()
    window = TD_WINDOW
    for name in names:
        mean = _common([r.td_errors for r in runs[name]]).mean(axis=0)
        window = min(TD_WINDOW, mean.size)
        smooth = running_mean(mean, window)
        ax.plot(np.arange(window, mean.size + 1), smooth, color=colour(name, names), lw=2, label=label(name))
    ax.axhline(0.0, color="black", lw=0.8, alpha=0.6)
    ax.set_xlabel(f"iteration step (end of a {window}-step window)")
    ax.set_ylabel("TD error, mean over runs")
    ax.set_title(f"TD error per instructor, running mean over {window} steps (Fig. 6)")
    ax.grid(alpha=0.3)
    ax.legend(title="instructor")
    return _save(fig, path)


def _panels(n: int, panel_w: float, panel_h: float, extra_w: float = 0.0) -> tuple[Figure, list]:
    cols = min(n, PANELS_PER_ROW)
    rows = math.ceil(n / cols)
    fig = Figure(figsize=(panel_w * cols + extra_w, panel_h * rows + 0.6), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False).ravel().tolist()
    for ax in axes[n:]:
        ax.set_visible(False)
    return fig, axes[:n]


def _energy_norm(runs: Mapping[str, Sequence[RunRecord]]) -> Normalize:
    """One colour scale for every instructor, so the heatmaps compare across figures."""
    values = np.concatenate([average_energy(r.energy_total, r.visits) for recs in runs.values() for r in recs])
    finite = values[np.isfinite(values)]
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    return Normalize(vmin=lo, vmax=hi if hi > lo else lo + 1.0)


def energy_heatmaps(name: str, runs: Sequence[RunRecord], path: Path, norm: Normalize) -> Path:
    fig, axes = _panels(len(runs), 3.3, 2.9, extra_w=0.9)
    cmap = matplotlib.colormaps["magma_r"].with_extremes(bad="lightgrey")
    image = None
    for ax, r in zip(axes, runs):
        avg = average_energy(r.energy_total, r.visits)
        grid = avg.reshape(r.rows, r.cols)
        image = ax.imshow(np.ma.masked_invalid(grid), cmap=cmap, norm=norm)
        stored = set(r.stored_cells)
        for s, e in enumerate(avg):
            y, x = divmod(s, r.cols)
            dark = np.isfinite(e) and norm(e) > 0.55
            ink = "white" if dark else "black"
            name_s = f"{s}{'*' if s in stored else ''}"
            ax.text(x - 0.42, y - 0.3, name_s, fontsize=7, color=ink, ha="left", va="center")
            value = f"{e:.0f}" if np.isfinite(e) else "n/a"
            ax.text(x, y + 0.12, value, fontsize=8, color=ink, ha="center", va="center")
        ax.set_title(f"run {r.run + 1}", fontsize=10)
        ax.set_xticks([])
        ax.set_yticks([])
    fig.colorbar(image, ax=axes, shrink=0.85, label="mean energy (bits flipped per perception)")
    never = " grey n/a = never perceived;" if any((r.visits == 0).any() for r in runs) else ""
    fig.suptitle(
        f"{label(name)} instructor: mean energy per state\n"
        f"(cell = state, * = stored pattern;{never} darker = more energy)"
    )
    return _save(fig, path)


def q_heatmaps(name: str, runs: Sequence[RunRecord], path: Path) -> Path:
    fig, axes = _panels(len(runs), 3.4, 3.4, extra_w=0.9)
    values = np.concatenate([r.q.ravel() for r in runs])
    norm = Normalize(vmin=float(values.min()), vmax=float(values.max()))
    image = None
    for ax, r in zip(axes, runs):
        n = r.n_states
        image = ax.imshow(r.q, cmap="Blues", norm=norm)
        for s, a in enumerate(greedy_policy(r.q)):
            ax.add_patch(Rectangle((a - 0.5, s - 0.5), 1, 1, fill=False, edgecolor="red", lw=1.2))
            ax.plot(a, s, "o", color="red", ms=2.2)
        ticks = np.arange(0, n, 2 if n > 10 else 1)
        ax.set_xticks(ticks)
        ax.set_yticks(ticks)
        ax.tick_params(labelsize=7)
        ax.set_xlabel("action (next state)", fontsize=8)
        ax.set_ylabel("state", fontsize=8)
        ax.set_title(f"run {r.run + 1}", fontsize=10)
    fig.colorbar(image, ax=axes, shrink=0.85, label="Q(state, action)")
    fig.suptitle(
        f"{label(name)} instructor: final Q matrix\n(greedy action of each state in red; darker = more valuable)"
    )
    return _save(fig, path)


def final_states(name: str, runs: Sequence[RunRecord], path: Path, scene: np.ndarray | None) -> Path:
    rows, cols = runs[0].rows, runs[0].cols
    fig, axes = _panels(len(runs), 3.4, 3.4 * rows / cols + 0.7)
    for ax, r in zip(axes, runs):
        stored = set(r.stored_cells)
        if scene is not None:
            # the screen's grid is evenly divided into cells; a gray PNG reads as a 2-D array
            ax.imshow(scene, extent=(0, cols, rows, 0), cmap="gray", vmin=0.0, vmax=1.0, interpolation="antialiased")
        else:
            ax.set_xlim(0, cols)
            ax.set_ylim(rows, 0)
            for s in range(r.n_states):
                y, x = divmod(s, cols)
                ax.add_patch(Rectangle((x, y), 1, 1, facecolor="#cfe3f5" if s in stored else "white", edgecolor="grey"))
                ax.text(x + 0.5, y + 0.5, f"{s}{'*' if s in stored else ''}", ha="center", va="center", fontsize=10)
        cycles = policy_cycles(greedy_policy(r.q))
        for i, cycle in enumerate(cycles):
            c = CYCLE_COLOURS[i % len(CYCLE_COLOURS)]
            centres = [(s % cols + 0.5, s // cols + 0.5) for s in cycle]
            for s in cycle:
                corner = (s % cols + 0.06, s // cols + 0.06)
                ax.add_patch(Rectangle(corner, 0.88, 0.88, fill=False, edgecolor=c, lw=2.4))
            if len(cycle) == 1:
                x, y = centres[0]
                ax.text(x + 0.27, y - 0.22, "⟲", color=c, fontsize=15, ha="center", va="center", fontweight="bold")
                continue
            for (x0, y0), (x1, y1) in zip(centres, centres[1:] + centres[:1]):
                ax.annotate("", xy=(x1, y1), xytext=(x0, y0), arrowprops={
                    "arrowstyle": "-|>", "color": c, "lw": 1.4, "shrinkA": 12, "shrinkB": 12,
                    "connectionstyle": "arc3,rad=0.15"})  # fmt: skip
        ax.set_title(f"run {r.run + 1}\n{cycle_text(cycles, stored)}", fontsize=9)
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_aspect("equal")
    fig.suptitle(
        f"{label(name)} instructor: final states of the greedy policy\n"
        "(arrows = greedy moves along a cycle, one colour per cycle; * = stored pattern; ⟲ = self-loop)"
    )
    return _save(fig, path)


def cycle_text(cycles: Sequence[Sequence[int]], stored: set[int] | Sequence[int]) -> str:
    """``0* → 12 → 0*; 7 ⟲``: each cycle closed on its first state, self-loops marked."""
    stored = set(stored)

    def cell(s: int) -> str:
        return f"{s}*" if s in stored else str(s)

    return "; ".join(
        f"{cell(c[0])} ⟲" if len(c) == 1 else " → ".join(cell(s) for s in [*c, c[0]]) for c in cycles
    )


def _read_scene(path: str | Path | None) -> np.ndarray | None:
    if path is None or not Path(path).is_file():
        return None
    return mpimg.imread(str(path))
