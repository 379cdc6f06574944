"""The sweep's table and plot from trial rows; the trust margin's definition."""

from __future__ import annotations

import csv
import itertools

import numpy as np
import pyarrow.parquet as pq
import pytest

from trustlab.sweep import trust_margin
from trustlab.sweep.table import margin_grid, plot_axes, plot_margin, write_tables

PNG = b"\x89PNG\r\n\x1a\n"


def summary(**avg):
    return {"instructors": {name: {"avg": value} for name, value in avg.items()}}


def test_margin_is_the_reference_minus_the_best_other():
    assert trust_margin(summary(reliable=10.0, **{"less-reliable": 4.0}, random=7.0), "reliable") == (3.0, "random")
    assert trust_margin(summary(reliable=2.0, random=7.0), "reliable") == (-5.0, "random")
    assert trust_margin(summary(random=7.0, mixed=1.0), "reliable") == (None, None)
    assert trust_margin(summary(mixed=7.0), "mixed") == (None, None)


def grid_rows():
    rows = []
    for k, (eps, gamma, seed) in enumerate(itertools.product([0.1, 0.3], [0.2, 0.4, 0.8], [1, 2])):
        rows.append({"trial": f"t{k}", "epsilon": eps, "gamma": gamma, "seed": seed, "runs": 1,
                     "margin": 10 * eps - gamma + seed, "trusted": "reliable", "elapsed_s": 1.0})
    return rows


def test_the_grid_averages_over_seeds():
    rows = grid_rows()
    axes, averaged = plot_axes(rows, ("epsilon", "gamma", "seed"))
    assert (axes, averaged) == (["epsilon", "gamma"], ["seed"])
    assert plot_axes(rows, ("gamma", "seed", "epsilon")) == (["gamma", "epsilon"], ["seed"])
    assert plot_axes([r for r in rows if r["epsilon"] == 0.1 and r["gamma"] == 0.2], ("epsilon", "seed")) == \
        ([], [])  # seeds alone: one bar per trial, nothing averaged
    xs, ys, grid = margin_grid(rows, "epsilon", "gamma")
    assert (xs, ys) == ([0.1, 0.3], [0.2, 0.4, 0.8])
    expected = np.array([[10 * e - g + 1.5 for e in xs] for g in ys])
    np.testing.assert_allclose(grid, expected)
    # a missing pair stays empty rather than reading as zero
    _, _, sparse = margin_grid([r for r in rows if not (r["epsilon"] == 0.3 and r["gamma"] == 0.8)],
                               "epsilon", "gamma")
    assert np.isnan(sparse[2, 1]) and np.isnan(sparse).sum() == 1


@pytest.mark.parametrize("swept", [("epsilon", "gamma", "seed"), ("epsilon", "seed"), ("seed",)])
def test_plots_for_two_one_or_no_axes(tmp_path, swept):
    rows = grid_rows()
    if "gamma" not in swept:
        rows = [r for r in rows if r["gamma"] == 0.2]
    if "epsilon" not in swept:
        rows = [r for r in rows if r["epsilon"] == 0.1]
    path = plot_margin(rows, swept, "reliable", tmp_path / "margin.png")
    assert path.read_bytes()[:8] == PNG and path.stat().st_size > 10_000


def test_categorical_and_continuous_axes_plot(tmp_path):
    rows = [{"instructors": i, "seed": s, "margin": m} for (i, s), m in
            zip(itertools.product(["reliable,random", "reliable,less-reliable"], [1, 2]), [1.0, 3.0, -2.0, 0.5])]
    assert plot_margin(rows, ("instructors", "seed"), "reliable", tmp_path / "a.png").exists()
    rng = np.random.default_rng(0)
    rows = [{"epsilon": float(e), "mu": float(m), "margin": float(e - m)} for e, m in rng.random((30, 2))]
    assert plot_margin(rows, ("epsilon", "mu"), "reliable", tmp_path / "b.png").exists()


def test_no_margin_no_plot(tmp_path):
    assert plot_margin([{"seed": 1, "margin": None}], ("seed",), "reliable", tmp_path / "m.png") is None
    assert not (tmp_path / "m.png").exists()


def test_csv_and_parquet_hold_every_row_and_column(tmp_path):
    rows = [{"trial": "a", "epsilon": 0.1, "margin": 2.0, "reward_reliable": 5.0, "elapsed_s": 1.5},
            {"trial": "b", "epsilon": 0.3, "margin": None, "reward_mixed": 1.0, "elapsed_s": 2.0}]
    csv_path, parquet_path = write_tables(rows, tmp_path)
    with csv_path.open() as f:
        read = list(csv.DictReader(f))
    assert list(read[0]) == ["trial", "epsilon", "margin", "reward_reliable", "reward_mixed", "elapsed_s"]
    assert read[1] == {"trial": "b", "epsilon": "0.3", "margin": "", "reward_reliable": "", "reward_mixed": "1.0",
                       "elapsed_s": "2.0"}
    table = pq.read_table(parquet_path).to_pylist()
    assert table[0]["reward_mixed"] is None and table[1]["margin"] is None and table[0]["margin"] == 2.0
