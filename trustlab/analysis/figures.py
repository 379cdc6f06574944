"""The study's figures as PNG files (matplotlib's object API: headless, no global pyplot state).

Fig. 5 and 6 use the paper's colours: reliable red, less reliable green, random blue.

Drawing is most of the time here, so each figure is drawn once: laid out up front in
inches (``panel_grid``) instead of by a layout engine or ``bbox_inches="tight"`` (either draws
it twice, measuring every text in between). The per-instructor figures (energy, Q matrix,
final states) share one drawing of their frame, ``_Sheet``: each instructor's marks are
drawn over a copy of it. Marks repeated per cell are one collection per panel, the
scene under the final states is reduced once to the pixels it is shown at, and the PNGs
are written by OpenCV's encoder (``_write_png``), twice as fast as Pillow's under savefig.

Each kind of figure (:data:`KINDS`) is drawn by :func:`draw`, all in this process
(:func:`render_all`) or each in a process of a pool (trustlab/analysis/drawing.py).
"""

from __future__ import annotations

import math
import textwrap
from collections.abc import Callable, Iterator, Mapping, Sequence
from operator import attrgetter
from pathlib import Path
from typing import Any

import cv2
import matplotlib
import matplotlib.image as mpimg
import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.cm import ScalarMappable
from matplotlib.collections import PolyCollection
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.patches import FancyArrowPatch
from matplotlib.text import Text
from PIL import Image

from domain.imaging import encode_png
from domain.metrics import average_energy, greedy_policy, instructor_order, policy_cycles, running_mean
from domain.records import RunRecord
from trustlab.analysis.report import cycle_text, label

TD_WINDOW = 200
#: the top of Fig. 6's axis in the study's plot (its ``plot_average_td_curve``: ylim 0 to 0.18)
STUDY_TD_TOP = 0.18
COLOURS = {"reliable": "tab:red", "less-reliable": "tab:green", "random": "tab:blue"}
_OTHER_COLOURS = ("tab:purple", "tab:orange", "tab:brown", "tab:pink", "tab:olive", "tab:cyan")
CYCLE_COLOURS = ("red", "darkorange", "magenta", "gold", "cyan")
PANELS_PER_ROW = 3
DPI = 110
#: inches: the colorbar's distance from the panels, its width
COLORBAR_GAP, COLORBAR_W = 0.35, 0.18
#: characters of a final-states panel's title line (9 pt in a 3.3 in panel)
TITLE_CHARS = 44
#: the kinds of figure :func:`draw` makes, in the order of :func:`render_all`'s answer
KINDS = ("cumulative", "mean_cumulative", "td_error", "td_error_before", "energy", "q", "final_states")

def colour(name: str, names: Sequence[str]) -> str:
    if name in COLOURS:
        return COLOURS[name]
    others = [n for n in names if n not in COLOURS]
    return _OTHER_COLOURS[others.index(name) % len(_OTHER_COLOURS)]


def render_all(
    runs: Mapping[str, Sequence[RunRecord]], out_dir: str | Path, *, scene_png: str | Path | None = None,
    td_before: bool = True,
) -> dict[str, Any]:
    """Write every figure into ``out_dir``; returns their paths by kind (and instructor).

    ``td_before``: also the TD error before the update (``td_error_before``; the study's
    recordings hold only the one after it, Fig. 6's)."""
    runs = _in_order(runs)
    return {kind: draw(kind, runs, out_dir, scene_png) for kind in KINDS if td_before or kind != "td_error_before"}


def _in_order(runs: Mapping[str, Sequence[RunRecord]]) -> dict[str, list[RunRecord]]:
    """The instructors in the figures' order, each one's runs by number."""
    return {n: sorted(runs[n], key=lambda r: r.run) for n in instructor_order(list(runs))}


