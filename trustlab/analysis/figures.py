"""The study's figures as PNG files (matplotlib's object API: headless, no global pyplot state).

Fig. 5 and 6 use the paper's colours: reliable red, less reliable green, random blue.

Every figure is laid out up front, in inches (``_grid``), rather than by a layout engine
or ``bbox_inches="tight"``: either makes ``savefig`` draw the figure twice and measure
every text in between, which was most of the time spent here. Marks repeated per cell
(the greedy actions, the grid of a plain scene, the cycle frames) are one collection per
panel, and the scene under the final states is reduced once to the size it is shown at.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib
import matplotlib.image as mpimg
import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import PolyCollection
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.patches import FancyArrowPatch
from PIL import Image

from trustlab.analysis.metrics import average_energy, greedy_policy, instructor_order, policy_cycles, running_mean
from trustlab.analysis.records import RunRecord

TD_WINDOW = 200
COLOURS = {"reliable": "tab:red", "less-reliable": "tab:green", "random": "tab:blue"}
_OTHER_COLOURS = ("tab:purple", "tab:orange", "tab:brown", "tab:pink", "tab:olive", "tab:cyan")
CYCLE_COLOURS = ("red", "darkorange", "magenta", "gold", "cyan")
PANELS_PER_ROW = 3
DPI = 110
#: inches: the colorbar's distance from the panels and its width
COLORBAR_GAP, COLORBAR_W = 0.35, 0.18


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
    # zlib level 3 instead of 6: a third less time encoding, files about 5% larger
    fig.savefig(path, dpi=DPI, pil_kwargs={"compress_level": 3})
    return path


def _grid(
    n: int,
    panel: tuple[float, float],
    *,
    top: float,
    gaps: tuple[float, float],
    left: float = 0.15,
    bottom: float = 0.15,
    right: float = 0.15,
    per_row: int = PANELS_PER_ROW,
    colorbar: bool = False,
) -> tuple[Figure, list[Axes], Axes | None]:
    """A figure of ``n`` axes of ``panel`` (w, h) inches, ``per_row`` a row, and the colorbar's axes.

    ``top``, ``left``, ``bottom`` and ``right`` are the margins and ``gaps`` the (horizontal,
    vertical) space between panels, in inches: room for the titles, labels and tick labels.
    """
    (w, h), (wgap, hgap) = panel, gaps
    cols = min(n, per_row)
    rows = math.ceil(n / cols)
    grid_w, grid_h = cols * w + (cols - 1) * wgap, rows * h + (rows - 1) * hgap
    width = left + grid_w + (COLORBAR_GAP + COLORBAR_W if colorbar else 0.0) + right
    height = top + grid_h + bottom

    def place(x: float, y: float, dx: float, dy: float) -> tuple[float, float, float, float]:
        """Inches from the top left corner -> figure fractions from the bottom left."""
        return x / width, 1 - (y + dy) / height, dx / width, dy / height

    fig = Figure(figsize=(width, height), dpi=DPI)
    axes = [
        fig.add_axes(place(left + c * (w + wgap), top + r * (h + hgap), w, h))
        for r, c in (divmod(i, cols) for i in range(n))
    ]
    cax = fig.add_axes(place(left + grid_w + COLORBAR_GAP, top + 0.075 * grid_h, COLORBAR_W, 0.85 * grid_h)) if colorbar else None
    return fig, axes, cax


def _title(ax: Axes, text: str, **kwargs: Any) -> None:
    """An axes title at the axes' top: given ``y``, matplotlib does not measure the ticks to place it."""
    ax.set_title(text, y=1.0, **kwargs)


def _bare(ax: Axes) -> None:
    """No ticks (the axis not drawn at all), the frame kept."""
    ax.xaxis.set_visible(False)
    ax.yaxis.set_visible(False)


def _suptitle(fig: Figure, text: str) -> None:
    fig.suptitle(text, y=1 - 0.1 / fig.get_figheight())


def _common(series: Sequence[np.ndarray]) -> np.ndarray:
    """Runs stacked over their common length (a stopped run may be shorter)."""
    n = min(len(s) for s in series)
    return np.stack([np.asarray(s[:n], dtype=np.float64) for s in series])


def cumulative_runs(runs: Mapping[str, Sequence[RunRecord]], path: Path) -> Path:
    names = list(runs)
    fig, axes, _ = _grid(
        len(names), (4.3, 3.0), top=0.7, gaps=(0.18, 0.0), left=0.8, bottom=0.55, per_row=len(names)
    )
    for ax, name in zip(axes, names):
        c = colour(name, names)
        for r in runs[name]:
            ax.plot(np.arange(1, r.cumulative.size + 1), r.cumulative, lw=0.9, alpha=0.45, label=f"run {r.run + 1}")
        mean = _common([r.cumulative for r in runs[name]]).mean(axis=0)
        ax.plot(np.arange(1, mean.size + 1), mean, color=c, lw=2.6, label="mean")
        _title(ax, f"{label(name)} instructor ({len(runs[name])} runs)")
        ax.set_xlabel("iteration step")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper left")
    for ax in axes[1:]:
        ax.sharey(axes[0])
        ax.tick_params(labelleft=False)
    axes[0].set_ylabel("cumulative reward")
    _suptitle(fig, "Cumulative reward of each run and their mean")
    return _save(fig, path)


