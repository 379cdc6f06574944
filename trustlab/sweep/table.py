"""The sweep's outputs: one table of the trials (CSV and Parquet, through pandas) and the margin plot."""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

#: above this many distinct values an axis is continuous (a random search): scatter, not cells
MAX_CELLS = 15
DPI = 110


def write_tables(rows: Sequence[dict[str, Any]], out: Path) -> list[Path]:
    """``out/results.csv`` and ``out/results.parquet``: one line a trial, ``elapsed_s`` last.

    The cells keep their Python types (an instructor's interactions stay integers where
    another trial lacks that instructor; an empty cell is empty, not NaN).
    """
    import pandas as pd

    table = pd.DataFrame(list(rows), dtype=object)
    if "elapsed_s" in table:
        table = table[[c for c in table.columns if c != "elapsed_s"] + ["elapsed_s"]]
    table = table.astype(object).where(table.notna(), None)
    written = [out / "results.csv", out / "results.parquet"]
    table.to_csv(written[0], index=False)
    table.to_parquet(written[1], index=False)
    return written


def _numeric(values: Sequence[Any]) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def _label(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def plot_axes(rows: Sequence[dict[str, Any]], swept: Sequence[str]) -> tuple[list[str], list[str]]:
    """(the plot's axes: up to two swept parameters that vary, seeds aside; those averaged over,
    none when seeds alone vary: then each trial is its own bar).

    Rows hold the table's values (instructor lists joined into one string), so all hash.
    """
    varying = [k for k in swept if len({r[k] for r in rows}) > 1]
    axes = [k for k in varying if k != "seed"][:2]
    return axes, [k for k in varying if k not in axes] if axes else []


def margin_grid(rows: Sequence[dict[str, Any]], x: str, y: str) -> tuple[list, list, np.ndarray]:
    """(x values, y values, mean margin [y, x]; NaN where no trial has that pair)."""
    xs, ys = sorted({r[x] for r in rows}, key=_sort_key), sorted({r[y] for r in rows}, key=_sort_key)
    cells = defaultdict(list)
    for r in rows:
        cells[(ys.index(r[y]), xs.index(r[x]))].append(r["margin"])
    grid = np.full((len(ys), len(xs)), np.nan)
    for (i, j), values in cells.items():
        grid[i, j] = np.mean(values)
    return xs, ys, grid


def plot_margin(rows: Sequence[dict[str, Any]], swept: Sequence[str], reference: str, path: Path) -> Path | None:
    """The trust margin across the grid; None when no trial has a margin to show.

    The axes are the swept parameters that vary, seeds aside: trials that differ only
    in their seed (or in a third swept parameter) are averaged. Two axes: a heatmap of
    the mean margin (a scatter coloured by margin for continuous values); one axis: the
    mean with its spread over the averaged trials (a line for numbers, bars otherwise);
    none (seeds only): one bar per trial.
    """
    from matplotlib.colors import TwoSlopeNorm
    from matplotlib.figure import Figure

    rows = [r for r in rows if r.get("margin") is not None]
    if not rows:
        return None
    axes, averaged = plot_axes(rows, swept)
    title = f"trust margin: {reference} minus the best other instructor (mean final reward)"
    note = f"mean over {', '.join(averaged)}" if averaged else ""
    fig = Figure(figsize=(7.5, 5.5), dpi=DPI, layout="constrained")
    ax = fig.add_subplot()
    margins = np.array([r["margin"] for r in rows], dtype=float)
    limit = max(float(np.abs(margins).max()), 1.0)
    norm = TwoSlopeNorm(vcenter=0.0, vmin=-limit, vmax=limit)
    if len(axes) >= 2:
        x, y = axes
        xs, ys, grid = margin_grid(rows, x, y)
        if max(len(xs), len(ys)) > MAX_CELLS and _numeric(xs) and _numeric(ys):
            points = ax.scatter([r[x] for r in rows], [r[y] for r in rows], c=margins, cmap="RdBu", norm=norm,
                                s=60, edgecolors="k", linewidths=0.4)
            fig.colorbar(points, ax=ax, label="margin")
        else:
            image = ax.imshow(grid, cmap="RdBu", norm=norm, origin="lower", aspect="auto")
            for i, j in zip(*np.nonzero(~np.isnan(grid))):
                dark = abs(grid[i, j]) > 0.6 * limit
                ax.text(j, i, f"{grid[i, j]:+.1f}", ha="center", va="center", fontsize=9,
                        color="white" if dark else "black")
            ax.set_xticks(range(len(xs)), [_label(v) for v in xs])
            ax.set_yticks(range(len(ys)), [_label(v) for v in ys])
            fig.colorbar(image, ax=ax, label="mean margin")
        ax.set_xlabel(x)
        ax.set_ylabel(y)
    elif len(axes) == 1:
        (x,) = axes
        xs = sorted({r[x] for r in rows}, key=_sort_key)
        groups = [[r["margin"] for r in rows if r[x] == v] for v in xs]
        means = [np.mean(g) for g in groups]
        spread = [np.std(g) for g in groups]
        if _numeric(xs):
            ax.errorbar(xs, means, yerr=spread, marker="o", capsize=4, color="0.15")
            ax.scatter([r[x] for r in rows], [r["margin"] for r in rows], s=12, color="0.4", zorder=3)
        else:
            ax.bar(range(len(xs)), means, yerr=spread, capsize=4, color=[_side(m) for m in means])
            ax.set_xticks(range(len(xs)), [_label(v) for v in xs], rotation=20, ha="right")
        ax.axhline(0, color="k", linewidth=0.8)
        ax.set_xlabel(x)
        ax.set_ylabel("margin")
    else:
        ax.bar(range(len(rows)), margins, color=[_side(m) for m in margins])
        ax.set_xticks(range(len(rows)), [f"seed {r['seed']}" for r in rows], rotation=20, ha="right")
        ax.axhline(0, color="k", linewidth=0.8)
        ax.set_ylabel("margin")
    ax.set_title(title + (f"\n{note}" if note else ""), fontsize=10)
    fig.savefig(path)
    return path


def _side(margin: float) -> str:
    """The heatmap's colours: blue where the reference is trusted, red where another is."""
    return "tab:blue" if margin > 0 else "tab:red"


def _sort_key(value: Any) -> tuple:
    return (0, value, "") if isinstance(value, (int, float)) and not math.isnan(value) else (1, 0, str(value))