def draw(kind: str, runs: Mapping[str, Sequence[RunRecord]], out_dir: str | Path,
         scene_png: str | Path | None = None) -> Path | dict[str, Path]:
    """The figure(s) of one kind (one of :data:`KINDS`) into ``out_dir``: its path, or its paths by
    instructor (as :func:`render_all` has it under that kind)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    runs = _in_order(runs)
    if kind == "cumulative":
        return cumulative_runs(runs, out_dir / "cumulative_reward_runs.png")
    if kind == "mean_cumulative":
        return mean_cumulative(runs, out_dir / "fig5_mean_cumulative_reward.png")
    if kind == "td_error":
        return td_error_as_recorded(runs, out_dir / "fig6_td_error.png")
    if kind == "td_error_before":
        return td_error(runs, out_dir / "td_error_before_update.png")
    if kind == "energy":
        return energy_heatmaps(runs, out_dir, _energy_norm(runs))
    if kind == "q":
        return q_heatmaps(runs, out_dir)
    if kind == "final_states":
        return final_states(runs, out_dir, _read_scene(scene_png))
    raise ValueError(f"no figure of kind {kind!r}; the kinds are {', '.join(KINDS)}")


def warm_up() -> None:
    """What a process pays on its first figure, paid ahead: the Agg canvas, the font loaded, a text drawn."""
    fig = Figure(figsize=(1.0, 1.0), dpi=DPI)
    ax = fig.add_axes((0.2, 0.2, 0.6, 0.6))
    ax.plot([0, 1], [0, 1])
    ax.text(0.5, 0.5, "0* ⟲", fontsize=8)
    axes_title(ax, "run 1")
    FigureCanvasAgg(fig).draw()


def save_figure(fig: Figure, path: Path) -> Path:
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    return _write_png(path, canvas.buffer_rgba())


def _write_png(path: Path, rgba: memoryview) -> Path:
    """A drawn (opaque) figure as an RGB PNG (Pillow, under savefig, tries every filter on
    every row and keeps the unused alpha: about twice the time)."""
    path.write_bytes(encode_png(cv2.cvtColor(np.asarray(rgba), cv2.COLOR_RGBA2BGR), 3))
    return path


def panel_grid(
    n: int,
    panel: tuple[float, float],
    *,
    top: float,
    gaps: tuple[float, float] = (0.0, 0.0),
    left: float = 0.15,
    bottom: float = 0.15,
    right: float = 0.15,
    per_row: int = PANELS_PER_ROW,
    colorbar: bool = False,
) -> tuple[Figure, list[Axes], Axes | None]:
    """A figure of ``n`` axes of ``panel`` (w, h) inches, ``per_row`` a row, and a colorbar's axes.

    ``top``, ``left``, ``bottom``, ``right`` are the margins and ``gaps`` the (horizontal,
    vertical) space between panels, in inches: the room for titles, labels and tick labels.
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
    cax = None
    if colorbar:
        cax = fig.add_axes(place(left + grid_w + COLORBAR_GAP, top + 0.075 * grid_h, COLORBAR_W, 0.85 * grid_h))
    return fig, axes, cax


def axes_title(ax: Axes, text: str, **kwargs: Any) -> None:
    """The axes' title on its top edge: given ``y``, matplotlib does not measure the ticks to place it."""
    ax.set_title(text, y=1.0, **kwargs)


def figure_title(fig: Figure, text: str) -> Text:
    return fig.suptitle(text, y=1 - 0.1 / fig.get_figheight())


def _bare(ax: Axes) -> None:
    """No ticks (the axes' axis not drawn at all); the frame stays."""
    ax.xaxis.set_visible(False)
    ax.yaxis.set_visible(False)


def stacked_runs(series: Sequence[np.ndarray]) -> np.ndarray:
    """Runs stacked over their common length (a stopped run may be shorter)."""
    n = min(len(s) for s in series)
    return np.stack([np.asarray(s[:n], dtype=np.float64) for s in series])


