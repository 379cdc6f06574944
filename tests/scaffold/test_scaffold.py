"""`trustlab scaffold` end to end through the CLI: a real small ablation on the core transport.

Few runs and steps (the defaults are the study's 10 x 298): the files, the summary's
format, determinism by seed, resume of a partial folder, and refusals.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from domain.caregiver import CaregiverStep
from domain.step import StepRecord
from trustlab.analysis.scaffolding import CONDITIONS
from trustlab.cli import app

SMALL = ["--runs", "2", "--iterations", "30", "--trust-runs", "2", "--trust-iterations", "40"]
STAT_FIELDS = {"final_rewards", "avg", "std", "min", "max", "suggestions"}
PNG = b"\x89PNG\r\n\x1a\n"


def scaffold(*args: str) -> tuple[int, str]:
    result = CliRunner().invoke(app, ["scaffold", *args])
    return result.exit_code, result.output


def _lines(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


@pytest.fixture(scope="module")
def first(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("scaffold") / "seed3"
    code, output = scaffold(*SMALL, "--seed", "3", "--out", str(out))
    assert code == 0, output
    return out


def test_it_writes_the_summary_report_figures_and_records(first):
    summary = json.loads((first / "summary.json").read_text())
    assert list(summary["conditions"]) == list(CONDITIONS)
    for name, s in summary["conditions"].items():
        assert STAT_FIELDS <= set(s)
        finals = [_lines(first / "runs" / name / f"run_{k}.steps.jsonl")[-1]["cumulative_reward"] for k in range(2)]
        assert s["final_rewards"] == finals
        assert s["avg"] == pytest.approx(np.mean(finals)) and s["std"] == pytest.approx(np.std(finals, ddof=1))
        assert (s["min"], s["max"]) == (min(finals), max(finals))
        asked = sum(r["asked"] for k in range(2) for r in _lines(first / "runs" / name / f"run_{k}.steps.jsonl"))
        assert s["suggestions"] == asked
    assert summary["conditions"]["trust-transfer"]["suggestions"] == 0  # alone: nobody to ask
    best = max(summary["conditions"].values(), key=lambda s: s["avg"])["avg"]
    assert summary["conditions"][summary["best"]]["avg"] == best
    assert summary["trust"]["kind"] == "learnt" and summary["trust"]["runs"] == 2
    assert summary["source"]["learner_robot"] == "sim:nao" and "trustlab scaffold" in summary["source"]["command"]
    tests = summary["statistics"]["permutation_tests"]
    assert len(tests) == 6 and all(0 < t["p_value"] <= 1 for t in tests)
    for png in ("final_rewards", "mean_cumulative_reward", "td_error_abs", "q_matrices", "tom_matrix"):
        assert (first / "figures" / f"{png}.png").read_bytes()[:8] == PNG
    report = (first / "report.md").read_text()
    assert "## Permutation tests between conditions" in report and "## Closing note" in report
    assert summary["source"]["command"] in report
    assert len(list((first / "trust" / "runs" / "reliable").glob("run_*.json"))) == 2


def test_the_step_records_are_the_agents_and_the_caregiver_follows_the_learner(first):
    # a one-instructor session's record: every field but the choosing sessions' two
    fields = [f.name for f in dataclasses.fields(StepRecord) if f.name not in ("asked_instructor", "trust")]
    cg_fields = [f.name for f in dataclasses.fields(CaregiverStep)]
    for name in CONDITIONS:
        steps = _lines(first / "runs" / name / "run_0.steps.jsonl")
        assert [list(s) for s in steps] == [fields] * 30
        assert [s["step"] for s in steps] == list(range(1, 31))
        record = json.loads((first / "runs" / name / "run_0.json").read_text())
        assert record["meta"]["robot"] == "sim:nao" and record["instructor"] == name
        if name == "trust-transfer":
            assert not (first / "runs" / name / "run_0.caregiver.json").exists()
            continue
        cg = _lines(first / "runs" / name / "run_0.caregiver.steps.jsonl")
        assert [list(s) for s in cg] == [cg_fields] * 30
        assert [(c["state"], c["action"], c["next_action"], c["learner_reward"]) for c in cg] == \
            [(s["state"], s["action"], s["next_action"], s["reward"]) for s in steps]
        assert [c["suggestion"] for c in cg] == [s["suggestion"] for s in steps]
        caregiver = json.loads((first / "runs" / name / "run_0.caregiver.json").read_text())
        assert caregiver["meta"]["robot"] == "sim:pepper"
        # the theory of mind sums the learner's rewards: its total is the learner's final reward
        assert np.sum(caregiver["meta"]["tom"]) == steps[-1]["cumulative_reward"]


def test_the_same_seed_gives_the_same_ablation_and_another_seed_another(first, tmp_path):
    code, output = scaffold(*SMALL, "--seed", "3", "--conditions", "caregiver-tom,trust-transfer",
                            "--out", str(tmp_path / "again"))
    assert code == 0, output
    for name in ("caregiver-tom", "trust-transfer"):
        for suffix in (".steps.jsonl", ".json"):
            assert (tmp_path / "again" / "runs" / name / f"run_1{suffix}").read_bytes() == \
                (first / "runs" / name / f"run_1{suffix}").read_bytes()
    code, output = scaffold(*SMALL, "--seed", "4", "--conditions", "caregiver-tom", "--out", str(tmp_path / "other"))
    assert code == 0, output
    assert (tmp_path / "other" / "runs" / "caregiver-tom" / "run_1.steps.jsonl").read_bytes() != \
        (first / "runs" / "caregiver-tom" / "run_1.steps.jsonl").read_bytes()


def test_a_partial_folder_resumes_to_the_same_result(first, tmp_path):
    partial = tmp_path / "partial"
    shutil.copytree(first, partial)
    for gone in ("summary.json", "report.md"):
        (partial / gone).unlink()
    shutil.rmtree(partial / "figures")
    # a run cut short: its record (written last) missing, its steps half written
    cut = partial / "runs" / "caregiver-base"
    (cut / "run_1.json").unlink()
    steps = (cut / "run_1.steps.jsonl").read_text().splitlines(keepends=True)
    (cut / "run_1.steps.jsonl").write_text("".join(steps[:10]))
    (partial / "runs" / "trust-transfer" / "run_0.json").unlink()
    (partial / "trust" / "runs" / "reliable" / "run_1.json").unlink()
    kept = (partial / "runs" / "caregiver-tom" / "run_0.json").stat().st_mtime_ns
    code, output = scaffold(*SMALL, "--seed", "3", "--out", str(partial))
    assert code == 0, output
    assert "resuming" in output
    assert (partial / "runs" / "caregiver-tom" / "run_0.json").stat().st_mtime_ns == kept
    assert json.loads((partial / "summary.json").read_text())["conditions"] == \
        json.loads((first / "summary.json").read_text())["conditions"]
    assert (cut / "run_1.steps.jsonl").read_bytes() == \
        (first / "runs" / "caregiver-base" / "run_1.steps.jsonl").read_bytes()


def test_a_given_trust_component_and_refusals(first, tmp_path):
    best = json.loads((first / "summary.json").read_text())["trust"]
    run_file = first / "trust" / "runs" / "reliable" / f"run_{best['run']}.json"
    np.save(tmp_path / "q.npy", np.asarray(json.loads(run_file.read_text())["q"]))
    for given in (run_file, tmp_path / "q.npy"):
        out = tmp_path / f"given-{given.suffix[1:]}"
        code, output = scaffold("--runs", "2", "--iterations", "30", "--seed", "3", "--conditions", "caregiver-trust",
                                "--trust", str(given), "--out", str(out))
        assert code == 0, output
        assert not (out / "trust").exists()  # nothing learnt
        # the same trust component as the one learnt: the same runs
        assert (out / "runs" / "caregiver-trust" / "run_1.steps.jsonl").read_bytes() == \
            (first / "runs" / "caregiver-trust" / "run_1.steps.jsonl").read_bytes()
    code, output = scaffold(*SMALL, "--seed", "4", "--out", str(first))
    assert code == 2 and "begun with other options" in output and "seed" in output
    code, output = scaffold("--conditions", "caregiver-x", "--out", str(tmp_path / "x"))
    assert code == 2 and "unknown conditions" in output
    np.save(tmp_path / "small.npy", np.zeros((4, 4)))
    code, output = scaffold("--runs", "1", "--iterations", "5", "--trust", str(tmp_path / "small.npy"),
                            "--out", str(tmp_path / "y"))
    assert code == 2 and "shape (4, 4)" in output
    code, output = scaffold("--learner", "tcp://127.0.0.1:9559", "--out", str(tmp_path / "z"))
    assert code == 2 and "simulated robot" in output


def test_the_trust_component_from_a_session_or_an_experiment_of_the_agent(tmp_path, monkeypatch):
    import asyncio

    from services.agent.schemas import ExperimentCreate
    from trustlab.core import core_system

    db = tmp_path / "agent.sqlite"

    async def experiment() -> tuple[str, list[dict]]:
        async with core_system(db=db) as (agent, _):
            info = await agent.create_experiment(ExperimentCreate(instructors=["reliable", "random"], runs=2,
                                                                  iterations=25, seed=5))
            while (info := await agent.experiment(info.id)).status != "done":
                assert info.status == "running", info
                await asyncio.sleep(0.05)
            return info.id, [await agent.record(s.id) for s in info.sessions]

    experiment_id, records = asyncio.run(experiment())
    reliable = [r for r in records if r["instructor"] == "reliable"]
    best = max(reliable, key=lambda r: r["cumulative"][-1])
    monkeypatch.setenv("TRUSTLAB_AGENT_DB", str(db))
    for given in (experiment_id, best["meta"]["session"]):
        out = tmp_path / f"from-{given}"
        code, output = scaffold("--runs", "1", "--iterations", "10", "--conditions", "trust-transfer",
                                "--trust", given, "--out", str(out))
        assert code == 0, output
        trust = json.loads((out / "summary.json").read_text())["trust"]
        assert (trust["kind"], trust["id"], trust["final_reward"]) == ("session", best["meta"]["session"],
                                                                      best["cumulative"][-1])
    code, output = scaffold("--runs", "1", "--iterations", "10", "--trust", "no-such-session",
                            "--out", str(tmp_path / "none"))
    assert code == 2 and "no file, folder, session or experiment" in output


def test_analyze_on_a_scaffold_folder_gives_its_summary_again(first, tmp_path):
    from trustlab.cli import app as cli

    result = CliRunner().invoke(cli, ["analyze", str(first), "--out", str(tmp_path / "again")])
    assert result.exit_code == 0, result.output
    assert "best: " in result.output
    again = json.loads((tmp_path / "again" / "summary.json").read_text())
    before = json.loads((first / "summary.json").read_text())
    assert {k: again[k] for k in ("conditions", "best", "statistics", "trust")} == \
        {k: before[k] for k in ("conditions", "best", "statistics", "trust")}
    assert (tmp_path / "again" / "figures" / "tom_matrix.png").is_file()


def test_one_run_each_gives_a_summary_and_report(tmp_path):
    """One run of each condition and one trust session: a std of one run (ddof 1) is 0, as a
    condition's, not a NaN that the report cannot print."""
    out = tmp_path / "one"
    code, output = scaffold("--runs", "1", "--iterations", "20", "--trust-runs", "1", "--trust-iterations", "30",
                            "--out", str(out))
    assert code == 0, output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["instructors"]["reliable"]["runs"] == 1 and summary["instructors"]["reliable"]["std"] == 0.0
    assert all(s["std"] == 0.0 for s in summary["conditions"].values())
    assert (out / "report.md").is_file()
