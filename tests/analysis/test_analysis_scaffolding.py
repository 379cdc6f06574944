"""The robot-robot scaffolding study: its recorded figures reproduced, the summary's shape, the report.

The recorded folder (``../shared/tcds2022``, or $TRUSTLAB_TCDS_DATA) is read where present;
the shape, report and error tests use synthetic runs and run without it.
"""

from __future__ import annotations

import json
import os
import pickle
import re
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread
from typer.testing import CliRunner

from domain.records import AnalysisError, DataNotFound, RecordError
from trustlab.analysis.folder import analyze
from trustlab.analysis.scaffolding import (
    CONDITION_FOLDERS,
    RECORDED,
    RECORDED_INSTRUCTORS,
    ScaffoldRun,
    summarize_conditions,
    tom_suggestions,
    write_outputs,
)
from trustlab.analysis.study import safe_load

REPO = Path(__file__).resolve().parents[2]

PNG = b"\x89PNG\r\n\x1a\n"
STAT_FIELDS = {"final_rewards", "avg", "std", "min", "max", "suggestions"}


def _tcds_root() -> Path:
    return Path(os.environ.get("TRUSTLAB_TCDS_DATA", REPO / ".." / "shared" / "tcds2022")).resolve()


@pytest.fixture(scope="module")
def tcds_root() -> Path:
    root = _tcds_root()
    if not (root / "Data").is_dir():
        pytest.skip(
            f"the scaffolding study's recordings are absent ({root}/Data); set TRUSTLAB_TCDS_DATA to their folder"
        )
    return root


