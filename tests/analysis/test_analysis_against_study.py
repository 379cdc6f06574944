"""Against the study's robot: its recorded statistics, the same figures from any runs, the report."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from domain.metrics import summarize
from domain.records import DataNotFound, RecordError, RunRecord
from trustlab.analysis.against_study import (
    against_study,
    gaps,
    kind_ratios,
    negative_share,
    per_cell_energy,
    plus_after_asking,
    rank_correlation,
    recorded_statistics,
    statistics,
)
from trustlab.analysis.folder import analyze
from trustlab.analysis.published import TABLE_I
from trustlab.analysis.study import STUDY_CELL_KINDS, STUDY_STORED_CELLS, load_study


def _run(rewards, *, energy=None, visits=None, kinds=None, instructor="reliable", run=0):
    energy = np.arange(20, dtype=float) * 10 if energy is None else np.asarray(energy, dtype=float)
    visits = np.ones(20, dtype=int) if visits is None else np.asarray(visits)
    return RunRecord(
        instructor=instructor, run=run, seed=0, cumulative=np.cumsum(rewards), td_errors=np.zeros(len(rewards)),
        q=np.zeros((20, 20)), energy_total=energy, visits=visits, interactions=0, suggestions=[],
        stored_cells=STUDY_STORED_CELLS, cell_kinds=kinds,
    )  # fmt: skip


# --- the recorded sessions ---------------------------------------------------------------


def test_the_recorded_statistics_come_out_of_the_study_data(study_root):
    rec = recorded_statistics(study_root / "Data")
    # the figures issue 14 reads off the study's 15 runs
    assert {k: round(v, 2) for k, v in rec["kind_ratios"].items()} == {
        "light-noise": 1.06, "occluded": 1.28, "heavy-noise": 2.25}  # fmt: skip
    assert {k: round(v, 2) for k, v in rec["negative_share"].items()} == {
        "random": 0.43, "less-reliable": 0.41, "reliable": 0.39}  # fmt: skip
    assert {k: round(v, 2) for k, v in rec["plus_after_asking"].items()} == {
        "random": 0.60, "less-reliable": 0.59, "reliable": 0.77}  # fmt: skip
    assert rec["runs"] == {"random": 5, "less-reliable": 5, "reliable": 5}
    # per cell: the study's means, e.g. its costliest cell (12, heavy noise) and cheapest (1, stored)
    means = rec["per_cell_energy"]
    assert int(np.argmax(means)) == 12 and int(np.argmin(means)) == 1
    assert round(means[12]) == 1625


def test_the_study_cell_kinds_fit_its_recordings(study_root):
    runs = load_study(study_root / "Data")
    means = per_cell_energy([r for recs in runs.values() for r in recs])
    kinds = np.array(STUDY_CELL_KINDS)
    assert sorted(np.flatnonzero(kinds == "stored").tolist()) == STUDY_STORED_CELLS
    assert all((kinds == k).sum() == 5 for k in ("stored", "light-noise", "heavy-noise", "occluded"))
    # heavy noise on gray is dearer than any other cell
    assert means[kinds == "heavy-noise"].min() > means[kinds != "heavy-noise"].max()
    # light noise costs about what the clean copies do, occlusion more
    stored = means[kinds == "stored"].mean()
    assert abs(means[kinds == "light-noise"].mean() / stored - 1) < 0.1
    assert means[kinds == "occluded"].mean() > 1.2 * stored
    assert all(r.cell_kinds == STUDY_CELL_KINDS for recs in runs.values() for r in recs)


def test_recorded_statistics_refuse_a_folder_that_is_not_the_study(tmp_path):
    with pytest.raises(DataNotFound, match="not the study's Data/ folder"):
        recorded_statistics(tmp_path)


# --- the figures from any runs ------------------------------------------------------------


def test_reward_shares_from_a_hand_made_run():
    rec = _run([-1, 1, -1, -1, 1, 1])
    assert negative_share([rec]) == 0.5
    # asked after steps 1, 3 and 4: +1 followed twice (steps 2 and 5), -1 once (step 4)
    assert plus_after_asking([rec]) == pytest.approx(2 / 3)
    assert plus_after_asking([_run([1, 1, -1])]) is None  # the last step's advice is never used
    # pooled over runs, not averaged per run
    assert negative_share([rec, _run([1, 1])]) == pytest.approx(3 / 8)


def test_kind_ratios_are_each_kind_over_the_stored_cells():
    kinds = list(STUDY_CELL_KINDS)
    energy = np.array([{"stored": 100.0, "light-noise": 110.0, "occluded": 150.0, "heavy-noise": 300.0}[k] for k in kinds])
    visits = np.full(20, 2)
    rec = _run([1, -1], energy=energy * visits, visits=visits, kinds=kinds)
    assert kind_ratios([rec]) == pytest.approx({"light-noise": 1.1, "occluded": 1.5, "heavy-noise": 3.0})
    # a second run that never perceived cell 2 (heavy): cell 2's mean is run 1's alone
    visits2 = visits.copy()
    visits2[2] = 0
    other = _run([1, 1], energy=energy * visits2 * 2, visits=visits2, kinds=kinds, run=1)
    means = per_cell_energy([rec, other])
    assert means[2] == 300.0 and means[0] == 150.0
    # stored 150 (both runs), heavy (4 cells at 450, cell 2 at 300) / 5 = 420
    assert kind_ratios([rec, other]) == pytest.approx({"light-noise": 1.1, "occluded": 1.5, "heavy-noise": 2.8})


def test_kind_ratios_need_the_cell_kinds():
    assert kind_ratios([_run([1])]) == {"light-noise": None, "occluded": None, "heavy-noise": None}
    no_heavy = ["stored" if k == "stored" else "occluded" for k in STUDY_CELL_KINDS]
    ratios = kind_ratios([_run([1], kinds=no_heavy)])
    assert ratios["heavy-noise"] is None and ratios["light-noise"] is None and ratios["occluded"] > 1


def test_rank_correlation_over_the_cells_known_in_both():
    a = [1.0, 2.0, 3.0, 4.0, None]
    assert rank_correlation(a, [10, 20, 30, 40, 0]) == pytest.approx(1.0)
    assert rank_correlation(a, [4, 3, 2, 1, 99]) == pytest.approx(-1.0)
    assert rank_correlation([1.0, None], [1.0, 2.0]) is None


def test_rank_correlation_is_scipys_to_the_bit():
    """The same figure as scipy.stats.spearmanr (ties, NaN and constant sides included), without its import."""
    stats = pytest.importorskip("scipy.stats")
    rng = np.random.default_rng(7)
    for k in range(400):
        n = int(rng.integers(3, 21))
        a = rng.integers(0, 5, n).astype(float) if k % 3 == 0 else rng.normal(size=n)
        b = rng.integers(0, 3, n).astype(float) if k % 2 == 0 else rng.normal(size=n) * 40
        if k % 50 == 0:
            a[1] = np.nan
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # scipy warns of a constant side
            rho = stats.spearmanr(a, b).statistic
        assert rank_correlation(list(a), list(b)) == (None if np.isnan(rho) else float(rho)), (a, b)


def test_statistics_and_their_gaps_to_a_target():
    runs = {
        "reliable": [_run([1, 1, -1, 1], kinds=STUDY_CELL_KINDS)],
        "random": [_run([-1, -1, 1, -1], kinds=STUDY_CELL_KINDS, instructor="random")],
    }
    stats = statistics(runs)
    assert list(stats["negative_share"]) == ["random", "reliable"]  # the paper's order
    assert stats["negative_share"] == {"random": 0.75, "reliable": 0.25}
    assert len(stats["per_cell_energy"]) == 20 and stats["runs"] == {"random": 1, "reliable": 1}
    target = {**stats, "negative_share": {"random": 0.5, "reliable": 0.25, "less-reliable": 0.4}}
    residuals = gaps(stats, target)
    assert residuals["negative_share.random"] == pytest.approx(0.5)
    assert residuals["negative_share.reliable"] == 0.0
    assert "negative_share.less-reliable" not in residuals  # not run: nothing to compare
    assert residuals["kind_ratios.heavy-noise"] == 0.0


def test_against_study_puts_table_i_beside_the_paper(make_run):
    runs = {name: [make_run(name, k, seed=k, p_up=0.6) for k in range(2)] for name in ("random", "reliable", "mixed")}
    section = against_study(runs, summarize(runs), None)
    assert list(section["table_i"]) == ["random", "reliable"]  # the paper has no mixed instructor
    assert section["table_i"]["reliable"]["paper"] == {**TABLE_I["reliable"], "runs": 5}
    assert section["table_i"]["random"]["simulated"]["runs"] == 2
    assert section["recorded"] is None and section["gaps"] == {} and section["rank_correlation"] is None
    assert section["study_shape"]


# --- records and reports -------------------------------------------------------------------


def test_run_records_keep_their_cell_kinds(tmp_path):
    rec = _run([1, -1], kinds=STUDY_CELL_KINDS)
    assert RunRecord.load(rec.save(tmp_path / "run_0.json")).cell_kinds == STUDY_CELL_KINDS
    assert RunRecord.from_dict({**rec.to_dict(), "cell_kinds": None}).cell_kinds is None
    with pytest.raises(RecordError, match="cell_kinds must name the kind of each of the 20 cells"):
        RunRecord.from_dict({**rec.to_dict(), "cell_kinds": ["stored"] * 19})


def test_reports_from_runs_stand_them_against_the_study(tmp_path, study_root, make_run):
    for i, name in enumerate(("random", "less-reliable", "reliable")):
        for k in range(2):
            rec = make_run(name, k, seed=10 * i + k, p_up=0.5 + 0.1 * i)
            rec.cell_kinds = list(STUDY_CELL_KINDS)
            rec.save(tmp_path / "runs" / name / f"run_{k}.json")
    summary = analyze(tmp_path, tmp_path / "out", study_data=study_root / "Data")
    section = summary["against_study"]
    assert section["recorded"]["path"] == str((study_root / "Data").resolve())
    assert -1.0 <= section["rank_correlation"] <= 1.0
    report = (tmp_path / "out" / "report.md").read_text(encoding="utf-8")
    assert "## Against the study's robot" in report
    assert f"{summary['instructors']['reliable']['avg']:.1f} / 105.2" in report
    heavy = section["simulated"]["kind_ratios"]["heavy-noise"]
    assert f"| mean energy, heavy noise / stored cells | {heavy:.2f} | 2.25 |" in report
    assert "| P(+1 on the step after asking), Reliable |" in report and "| 0.77 |" in report
    assert f"per-cell means: **{section['rank_correlation']:.2f}**" in report


def test_a_scene_of_another_shape_gets_no_per_cell_comparison(tmp_path, study_root, make_run):
    rec = make_run("reliable", 0, seed=3, p_up=0.7)
    rec.stored_cells = [0, 1]
    rec.save(tmp_path / "runs" / "reliable" / "run_0.json")
    summary = analyze(tmp_path, tmp_path / "out", study_data=study_root / "Data")
    assert summary["against_study"]["rank_correlation"] is None
    report = (tmp_path / "out" / "report.md").read_text(encoding="utf-8")
    assert "does not have the study's shape" in report
    assert "do not say what each cell shows" in report