def cumulative_runs(runs: Mapping[str, Sequence[RunRecord]], path: Path) -> Path:
    names = list(runs)
    fig, axes, _ = panel_grid(len(names), (4.3, 3.0), top=0.7, gaps=(0.18, 0.0), left=0.95, bottom=0.55,
                              per_row=len(names))
    for ax, name in zip(axes, names):
        c = colour(name, names)
        for r in runs[name]:
            ax.plot(np.arange(1, r.cumulative.size + 1), r.cumulative, lw=0.9, alpha=0.45, label=f"run {r.run + 1}")
        mean = stacked_runs([r.cumulative for r in runs[name]]).mean(axis=0)
        ax.plot(np.arange(1, mean.size + 1), mean, color=c, lw=2.6, label="mean")
        axes_title(ax, f"{label(name)} instructor ({len(runs[name])} runs)")
        ax.set_xlabel("iteration step")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc="upper left")
    for ax in axes[1:]:
        ax.sharey(axes[0])
        ax.tick_params(labelleft=False)
    axes[0].set_ylabel("cumulative reward")
    figure_title(fig, "Cumulative reward of each run and their mean")
    return save_figure(fig, path)


def line_figure() -> tuple[Figure, Axes]:
    """Fig. 5 and 6: one axes."""
    fig, (ax,), _ = panel_grid(1, (6.55, 4.05), top=0.35, left=0.95, bottom=0.55, right=0.2)
    return fig, ax


def mean_cumulative(runs: Mapping[str, Sequence[RunRecord]], path: Path) -> Path:
    names = list(runs)
    fig, ax = line_figure()
    for name in names:
        mean = stacked_runs([r.cumulative for r in runs[name]]).mean(axis=0)
        ax.plot(np.arange(1, mean.size + 1), mean, color=colour(name, names), lw=2, label=f"{label(name)}")
    ax.set_xlabel("iteration step")
    ax.set_ylabel("mean cumulative reward over runs")
    axes_title(ax, "Mean cumulative reward per instructor (Fig. 5)")
    ax.grid(alpha=0.3)
    ax.legend(title="instructor")
    return save_figure(fig, path)


def td_magnitude(records: Sequence[RunRecord], window: int = TD_WINDOW) -> np.ndarray | None:
    """Fig. 6's curve as the study drew it: the magnitude of the mean over runs of the TD error
    after the update, step by step, as a running mean over ``window`` steps (its length: the
    steps less ``window - 1``). None when no run kept the TD error after the update."""
    after = [r.td_errors_after for r in records if r.td_errors_after is not None]
    if not after:
        return None
    return running_mean(np.abs(stacked_runs(after).mean(axis=0)), window)


def td_error_as_recorded(runs: Mapping[str, Sequence[RunRecord]], path: Path) -> Path:
    """Fig. 6 on the study's scale: |mean TD error after the update|, running mean over 200 steps,
    on the study's axis (0 to 0.18, higher only if a curve is), to lay beside the paper's."""
    names = list(runs)
    fig, ax = line_figure()
    top, missing, window = STUDY_TD_TOP, [], TD_WINDOW
    for name in names:
        curve = td_magnitude(runs[name])
        if curve is None:
            missing.append(label(name))
            continue
        steps = min(r.td_errors_after.size for r in runs[name] if r.td_errors_after is not None)
        window = min(TD_WINDOW, steps)
        ax.plot(np.arange(window, steps + 1), curve, color=colour(name, names), lw=2, label=label(name))
        top = max(top, float(curve.max()) * 1.05)
    ax.set_ylim(0.0, top)
    ax.set_xlabel(f"iteration step (end of a {window}-step window)")
    ax.set_ylabel("|TD error after the update, mean over runs|")
    note = f"; not recorded for {', '.join(missing)}" if missing else ""
    axes_title(ax, f"TD error as the study recorded it, running mean over {window} steps (Fig. 6){note}")
    ax.grid(alpha=0.3)
    if len(missing) < len(names):
        ax.legend(title="instructor")
    return save_figure(fig, path)


