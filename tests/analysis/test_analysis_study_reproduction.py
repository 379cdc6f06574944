"""The analysis of the study's own recordings reproduces its published tables and logs.

The published numbers are read from the paper's text; where the paper and the data
disagree the data win, and each such case is spelled out here (and in the report):

- Table I, random, std: the paper prints 18.3; the data give 18.356 (18.4 rounded).
- Table II, random run 2: the data also have the self-loop 11 the paper leaves out.
- Table II, less-reliable run 4: the data also have the self-loop 1 the paper leaves out.
- Section V ranks the final states' energy less-reliable > random > reliable; the mean
  energy along the final-state cycles ranks them random > less-reliable > reliable.
"""

from __future__ import annotations

import json
import re

import pytest

from domain.metrics import summarize
from trustlab.analysis import published
from trustlab.analysis.comparison import compare_with_paper, compare_with_policy_logs
from trustlab.analysis.folder import analyze
from trustlab.analysis.study import STUDY_STORED_CELLS, load_policy_logs, load_study

ORDER = ["random", "less-reliable", "reliable"]  # the paper's row/column order


def _table_before(text: str, caption: str) -> list[list[str]]:
    """The cells of the Markdown table printed just before ``caption``."""
    head = text[: text.index(caption)]
    lines = [ln.strip() for ln in head.rstrip().splitlines()]
    rows = []
    for ln in reversed(lines):
        if not ln.startswith("|"):
            if rows:
                break
            continue
        rows.append([c.strip() for c in ln.strip("|").split("|")])
    return [r for r in reversed(rows) if not all(set(c) <= set("-: ") for c in r)]


def _cycles(cell: str) -> tuple[list[list[int]], set[int]]:
    """``$0^*, 14, 6, [7]$`` -> ([[0, 14, 6], [7]], {0}): the bracket holds a further cycle."""
    cell = cell.strip("$ ")
    main, _, rest = cell.partition("[")
    groups = [g for g in (main, rest.rstrip("]")) if g.strip(" ,")]
    cycles = [[int(re.sub(r"\D", "", x)) for x in g.split(",") if x.strip()] for g in groups]
    stars = {int(m) for m in re.findall(r"(\d+)\^\*", cell)}
    return cycles, stars


@pytest.fixture(scope="module")
def study_summary(study_root):
    return summarize(load_study(study_root / "Data"))


@pytest.fixture(scope="module")
def paper_tables(paper_text):
    t1 = _table_before(paper_text, "TABLE I:")
    t2 = _table_before(paper_text, "TABLE II:")
    t3 = _table_before(paper_text, "TABLE III:")
    table_i = {
        name: dict(zip(("min", "max", "std", "avg", "interactions"), map(float, row[1:])))
        for name, row in zip(ORDER, [r for r in t1 if r[0].endswith("instructor")])
    }
    runs = [r for r in t2 if r[0].isdigit()]
    table_ii = {name: [_cycles(r[1 + i]) for r in runs] for i, name in enumerate(ORDER)}
    rows = [r for r in t3 if r[0].isdigit()]
    pct = next(r for r in t3 if r[0] == "%")
    table_iii = {
        name: {
            "correct": [int(r[1 + 2 * i]) for r in rows],
            "wrong": [int(r[2 + 2 * i]) for r in rows],
            "correct_pct": int(pct[1 + 2 * i].rstrip("%")),
        }
        for i, name in enumerate(ORDER)
    }
    return table_i, table_ii, table_iii


def test_the_transcribed_tables_match_the_paper(paper_tables):
    table_i, table_ii, table_iii = paper_tables
    assert table_i == published.TABLE_I
    assert {n: [c for c, _ in runs] for n, runs in table_ii.items()} == published.TABLE_II
    assert set().union(*(s for runs in table_ii.values() for _, s in runs)) == set(STUDY_STORED_CELLS)
    assert table_iii == published.TABLE_III


