"""Where the study's published tables and logs agree with an analysis of its data, and where not.

The data win: the report shows what the data give and lists each disagreement found here.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from domain.metrics import policy_cycles
from trustlab.analysis import published


def compare_with_paper(summary: Mapping[str, Any]) -> dict[str, Any]:
    """Check ``summary`` against the paper's Tables I-III; returns counts and the disagreements."""
    checks = _Checks("the paper")
    instructors = summary["instructors"]
    for name, pub in published.TABLE_I.items():
        if name not in instructors:
            continue
        s = instructors[name]
        for field in ("min", "max", "std", "avg"):
            data, paper = s[field], pub[field]
            shown = f"{data:.1f}"
            if float(shown) == paper:
                checks.agree()
                continue
            truncated = math.floor(data * 10) / 10 == paper
            how = " (the paper's value is the data's truncated, not rounded)" if truncated else ""
            checks.differ(
                "Table I", name, None, field, paper, round(data, 3),
                f"{field} of the final cumulative reward: the paper prints {paper:.1f}, the data give "
                f"{data:.3f}, {shown} to one decimal{how}",
            )  # fmt: skip
        _exact(checks, "Table I", name, None, "interactions", pub["interactions"], s["interactions"])
    for name, runs in published.TABLE_II.items():
        if name not in instructors:
            continue
        for k, (paper_cycles, data_cycles) in enumerate(zip(runs, instructors[name]["final_states"])):
            paper_set = {tuple(_canonical(c)) for c in paper_cycles}
            data_set = {tuple(c) for c in data_cycles}
            if paper_set == data_set:
                checks.agree()
                continue
            extra = [list(c) for c in sorted(data_set - paper_set)]
            lacking = [list(c) for c in sorted(paper_set - data_set)]
            parts = []
            if extra:
                parts.append(f"the data also give {', '.join(_describe(c) for c in extra)}, which the paper leaves out")
            if lacking:
                parts.append(f"the paper lists {', '.join(_describe(c) for c in lacking)}, which the data do not give")
            checks.differ("Table II", name, k, "final_states", paper_cycles, data_cycles, "; ".join(parts))
    for name, pub in published.TABLE_III.items():
        if name not in instructors:
            continue
        s = instructors[name]
        for field in ("correct", "wrong"):
            for k, (paper, data) in enumerate(zip(pub[field], s[field])):
                _exact(checks, "Table III", name, k, field, paper, data)
        _exact(checks, "Table III", name, None, "correct_pct", pub["correct_pct"], round(s["correct_pct"]))
    _energy_ranking(checks, instructors)
    return checks.result()


def compare_with_policy_logs(
    summary: Mapping[str, Any], logs: Mapping[str, Sequence[Mapping[str, list]]]
) -> dict[str, Any]:
    """Check each run's greedy policy and correct flags against the study's own policy logs."""
    checks = _Checks("the study's policy logs")
    instructors = summary["instructors"]
    for name, runs in logs.items():
        if name not in instructors:
            continue
        s = instructors[name]
        if len(runs) != s["runs"]:
            note = f"{len(runs)} logged runs, {s['runs']} recorded"
            checks.differ("policy logs", name, None, "runs", len(runs), s["runs"], note)
        for k, log in enumerate(runs[: s["runs"]]):
            policy, flags = s["policy"][k], s["correct_by_state"][k]
            if len(log["next_state"]) != len(policy):
                n_log, note = len(log["next_state"]), "different numbers of states"
                checks.differ("policy logs", name, k, "states", n_log, len(policy), note)
                continue
            for state, (want, got) in enumerate(zip(log["next_state"], policy)):
                _exact(checks, "policy logs", name, k, f"next state of {state}", want, got)
            for state, (want, got) in enumerate(zip(log["correct"], flags)):
                _exact(checks, "policy logs", name, k, f"correct flag of {state}", want, got)
            logged_cycles = policy_cycles(log["next_state"])
            if logged_cycles != s["final_states"][k]:
                checks.differ(
                    "policy logs", name, k, "final_states", logged_cycles, s["final_states"][k], "cycles differ"
                )
    return checks.result()


def _energy_ranking(checks: _Checks, instructors: Mapping[str, Any]) -> None:
    """Section V's ranking of the final states' energy, against the mean energy along the cycles."""
    energy = {n: s["mean_cycle_energy"] for n, s in instructors.items() if s["mean_cycle_energy"] is not None}
    names = [n for n in published.FINAL_STATE_ENERGY_RANKING if n in energy]
    if len(names) < 2:
        return
    data_rank = sorted(names, key=lambda n: -energy[n])
    if data_rank == names:
        checks.agree()
        return
    energies = ", ".join(f"{n} {energy[n]:.1f}" for n in data_rank)
    checks.differ(
        "Section V", None, None, "final-state energy ranking", names, data_rank,
        f"the paper ranks the average energy of the final states {' > '.join(names)}; the mean energy "
        f"along each run's final-state cycles (averaged over cycles, then runs) ranks them "
        f"{' > '.join(data_rank)} ({energies})",
    )  # fmt: skip


def _canonical(cycle: Sequence[int]) -> list[int]:
    cycle = list(cycle)
    low = cycle.index(min(cycle))
    return cycle[low:] + cycle[:low]


def _describe(cycle: Sequence[int]) -> str:
    if len(cycle) == 1:
        return f"the self-loop {cycle[0]}"
    return "the cycle " + " -> ".join(str(s) for s in [*cycle, cycle[0]])


def _exact(checks: _Checks, table: str, name: str, run: int | None, field: str, paper: Any, data: Any) -> None:
    if paper == data:
        checks.agree()
    else:
        note = f"{field}: {checks.source} says {paper}, the data give {data}"
        checks.differ(table, name, run, field, paper, data, note)


class _Checks:
    def __init__(self, source: str) -> None:
        self.source = source
        self.checked = 0
        self.disagreements: list[dict[str, Any]] = []

    def agree(self) -> None:
        self.checked += 1

    def differ(
        self, table: str, instructor: str | None, run: int | None, field: str, paper: Any, data: Any, note: str
    ) -> None:
        self.checked += 1
        where = ", ".join([table, *([instructor] if instructor else []), *([] if run is None else [f"run {run + 1}"])])
        self.disagreements.append(
            {
                "table": table,
                "instructor": instructor,
                "run": run,
                "field": field,
                "reference": paper,
                "data": data,
                "note": f"{where}: {note}.",
            }
        )

    def result(self) -> dict[str, Any]:
        return {
            "source": self.source,
            "checked": self.checked,
            "agree": self.checked - len(self.disagreements),
            "disagreements": self.disagreements,
        }