def td_error(runs: Mapping[str, Sequence[RunRecord]], path: Path) -> Path:
    """The TD error before the update (signed), running mean over 200 steps."""
    names = list(runs)
    fig, ax = line_figure()
    window = TD_WINDOW
    for name in names:
        mean = stacked_runs([r.td_errors for r in runs[name]]).mean(axis=0)
        window = min(TD_WINDOW, mean.size)
        smooth = running_mean(mean, window)
        ax.plot(np.arange(window, mean.size + 1), smooth, color=colour(name, names), lw=2, label=label(name))
    ax.axhline(0.0, color="black", lw=0.8, alpha=0.6)
    ax.set_xlabel(f"iteration step (end of a {window}-step window)")
    ax.set_ylabel("TD error before the update, mean over runs")
    axes_title(ax, f"TD error before the update per instructor, running mean over {window} steps")
    ax.grid(alpha=0.3)
    ax.legend(title="instructor")
    return save_figure(fig, path)


class _Sheet:
    """One figure saved once per instructor: its frame drawn once, each instructor's marks over it.

    The frame is every artist not ``animated`` (axes, ticks, labels, a colorbar on a shared
    scale, the scene): the same in each instructor's figure of a kind, and most of its
    drawing time. It is drawn on the first save and its pixels copied back on the next
    ones (matplotlib's blitting); the marks (``add``) are drawn over it in the order a
    full draw takes them, with the panels' spines and titles, the figure's title and an
    ``animated`` colorbar (on each instructor's own scale): each saved figure is, pixel for
    pixel, what a full draw of it makes.
    """

    def __init__(self, fig: Figure, panels: Sequence[Axes], scale: ScalarMappable | None = None) -> None:
        """``scale``: the colorbar's mappable if each figure has a colour scale of its own."""
        self.fig, self.panels, self.scale = fig, list(panels), scale
        self._canvas = FigureCanvasAgg(fig)
        self._frame: Any = None  # Agg's BufferRegion of the drawn frame
        self._marks: list[Artist] = []
        for ax in self.panels:
            ax.set_autoscale_on(False)  # a mark must not move the frame's ticks
            for artist in (*ax.spines.values(), ax.title):
                artist.set_animated(True)
        figure_title(fig, "").set_animated(True)
        if scale is not None:
            scale.colorbar.ax.set_animated(True)

    def add(self, *artists: Artist) -> None:
        """Marks of the figure being made; removed once it is saved."""
        for artist in artists:
            artist.set_animated(True)
            self._marks.append(artist)

    def save(self, path: Path, title: str) -> Path:
        """Write the figure, titled ``title``, with its marks as ``path``; then take the marks off."""
        if self._frame is None:
            self._canvas.draw()  # skips the animated artists
            self._frame = self._canvas.copy_from_bbox(self.fig.bbox)
        else:
            self._canvas.restore_region(self._frame)
        figure_title(self.fig, title)
        renderer = self._canvas.get_renderer()
        for parent in (*self.panels, self.fig):
            for artist in sorted((a for a in parent.get_children() if a.get_animated()), key=attrgetter("zorder")):
                artist.draw(renderer)
        _write_png(path, self._canvas.buffer_rgba())
        for artist in self._marks:
            artist.remove()
        self._marks.clear()
        return path


def _sheets(
    runs: Mapping[str, Sequence[RunRecord]], make: Callable[[Sequence[RunRecord]], _Sheet]
) -> Iterator[tuple[str, Sequence[RunRecord], _Sheet]]:
    """(instructor, its runs, its sheet): instructors with as many runs on the same grid share one sheet."""
    sheets: dict[tuple[int, int, int], _Sheet] = {}
    for name, recs in runs.items():
        layout = (len(recs), recs[0].rows, recs[0].cols)
        if layout not in sheets:
            sheets[layout] = make(recs)
        yield name, recs, sheets[layout]