def test_table_i(study_summary, paper_tables):
    table_i = paper_tables[0]
    ins = study_summary["instructors"]
    assert list(ins) == ORDER
    for name in ORDER:
        got = {k: round(ins[name][k], 1) for k in ("min", "max", "std", "avg")}
        got["interactions"] = ins[name]["interactions"]
        want = dict(table_i[name])
        if name == "random":
            assert want["std"] == 18.3 and ins[name]["std"] == pytest.approx(18.3565, abs=1e-4)
            want["std"] = 18.4  # the data win: 18.3565 rounds to 18.4 (the paper truncated)
        assert got == want, name
    assert [ins[n]["interactions"] for n in ORDER] == [1063, 1024, 982]
    assert ins["reliable"]["final_rewards"] == [72, 124, 84, 126, 120]


def test_table_ii_cycles_per_run(study_summary, paper_tables):
    table_ii = paper_tables[1]
    extra = {("random", 1): [11], ("less-reliable", 3): [1]}  # self-loops the paper leaves out
    for name in ORDER:
        data = study_summary["instructors"][name]["final_states"]
        for k, ((paper_cycles, _), got) in enumerate(zip(table_ii[name], data)):
            want = {frozenset(c) for c in paper_cycles}
            want |= {frozenset(extra[name, k])} if (name, k) in extra else set()
            assert {frozenset(c) for c in got} == want, (name, k)
            for paper_cycle in paper_cycles:  # same order around the cycle, up to rotation
                match = next(c for c in got if set(c) == set(paper_cycle))
                i = match.index(paper_cycle[0])
                assert match[i:] + match[:i] == paper_cycle, (name, k)
    assert study_summary["instructors"]["less-reliable"]["self_loops"] == [[], [], [], [1, 17], []]


def test_table_iii(study_summary, paper_tables):
    for name, want in paper_tables[2].items():
        s = study_summary["instructors"][name]
        got = {"correct": s["correct"], "wrong": s["wrong"], "correct_pct": round(s["correct_pct"])}
        assert got == want, name


def test_greedy_policy_and_correct_flags_match_the_study_logs(study_summary, study_root):
    logs = load_policy_logs(study_root / "Logs")
    assert {n: len(v) for n, v in logs.items()} == {n: 5 for n in ORDER}
    for name in ORDER:
        s = study_summary["instructors"][name]
        for k, log in enumerate(logs[name]):
            assert s["policy"][k] == log["next_state"], (name, k)
            assert s["correct_by_state"][k] == log["correct"], (name, k)
    check = compare_with_policy_logs(study_summary, logs)
    assert (check["checked"], check["disagreements"]) == (600, [])


def test_the_comparison_finds_exactly_the_known_disagreements(study_summary):
    check = compare_with_paper(study_summary)
    found = {(d["table"], d["instructor"], d["run"], d["field"]) for d in check["disagreements"]}
    assert found == {
        ("Table I", "random", None, "std"),
        ("Table II", "random", 1, "final_states"),
        ("Table II", "less-reliable", 3, "final_states"),
        ("Section V", None, None, "final-state energy ranking"),
    }
    assert check["agree"] == check["checked"] - 4


def test_trust_goes_to_the_reliable_instructor(study_summary):
    d = study_summary["decision"]
    assert d["trusted"] == "reliable" and d["ranking"] == ["reliable", "less-reliable", "random"]
    assert d["test"]["exact"] and d["test"]["splits"] == 252
    assert d["test"]["p_value"] == pytest.approx(52 / 252)  # 105.2 vs 88.4 is not significant with 5 runs
    assert "cannot tell the two instructors apart" in d["statement"]


def test_analyze_study_writes_report_with_notes(study_root, tmp_path):
    summary = analyze(study_root / "Data", tmp_path)
    assert summary["source"]["kind"] == "study"
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["trusted"] == "reliable" and on_disk["instructors"]["reliable"]["interactions"] == 982
    report = (tmp_path / "report.md").read_text()
    assert "| Random | 5 | 40.0 | 92.0 | 18.4 | 72.8 |" in report
    assert "| 4 | 0* → 14 → 6 → 0* (664.9); 7 ⟲ (572.3) |" in report
    assert "| % | 86% | 14% | 86% | 14% | 91% | 9% |" in report
    notes = report[report.index("## Notes on the study's data") :]
    assert "the paper prints 18.3, the data give 18.356" in notes
    assert "Table II, random, run 2: the data also give the self-loop 11" in notes
    assert "Against the study's policy logs: 600 of 600 checked values agree." in notes