def _line_figure() -> tuple[Figure, Axes]:
    """Fig. 5 and 6: one axes."""
    fig, (ax,), _ = _grid(1, (6.6, 4.05), top=0.35, gaps=(0.0, 0.0), left=0.9, bottom=0.55, right=0.2)
    return fig, ax


def mean_cumulative(runs: Mapping[str, Sequence[RunRecord]], path: Path) -> Path:
    names = list(runs)
    fig, ax = _line_figure()
    for name in names:
        mean = _common([r.cumulative for r in runs[name]]).mean(axis=0)
        ax.plot(np.arange(1, mean.size + 1), mean, color=colour(name, names), lw=2, label=f"{label(name)}")
    ax.set_xlabel("iteration step")
    ax.set_ylabel("mean cumulative reward over runs")
    _title(ax, "Mean cumulative reward per instructor (Fig. 5)")
    ax.grid(alpha=0.3)
    ax.legend(title="instructor")
    return _save(fig, path)


def td_error(runs: Mapping[str, Sequence[RunRecord]], path: Path) -> Path:
    names = list(runs)
    fig, ax = _line_figure()
    window = TD_WINDOW
    for name in names:
        mean = _common([r.td_errors for r in runs[name]]).mean(axis=0)
        window = min(TD_WINDOW, mean.size)
        smooth = running_mean(mean, window)
        ax.plot(np.arange(window, mean.size + 1), smooth, color=colour(name, names), lw=2, label=label(name))
    ax.axhline(0.0, color="black", lw=0.8, alpha=0.6)
    ax.set_xlabel(f"iteration step (end of a {window}-step window)")
    ax.set_ylabel("TD error, mean over runs")
    _title(ax, f"TD error per instructor, running mean over {window} steps (Fig. 6)")
    ax.grid(alpha=0.3)
    ax.legend(title="instructor")
    return _save(fig, path)


def _energy_norm(runs: Mapping[str, Sequence[RunRecord]]) -> Normalize:
    """One colour scale for every instructor, so the heatmaps compare across figures."""
    values = np.concatenate([average_energy(r.energy_total, r.visits) for recs in runs.values() for r in recs])
    finite = values[np.isfinite(values)]
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    return Normalize(vmin=lo, vmax=hi if hi > lo else lo + 1.0)


def _squares(x: np.ndarray, y: np.ndarray, size: float) -> np.ndarray:
    """The corners (k, 4, 2) of squares of side ``size`` with top left corners at (x, y)."""
    corners = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]) * size
    return np.stack([x, y], axis=-1)[:, None, :].astype(np.float64) + corners


def energy_heatmaps(name: str, runs: Sequence[RunRecord], path: Path, norm: Normalize) -> Path:
    w = 3.05
    fig, axes, cax = _grid(
        len(runs), (w, w * runs[0].rows / runs[0].cols), top=0.8, gaps=(0.12, 0.4), right=0.9, colorbar=True
    )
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
        _title(ax, f"run {r.run + 1}", fontsize=10)
        _bare(ax)
    fig.colorbar(image, cax=cax, label="mean energy (bits flipped per perception)")
    never = " grey n/a = never perceived;" if any((r.visits == 0).any() for r in runs) else ""
    _suptitle(
        fig,
        f"{label(name)} instructor: mean energy per state\n"
        f"(cell = state, * = stored pattern;{never} darker = more energy)",
    )
    return _save(fig, path)


def q_heatmaps(name: str, runs: Sequence[RunRecord], path: Path) -> Path:
    fig, axes, cax = _grid(
        len(runs), (2.75, 2.75), top=0.8, gaps=(0.6, 0.7), left=0.55, bottom=0.5, right=0.9, colorbar=True
    )
    values = np.concatenate([r.q.ravel() for r in runs])
    norm = Normalize(vmin=float(values.min()), vmax=float(values.max()))
    image = None
    for ax, r in zip(axes, runs):
        n = r.n_states
        image = ax.imshow(r.q, cmap="Blues", norm=norm)
        actions, states = greedy_policy(r.q), np.arange(n)
        boxes = PolyCollection(
            _squares(actions - 0.5, states - 0.5, 1.0), facecolors="none", edgecolors="red", linewidths=1.2
        )
        boxes.set_joinstyle("miter")
        ax.add_collection(boxes, autolim=False)
        ax.plot(actions, states, "o", ls="none", color="red", ms=2.2)
        ticks = np.arange(0, n, 2 if n > 10 else 1)
        ax.set_xticks(ticks)
        ax.set_yticks(ticks)
        ax.tick_params(labelsize=7)
        ax.set_xlabel("action (next state)", fontsize=8)
        ax.set_ylabel("state", fontsize=8)
        _title(ax, f"run {r.run + 1}", fontsize=10)
    fig.colorbar(image, cax=cax, label="Q(state, action)")
    _suptitle(
        fig, f"{label(name)} instructor: final Q matrix\n(greedy action of each state in red; darker = more valuable)"
    )
    return _save(fig, path)