def matrix_axes(axes: Sequence[Axes], rows: int, cols: int) -> None:
    """Panels framing a rows x cols matrix as imshow does: square cells centred on integers."""
    for ax in axes:
        ax.set_xlim(-0.5, cols - 0.5)
        ax.set_ylim(rows - 0.5, -0.5)
        ax.set_aspect("equal")


def _energy_norm(runs: Mapping[str, Sequence[RunRecord]]) -> Normalize:
    """One colour scale for every instructor, so the heatmaps compare across figures."""
    values = np.concatenate([average_energy(r.energy_total, r.visits) for recs in runs.values() for r in recs])
    finite = values[np.isfinite(values)]
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
    return Normalize(vmin=lo, vmax=hi if hi > lo else lo + 1.0)


def energy_heatmaps(runs: Mapping[str, Sequence[RunRecord]], out_dir: Path, norm: Normalize) -> dict[str, Path]:
    """Fig. 4: each instructor's mean energy per state, a panel per run, all on the scale ``norm``."""
    cmap = matplotlib.colormaps["magma_r"].with_extremes(bad="lightgrey")

    def frame(recs: Sequence[RunRecord]) -> _Sheet:
        rows, cols, w = recs[0].rows, recs[0].cols, 3.05
        fig, axes, cax = panel_grid(len(recs), (w, w * rows / cols), top=0.8, gaps=(0.12, 0.4), right=0.9,
                                    colorbar=True)
        matrix_axes(axes, rows, cols)
        for ax in axes:
            _bare(ax)
        fig.colorbar(ScalarMappable(norm, cmap), cax=cax, label="mean energy\n(bits flipped per perception)")
        return _Sheet(fig, axes)

    paths = {}
    for name, recs, sheet in _sheets(runs, frame):
        for ax, r in zip(sheet.panels, recs):
            avg = average_energy(r.energy_total, r.visits)
            sheet.add(ax.imshow(np.ma.masked_invalid(avg.reshape(r.rows, r.cols)), cmap=cmap, norm=norm))
            dark = np.isfinite(avg) & (np.ma.getdata(norm(avg)) > 0.55)
            stored = set(r.stored_cells)
            for s, e in enumerate(avg):
                y, x = divmod(s, r.cols)
                ink = "white" if dark[s] else "black"
                value = f"{e:.0f}" if np.isfinite(e) else "n/a"
                name_s = f"{s}{'*' if s in stored else ''}"
                sheet.add(
                    ax.text(x - 0.42, y - 0.3, name_s, fontsize=7, color=ink, ha="left", va="center"),
                    ax.text(x, y + 0.12, value, fontsize=8, color=ink, ha="center", va="center"),
                )
            axes_title(ax, f"run {r.run + 1}", fontsize=10)
        never = " grey n/a = never perceived;" if any((r.visits == 0).any() for r in recs) else ""
        paths[name] = sheet.save(
            out_dir / f"energy_{name}.png",
            f"{label(name)} instructor: mean energy per state\n"
            f"(cell = state, * = stored pattern;{never} darker = more energy)",
        )
    return paths


