"""RunRecord JSON round trip, validation, and reading a results folder."""

from __future__ import annotations

import json

import numpy as np
import pytest

from domain.records import DataNotFound, RecordError, RunRecord, load_results, run_path


def test_save_load_round_trip_is_exact(tmp_path, make_run):
    rec = make_run("reliable", 2, seed=7, p_up=0.7)
    path = rec.save(run_path(tmp_path, "reliable", 2))
    assert path == tmp_path / "runs" / "reliable" / "run_2.json"
    back = RunRecord.load(path)
    for name in ("cumulative", "td_errors", "q", "energy_total", "visits"):
        np.testing.assert_array_equal(getattr(back, name), getattr(rec, name))
    assert (back.instructor, back.run, back.seed, back.interactions) == ("reliable", 2, 7, rec.interactions)
    assert back.suggestions == rec.suggestions and back.stored_cells == [0, 1, 9, 11, 13]
    assert (back.rows, back.cols, back.meta) == (4, 5, {"note": "synthetic"})
    assert back.visits.dtype == np.int64 and back.q.shape == (20, 20)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"q": np.zeros((20, 19))}, "q has shape"),
        ({"visits": np.ones(19)}, "visits has shape"),
        ({"interactions": 3, "suggestions": [1]}, "interactions is 3 but there are 1 suggestions"),
        ({"td_errors": np.zeros(5)}, "td_errors has 5 steps"),
        ({"cumulative": [], "td_errors": []}, "cumulative is empty"),
        ({"stored_cells": [0, 20]}, "stored_cells holds cells outside 0..19"),
        ({"q": np.full((20, 20), np.nan)}, "q holds NaN"),
        ({"visits": np.full(20, 1.5)}, "visits must hold whole numbers"),
        ({"q": "abc"}, "q is not numeric"),
    ],
)
def test_bad_fields_are_named(change, message, make_run):
    good = make_run("random", 0, seed=1, p_up=0.5).to_dict()
    good.update({k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in change.items()})
    with pytest.raises(RecordError, match=message):
        RunRecord.from_dict(good, source="x.json")


def test_load_errors_name_the_file(tmp_path, make_run):
    with pytest.raises(DataNotFound, match="no such run record"):
        RunRecord.load(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(RecordError, match="bad.json: not a readable JSON run record"):
        RunRecord.load(bad)
    partial = tmp_path / "partial.json"
    partial.write_text(json.dumps({"instructor": "random", "run": 0}))
    with pytest.raises(RecordError, match="missing field\\(s\\) cumulative"):
        RunRecord.load(partial)
    other = tmp_path / "other.json"
    other.write_text(json.dumps({**make_run("random", 0, seed=1, p_up=0.5).to_dict(), "format": "x/9"}))
    with pytest.raises(RecordError, match="unknown format 'x/9'"):
        RunRecord.load(other)


def test_load_results_reads_the_layout_in_run_order(results_dir):
    runs = load_results(results_dir)
    assert sorted(runs) == ["less-reliable", "random", "reliable"]
    assert [r.run for r in runs["reliable"]] == [0, 1, 2]
    assert all(r.instructor == name for name, recs in runs.items() for r in recs)


def test_load_results_refuses_a_record_in_the_wrong_place(results_dir):
    moved = results_dir / "runs" / "random" / "run_7.json"
    (results_dir / "runs" / "reliable" / "run_1.json").rename(moved)
    with pytest.raises(RecordError, match="holds run 1 of 'reliable', but its path says run 7 of 'random'"):
        load_results(results_dir)


def test_load_results_without_runs_is_a_clear_error(tmp_path):
    with pytest.raises(DataNotFound, match="no runs/ folder"):
        load_results(tmp_path)
    (tmp_path / "runs" / "reliable").mkdir(parents=True)
    with pytest.raises(DataNotFound, match="no run records"):
        load_results(tmp_path)