@pytest.fixture(scope="module")
def recorded(tcds_root, tmp_path_factory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("tcds")
    return out, analyze(tcds_root / "Data", out, seed=0)


def _shown(s: dict) -> str:
    return f"{s['avg']:.1f} ± {s['std']:.1f}"


def test_the_recorded_figures_come_out_exactly(recorded):
    _, summary = recorded
    conds = summary["conditions"]
    assert list(conds) == ["caregiver-tom", "caregiver-base", "trust-transfer"]  # no caregiver-trust recorded
    assert {c: _shown(s) for c, s in conds.items()} == {
        "caregiver-tom": "78.0 ± 23.9", "caregiver-base": "39.0 ± 13.8", "trust-transfer": "45.8 ± 11.1",
    }  # fmt: skip
    assert summary["best"] == "caregiver-tom"
    ins = summary["instructors"]
    assert {n: _shown(s) for n, s in ins.items()} == {
        "reliable": "104.2 ± 20.2", "less-reliable": "83.0 ± 16.7", "random": "69.4 ± 20.3",
    }  # fmt: skip
    for s in ins.values():
        assert s["runs"] == 10 and s["steps"] == [498] * 10 and s["std_ddof"] == 1
        assert s["std"] == pytest.approx(np.std(s["final_rewards"], ddof=1))
    assert all(c["agree"] for part in ("conditions", "instructors") for c in summary["recorded"][part].values())
    assert summary["trust_component"] == {"instructor": "reliable", "run": 3, "final_reward": 126.0}


def test_the_readme_figures_are_the_transcribed_ones(tcds_root):
    text = " ".join((tcds_root / "README.md").read_text(encoding="utf-8").split())
    phrases = {
        "caregiver-tom": "with the theory-of-mind caregiver", "caregiver-base": "with the base caregiver",
        "trust-transfer": "alone with trust transfer", "reliable": "reliable", "less-reliable": "less reliable",
        "random": "random",
    }  # fmt: skip
    for name, ref in {**RECORDED, **RECORDED_INSTRUCTORS}.items():
        figure = rf"(?<![\w-]){re.escape(phrases[name])} {ref['avg']:.1f} ± {ref['std']:.1f}"
        assert re.search(figure, text), name


def test_suggestions_and_final_rewards_are_read_from_the_pickles(recorded, tcds_root):
    _, summary = recorded
    data = tcds_root / "Data"
    suggestions = {"trust_update_tom": "all_states_pepper", "base": "bot_states_pepper"}
    for folder, name in CONDITION_FOLDERS.items():
        s = summary["conditions"][name]
        assert set(s) == STAT_FIELDS
        finals = [safe_load(data / folder / f"reward_trace_{k}.pkl")[-1] for k in range(10)]
        assert s["final_rewards"] == [float(f) for f in finals]
        given = sum(len(safe_load(data / folder / f"{suggestions[folder]}_{k}.pkl")) for k in range(10)) \
            if folder in suggestions else 0  # fmt: skip
        assert s["suggestions"] == given
    assert summary["conditions"]["trust-transfer"]["suggestions"] == 0
    assert set(summary["caregivers"]) == {"caregiver-tom", "caregiver-base"}


def test_the_theory_of_mind_sums_the_learners_rewards(tcds_root):
    folder = tcds_root / "Data" / "trust_update_tom"
    for k in range(10):
        tom = safe_load(folder / f"tom_mat_{k}.pkl")
        assert tom.sum() == safe_load(folder / f"reward_trace_{k}.pkl")[-1]


def test_the_recorded_report_shows_its_figures(recorded):
    out, summary = recorded
    assert json.loads((out / "summary.json").read_text()) == json.loads(json.dumps(summary))
    report = (out / "report.md").read_text(encoding="utf-8")
    tom_row = next(ln for ln in report.splitlines() if ln.startswith("| theory-of-mind caregiver"))
    assert tom_row.startswith("| theory-of-mind caregiver (`caregiver-tom`) | 10 | 52.0 | 122.0 | 23.9 | 78.0 |")
    assert tom_row.endswith("| 1100 | 78.0 ± 23.9 |")
    assert "sample standard deviation (ddof 1)" in report.split("## The instructors' runs")[1]
    assert "reliable 104.2 ± 20.2" in report and "near 50" in report
    assert "| theory-of-mind caregiver > base caregiver | 39.0 | 0.0001 | significant |" in report
    assert "| trust transfer (no caregiver) > base caregiver | 6.8 |" in report
    _assert_pngs(out, report, at_least=5 + 3 + 3 * 3)
    for name in ("final_rewards", "mean_cumulative_reward", "td_error_abs", "q_matrices", "tom_matrix"):
        assert f"figures/{name}.png" in report


def _assert_pngs(out: Path, report: str, *, at_least: int) -> None:
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report)
    assert len(links) >= at_least
    for link in links:
        assert (out / link).read_bytes().startswith(PNG), link
        image = imread(out / link)
        assert image.ndim == 3 and image.shape[1] > 400, link
        assert image[..., :3].std() > 0.05, link  # something is drawn


def _runs(make_run, condition: str, p_up: float, *, seed: int, n: int = 4, caregiver: bool = True, tom: bool = False):
    runs = []
    for k in range(n):
        learner = make_run(condition, k, seed=seed + k, p_up=p_up, ask=0 if not caregiver else 0.4)
        pepper = make_run(condition, k, seed=seed + 50 + k, p_up=0.5, ask=0) if caregiver else None
        matrix = np.random.default_rng(seed + k).integers(-2, 4, size=(20, 20)) if tom else None
        runs.append(ScaffoldRun(condition, learner, pepper, matrix))
    return runs


@pytest.fixture
def simulated(make_run):
    return {
        "trust-transfer": _runs(make_run, "trust-transfer", 0.55, seed=300, caregiver=False),
        "caregiver-base": _runs(make_run, "caregiver-base", 0.5, seed=200),
        "caregiver-tom": _runs(make_run, "caregiver-tom", 0.8, seed=100, tom=True),
    }