def final_states(name: str, runs: Sequence[RunRecord], path: Path, scene: np.ndarray | None) -> Path:
    rows, cols = runs[0].rows, runs[0].cols
    w = 3.3
    h = w * rows / cols
    fig, axes, _ = _grid(len(runs), (w, h), top=1.05, gaps=(0.12, 0.55))
    if scene is not None:
        # the screen's grid is evenly divided into cells; reduced once to the panel's size in pixels, shown 1:1
        scene = _resized(scene, round(w * DPI), round(h * DPI))
    for ax, r in zip(axes, runs):
        stored = set(r.stored_cells)
        ax.set_xlim(0, cols)
        ax.set_ylim(rows, 0)
        if scene is not None:
            ax.imshow(scene, extent=(0, cols, rows, 0), interpolation="nearest")
        else:
            ys, xs = np.divmod(np.arange(r.n_states), cols)
            faces = ["#cfe3f5" if s in stored else "white" for s in range(r.n_states)]
            ax.add_collection(PolyCollection(_squares(xs, ys, 1.0), facecolors=faces, edgecolors="grey"))
            for s in range(r.n_states):
                y, x = divmod(s, cols)
                ax.text(x + 0.5, y + 0.5, f"{s}{'*' if s in stored else ''}", ha="center", va="center", fontsize=10)
        cycles = policy_cycles(greedy_policy(r.q))
        _draw_cycles(ax, cycles, cols)
        _title(ax, f"run {r.run + 1}\n{cycle_text(cycles, stored)}", fontsize=9)
        _bare(ax)
        ax.set_aspect("equal")
    _suptitle(
        fig,
        f"{label(name)} instructor: final states of the greedy policy\n"
        "(arrows = greedy moves along a cycle, one colour per cycle; * = stored pattern; ⟲ = self-loop)",
    )
    return _save(fig, path)


def _draw_cycles(ax: Axes, cycles: Sequence[Sequence[int]], cols: int) -> None:
    """A frame round every state of a cycle, one colour per cycle; arrows along it, ⟲ on a self-loop."""
    if not cycles:
        return
    colours = [CYCLE_COLOURS[i % len(CYCLE_COLOURS)] for i, cycle in enumerate(cycles) for _ in cycle]
    states = np.array([s for cycle in cycles for s in cycle])
    ys, xs = np.divmod(states, cols)
    frames = PolyCollection(_squares(xs + 0.06, ys + 0.06, 0.88), facecolors="none", edgecolors=colours, linewidths=2.4)
    frames.set_joinstyle("miter")
    ax.add_collection(frames, autolim=False)
    for i, cycle in enumerate(cycles):
        c = CYCLE_COLOURS[i % len(CYCLE_COLOURS)]
        centres = [(s % cols + 0.5, s // cols + 0.5) for s in cycle]
        if len(cycle) == 1:
            x, y = centres[0]
            ax.text(x + 0.27, y - 0.22, "⟲", color=c, fontsize=15, ha="center", va="center", fontweight="bold")
            continue
        for start, end in zip(centres, centres[1:] + centres[:1]):
            # as ax.annotate("", xy=end, xytext=start, arrowprops=...) draws it, without the empty text
            ax.add_patch(FancyArrowPatch(
                start, end, arrowstyle="-|>", color=c, lw=1.4, shrinkA=12, shrinkB=12, mutation_scale=10,
                connectionstyle="arc3,rad=0.15"))  # fmt: skip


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


def _resized(scene: np.ndarray, width: int, height: int) -> np.ndarray:
    """The scene (gray, RGB or RGBA; floats in [0, 1] or bytes) as RGBA bytes of ``width`` x ``height``.

    RGBA bytes are what Agg draws, so each panel's copy needs no conversion.
    """
    if scene.dtype != np.uint8:
        scene = (np.clip(scene, 0.0, 1.0) * 255 + 0.5).astype(np.uint8)
    return np.asarray(Image.fromarray(scene).resize((width, height), Image.Resampling.LANCZOS).convert("RGBA"))
