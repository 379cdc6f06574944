"""The TD error as the study recorded it (after the update), and Fig. 6 on its scale, against its recordings."""

from __future__ import annotations

import numpy as np
from matplotlib.image import imread

from domain.sarsa import LearnerParams, td_error_after
from trustlab.analysis.figures import STUDY_TD_TOP, td_magnitude
from trustlab.analysis.study import load_study


def test_the_study_recorded_its_td_error_after_the_update(study_root):
    """At a run's first step both Q values are still initial (in [q_low, q_high)): the TD error
    before the update lies in r + [0.2, 0.34], after it in (1 - mu) times that. Every recorded
    run's first value is in the second range, none in the first."""
    params = LearnerParams()
    for records in load_study(study_root / "Data").values():
        for rec in records:
            r = rec.cumulative[0]
            before = (r + params.gamma * params.q_low - params.q_high, r + params.gamma * params.q_high - params.q_low)
            after = tuple(td_error_after(td, False, params) for td in before)
            first = rec.td_errors_after[0]
            assert after[0] <= first <= after[1], (rec.instructor, rec.run, first, after)
            assert not before[0] <= first <= before[1]


def test_fig_6_of_the_recordings_fits_the_studys_axis_and_the_error_before_the_update_would_not(study_root):
    mu = LearnerParams().mu
    for name, records in load_study(study_root / "Data").items():
        curve = td_magnitude(records)
        assert curve.size == records[0].cumulative.size - 200 + 1
        assert 0.0 < curve.min() and curve.max() < STUDY_TD_TOP, name  # the study's plot: 0 to 0.18
        assert (curve / (1 - mu)).min() > STUDY_TD_TOP, name  # on the scale before the update: off its axis


def test_fig_6_is_drawn_from_the_error_after_the_update(make_run, tmp_path):
    """The same runs with their errors after the update scaled by 4: the figure changes, today's does not."""
    from trustlab.analysis.figures import render_all

    runs = {"reliable": [make_run("reliable", k, seed=k, p_up=0.7, steps=300) for k in range(3)]}
    first = render_all(runs, tmp_path / "a")
    for r in runs["reliable"]:
        r.td_errors_after = 4 * r.td_errors_after
    second = render_all(runs, tmp_path / "b")
    assert not np.array_equal(imread(first["td_error"]), imread(second["td_error"]))
    assert np.array_equal(imread(first["td_error_before"]), imread(second["td_error_before"]))
    expected = np.convolve(np.abs(np.mean([r.td_errors_after for r in runs["reliable"]], axis=0)),
                           np.ones(200) / 200, mode="valid")  # the study's own running average
    assert np.allclose(td_magnitude(runs["reliable"]), expected)


def test_runs_recorded_before_the_error_after_the_update_and_the_perception_still_analyse(make_run, tmp_path):
    from domain.records import run_path
    from trustlab.analysis.folder import analyze

    for name in ("reliable", "random"):
        for k in range(2):
            run = make_run(name, k, seed=k, p_up=0.6)
            run.td_errors_after = None  # a run file of an older agent: neither was recorded
            run.save(run_path(tmp_path / "results", name, k))
    summary = analyze(tmp_path / "results", tmp_path / "out")
    assert summary["perception"] is None
    report = (tmp_path / "out" / "report.md").read_text()
    assert "Perception: not recorded" in report
    assert (tmp_path / "out" / "figures" / "fig6_td_error.png").stat().st_size > 1000
    assert "td_error_before_update.png" in report