def test_the_summary_has_the_design_shape(simulated):
    s = summarize_conditions(simulated, seed=4)
    assert list(s["conditions"]) == ["caregiver-tom", "caregiver-base", "trust-transfer"]  # report order
    for name, c in s["conditions"].items():
        assert set(c) == STAT_FIELDS
        finals = [r.learner.final_reward for r in simulated[name]]
        assert c["final_rewards"] == finals and c["min"] == min(finals) and c["max"] == max(finals)
        assert c["std"] == pytest.approx(np.std(finals, ddof=1))
        assert c["suggestions"] == sum(len(r.learner.suggestions) for r in simulated[name])
    assert s["conditions"]["trust-transfer"]["suggestions"] == 0
    assert s["best"] == max(s["conditions"], key=lambda n: s["conditions"][n]["avg"])
    pairs = {(t["a"], t["b"]) for t in s["statistics"]["permutation_tests"]}
    assert pairs == {("caregiver-tom", "caregiver-base"), ("caregiver-tom", "trust-transfer"),
                     ("caregiver-base", "trust-transfer")}  # fmt: skip
    assert all(0 < t["p_value"] <= 1 and t["exact"] for t in s["statistics"]["permutation_tests"])  # 4 vs 4
    for name, (lo, hi) in s["statistics"]["ci95"].items():
        assert lo <= s["conditions"][name]["avg"] <= hi
    assert set(s["caregivers"]) == {"caregiver-tom", "caregiver-base"}
    assert summarize_conditions(simulated, seed=4) == s  # seeded
    json.dumps(s)


def test_simulated_runs_get_the_same_report_and_figures(simulated, tmp_path):
    summary = summarize_conditions(simulated, seed=0)
    report_path = write_outputs(summary, simulated, {}, tmp_path)
    report = report_path.read_text(encoding="utf-8")
    assert "## Permutation tests between conditions" in report and "## The instructors' runs" not in report
    _assert_pngs(tmp_path, report, at_least=5)
    assert json.loads((tmp_path / "summary.json").read_text())["best"] == summary["best"]


def test_the_theory_of_mind_suggests_only_positive_rows():
    tom = np.zeros((3, 3))
    tom[0, 2], tom[1, 0], tom[1, 1], tom[2, 1] = 4, -1, 0, 2
    assert tom_suggestions(tom).tolist() == [2, -1, 1]


def test_bad_runs_are_named(make_run):
    learner = make_run("caregiver-tom", 0, seed=1, p_up=0.6)
    with pytest.raises(RecordError, match="unknown condition 'caregiver-x'"):
        ScaffoldRun("caregiver-x", learner)
    with pytest.raises(RecordError, match=r"theory-of-mind matrix has shape \(3, 3\)"):
        ScaffoldRun("caregiver-tom", learner, tom=np.zeros((3, 3)))
    with pytest.raises(AnalysisError, match="filed under 'caregiver-base'"):
        summarize_conditions({"caregiver-base": [ScaffoldRun("caregiver-tom", learner)]})
    with pytest.raises(AnalysisError, match="no runs"):
        summarize_conditions({})


def test_a_folder_of_neither_study_is_a_clear_error(tmp_path):
    (tmp_path / "something_else").mkdir()
    with pytest.raises(DataNotFound, match="nor its successor's \\(trust_update_tom/, base/, trust_transfer_nao/\\)"):
        analyze(tmp_path, tmp_path / "out")
    from trustlab.cli import app

    result = CliRunner().invoke(app, ["analyze", str(tmp_path), "--out", str(tmp_path / "out")])
    assert result.exit_code == 1 and "neither a results folder" in result.output
    assert not (tmp_path / "out" / "summary.json").exists()


def test_an_incomplete_condition_folder_names_the_missing_files(tmp_path):
    folder = tmp_path / "Data" / "trust_transfer_nao"
    folder.mkdir(parents=True)
    with pytest.raises(DataNotFound, match="trust_transfer_nao: no runs"):
        analyze(tmp_path, tmp_path / "out")
    (folder / "reward_trace_0.pkl").write_bytes(pickle.dumps(list(range(5)), protocol=2))
    with pytest.raises(DataNotFound, match=r"run 0 is incomplete, missing td_error_trace_0\.pkl"):
        analyze(tmp_path / "Data", tmp_path / "out")