def q_heatmaps(runs: Mapping[str, Sequence[RunRecord]], out_dir: Path) -> dict[str, Path]:
    """Each instructor's final Q matrices, a panel per run, on the instructor's own colour scale."""

    def frame(recs: Sequence[RunRecord]) -> _Sheet:
        n = recs[0].n_states
        fig, axes, cax = panel_grid(
            len(recs), (2.75, 2.75), top=0.8, gaps=(0.6, 0.7), left=0.55, bottom=0.5, right=0.9, colorbar=True
        )
        matrix_axes(axes, n, n)
        ticks = np.arange(0, n, 2 if n > 10 else 1)
        for ax in axes:
            ax.set_xticks(ticks)
            ax.set_yticks(ticks)
            ax.tick_params(labelsize=7)
            ax.set_xlabel("action (next state)", fontsize=8)
            ax.set_ylabel("state", fontsize=8)
        scale = ScalarMappable(Normalize(), "Blues")
        fig.colorbar(scale, cax=cax, label="Q(state, action)")
        return _Sheet(fig, axes, scale)

    paths = {}
    for name, recs, sheet in _sheets(runs, frame):
        values = np.concatenate([r.q.ravel() for r in recs])
        norm = Normalize(vmin=float(values.min()), vmax=float(values.max()))
        sheet.scale.set_norm(norm)
        for ax, r in zip(sheet.panels, recs):
            actions, states = greedy_policy(r.q), np.arange(r.n_states)
            boxes = PolyCollection(
                _squares(actions - 0.5, states - 0.5, 1.0), facecolors="none", edgecolors="red", linewidths=1.2
            )
            boxes.set_joinstyle("miter")
            sheet.add(
                ax.imshow(r.q, cmap="Blues", norm=norm),
                ax.add_collection(boxes, autolim=False),
                *ax.plot(actions, states, "o", ls="none", color="red", ms=2.2),
            )
            axes_title(ax, f"run {r.run + 1}", fontsize=10)
        paths[name] = sheet.save(
            out_dir / f"q_matrix_{name}.png",
            f"{label(name)} instructor: final Q matrix\n(greedy action of each state in red; darker = more valuable)",
        )
    return paths


def final_states(
    runs: Mapping[str, Sequence[RunRecord]], out_dir: Path, scene: np.ndarray | None
) -> dict[str, Path]:
    """Each instructor's final states (the greedy policy's cycles) over the scene, a panel per run."""
    cycles = {name: [policy_cycles(greedy_policy(r.q)) for r in recs] for name, recs in runs.items()}
    titles = {
        name: [f"run {r.run + 1}\n{_wrapped(cycle_text(c, r.stored_cells))}" for r, c in zip(recs, cycles[name])]
        for name, recs in runs.items()
    }
    lines = max(t.count("\n") + 1 for ts in titles.values() for t in ts)  # the same room in every figure

    def frame(recs: Sequence[RunRecord]) -> _Sheet:
        rows, cols, w = recs[0].rows, recs[0].cols, 3.3
        h = w * rows / cols
        fig, axes, _ = panel_grid(len(recs), (w, h), top=0.75 + 0.15 * lines, gaps=(0.12, 0.25 + 0.15 * lines))
        # the screen's grid is evenly divided into cells; reduced once to the panel's pixels, shown 1:1
        image = None if scene is None else _resized(scene, round(w * DPI), round(h * DPI))
        for ax in axes:
            ax.set_xlim(0, cols)
            ax.set_ylim(rows, 0)
            ax.set_aspect("equal")
            _bare(ax)
            if image is not None:
                ax.imshow(image, extent=(0, cols, rows, 0), interpolation="nearest")
        return _Sheet(fig, axes)

    paths = {}
    for name, recs, sheet in _sheets(runs, frame):
        for ax, r, c, title in zip(sheet.panels, recs, cycles[name], titles[name]):
            if scene is None:
                sheet.add(*_plain_cells(ax, r))
            sheet.add(*_draw_cycles(ax, c, r.cols))
            axes_title(ax, title, fontsize=9)
        paths[name] = sheet.save(
            out_dir / f"final_states_{name}.png",
            f"{label(name)} instructor: final states of the greedy policy\n"
            "(arrows = greedy moves along a cycle, one colour per cycle; * = stored pattern; ⟲ = self-loop)",
        )
    return paths


def _squares(x: np.ndarray, y: np.ndarray, size: float) -> np.ndarray:
    """The corners (k, 4, 2) of squares of side ``size`` with top left corners at (x, y)."""
    corners = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]]) * size
    return np.stack([x, y], axis=-1)[:, None, :].astype(np.float64) + corners


def _plain_cells(ax: Axes, r: RunRecord) -> list[Artist]:
    """Without a scene: the grid of cells, stored patterns shaded, each cell named."""
    stored = set(r.stored_cells)
    ys, xs = np.divmod(np.arange(r.n_states), r.cols)
    faces = ["#cfe3f5" if s in stored else "white" for s in range(r.n_states)]
    cells = PolyCollection(_squares(xs, ys, 1.0), facecolors=faces, edgecolors="grey")
    artists: list[Artist] = [ax.add_collection(cells)]
    for s in range(r.n_states):
        y, x = divmod(s, r.cols)
        name_s = f"{s}{'*' if s in stored else ''}"
        artists.append(ax.text(x + 0.5, y + 0.5, name_s, ha="center", va="center", fontsize=10))
    return artists


def _draw_cycles(ax: Axes, cycles: Sequence[Sequence[int]], cols: int) -> list[Artist]:
    """A frame round every state of a cycle, one colour per cycle; arrows along it, ⟲ on a self-loop."""
    if not cycles:
        return []
    colours = [CYCLE_COLOURS[i % len(CYCLE_COLOURS)] for i, cycle in enumerate(cycles) for _ in cycle]
    ys, xs = np.divmod(np.array([s for cycle in cycles for s in cycle]), cols)
    frames = PolyCollection(_squares(xs + 0.06, ys + 0.06, 0.88), facecolors="none", edgecolors=colours, linewidths=2.4)
    frames.set_joinstyle("miter")
    artists: list[Artist] = [ax.add_collection(frames, autolim=False)]
    for i, cycle in enumerate(cycles):
        c = CYCLE_COLOURS[i % len(CYCLE_COLOURS)]
        centres = [(s % cols + 0.5, s // cols + 0.5) for s in cycle]
        if len(cycle) == 1:
            x, y = centres[0]
            loop = ax.text(x + 0.27, y - 0.22, "⟲", color=c, fontsize=15, ha="center", va="center", fontweight="bold")
            artists.append(loop)
            continue
        for start, end in zip(centres, centres[1:] + centres[:1]):
            # what ax.annotate("", xy=end, xytext=start, arrowprops=...) draws, without its empty text
            artists.append(ax.add_patch(FancyArrowPatch(
                start, end, arrowstyle="-|>", color=c, lw=1.4, shrinkA=12, shrinkB=12, mutation_scale=10,
                connectionstyle="arc3,rad=0.15")))  # fmt: skip
    return artists


def _wrapped(text: str, width: int = TITLE_CHARS) -> str:
    """A ``cycle_text`` on lines of at most ``width`` characters, broken after a cycle's ";" where it can be."""
    parts = text.split("; ")
    lines: list[str] = []
    for i, part in enumerate(parts):
        piece = part if i == len(parts) - 1 else part + ";"
        if lines and len(lines[-1]) + 1 + len(piece) <= width:
            lines[-1] += " " + piece
        else:
            lines += textwrap.wrap(piece, width, break_long_words=False) or [piece]
    return "\n".join(lines)


def _read_scene(path: str | Path | None) -> np.ndarray | None:
    if path is None or not Path(path).is_file():
        return None
    return mpimg.imread(str(path))


def _resized(scene: np.ndarray, width: int, height: int) -> np.ndarray:
    """The scene (gray, RGB or RGBA; floats in [0, 1] or bytes) as RGBA bytes of ``width`` x ``height``.

    RGBA bytes are what Agg draws, so no panel converts its copy.
    """
    if scene.dtype != np.uint8:
        scene = (np.clip(scene, 0.0, 1.0) * 255 + 0.5).astype(np.uint8)
    return np.asarray(Image.fromarray(scene).resize((width, height), Image.Resampling.LANCZOS).convert("RGBA"))
