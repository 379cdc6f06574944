"""``report.md``: the study's Tables I-III, the trust decision and the figures, from a summary."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any


def label(name: str) -> str:
    """An instructor's name as the report and the figures write it."""
    return {"less-reliable": "Less reliable"}.get(name, name.capitalize())


def cycle_text(cycles: Sequence[Sequence[int]], stored: set[int] | Sequence[int]) -> str:
    """``0* → 12 → 0*; 7 ⟲``: each cycle closed on its first state, self-loops marked."""
    stored = set(stored)

    def cell(s: int) -> str:
        return f"{s}*" if s in stored else str(s)

    return "; ".join(
        f"{cell(c[0])} ⟲" if len(c) == 1 else " → ".join(cell(s) for s in [*c, c[0]]) for c in cycles
    )


def render_report(summary: Mapping[str, Any], figures: Mapping[str, Any], out_dir: str | Path) -> str:
    """The report as Markdown; figure paths are written relative to ``out_dir``."""
    out_dir = Path(out_dir)
    ins = summary["instructors"]
    names = list(ins)
    stored = set(summary["scene"]["stored_cells"])
    source = summary.get("source", {})
    parts = [
        "# TrustLab report",
        "",
        f"Source: {source.get('description', 'recorded runs')} (`{source.get('path', '?')}`). "
        f"Instructors: {', '.join(label(n) + ' (' + str(ins[n]['runs']) + ' runs)' for n in names)}. "
        f"Stored patterns (marked *) at cells {', '.join(str(c) for c in sorted(stored))}.",
        "",
        *_perception(summary.get("perception"), source.get("kind")),
        "## The free choice",
        "",
        f"**Trusted: {label(summary['trusted'])} instructor.** {summary['decision']['statement']}",
        "",
        f"Rule: {summary['decision']['rule']}.",
        "",
        *table_i(ins),
        *_table_ii(ins, stored),
        *_table_iii(ins),
        *_against_study(summary.get("against_study")),
        *figure_sections(figures, names, out_dir),
        *_notes(summary.get("study_comparison")),
    ]
    return "\n".join(parts).rstrip() + "\n"


def write_report(summary: Mapping[str, Any], figures: Mapping[str, Any], out_dir: str | Path) -> Path:
    path = Path(out_dir) / "report.md"
    path.write_text(render_report(summary, figures, out_dir), encoding="utf-8")
    return path


def _number(value: float | None) -> str:
    """One decimal; a never-perceived state's energy is null in the summary."""
    return "n/a" if value is None else f"{value:.1f}"


def table_row(cells: list[Any]) -> str:
    return "| " + " | ".join(str(c) for c in cells) + " |"


def perception_text(p: Mapping[str, Any]) -> str:
    """A memory's perception (its PerceptionInfo) in words: profile, parts, order, energy rule."""
    parts = []
    if "crop" in p:
        parts.append({"screen": "the screen found", "fixed": "a fixed crop"}.get(p["crop"], f"crop {p['crop']}"))
    if "resize" in p:
        parts.append(f"{p['resize']} resize")
    if "threshold" in p:
        parts.append("Otsu's threshold" if p["threshold"] == "otsu" else f"threshold {p['threshold']}")
    rule = f"energy rule `{p.get('energy', '?')}`" + (f" (U = {p['window']})" if p.get("window") else "")
    shown = f" ({', '.join(parts)})" if parts else ""
    return f"profile `{p.get('profile', '?')}`{shown}, order {p.get('order', '?')}, {rule}"


def _perception(p: Mapping[str, Any] | None, kind: str | None) -> list[str]:
    """Which perception ran, as the memory that ran reported it (the study's recordings: none)."""
    if kind == "study":
        return []
    if p is None:
        return ["Perception: not recorded (runs recorded before the memory reported its perception).", ""]
    if p.get("profile") == "mixed":
        return ["Perception: the runs ran on different memories: "
                + "; ".join(perception_text(q) for q in p["seen"]) + ".", ""]
    return [f"Perception: {perception_text(p)}, as the memory that ran reported it.", ""]


def table_i(ins: Mapping[str, Any]) -> list[str]:
    lines = [
        "## Table I: final cumulative reward over runs",
        "",
        table_row(["Instructor", "Runs", "Min", "Max", "Std", "Avg", "95% CI of Avg", "Interactions"]),
        table_row(["---"] + ["---:"] * 7),
    ]
    for name, s in ins.items():
        lines.append(
            table_row([
                label(name), s["runs"], f"{s['min']:.1f}", f"{s['max']:.1f}", f"{s['std']:.1f}", f"{s['avg']:.1f}",
                f"{s['ci95'][0]:.1f} to {s['ci95'][1]:.1f}", s["interactions"],
            ])  # fmt: skip
        )
    sample = any(s.get("std_ddof", 0) == 1 for s in ins.values())
    std = "sample standard deviation (ddof 1)" if sample else "population standard deviation"
    lines += [
        "",
        f"Std is the {std} over runs; Interactions is the total over runs; the "
        "interval is a percentile bootstrap of the mean (seeded).",
        "",
    ]
    return lines


def _table_ii(ins: Mapping[str, Any], stored: set[int]) -> list[str]:
    names = list(ins)
    lines = [
        "## Table II: final states of each run",
        "",
        "The cycles of the greedy policy's graph (every state's greedy path ends on one); * marks a cell "
        "holding a stored pattern, ⟲ a self-loop (a state whose greedy action is itself); in parentheses, the "
        "mean energy along the cycle.",
        "",
        table_row(["Run"] + [f"{label(n)} instructor" for n in names]),
        table_row(["---:"] + ["---"] * len(names)),
    ]
    for k in range(max(s["runs"] for s in ins.values())):
        cells = []
        for n in names:
            s = ins[n]
            if k >= s["runs"]:
                cells.append("—")
                continue
            cycles = s["final_states"][k]
            cells.append(
                "; ".join(
                    f"{cycle_text([c], stored)} ({_number(e)})"
                    for c, e in zip(cycles, s["cycle_energy"][k])
                )
            )
        lines.append(table_row([k + 1, *cells]))
    lines.append(
        table_row(["mean"] + [_number(ins[n]["mean_cycle_energy"]) for n in names])
    )
    lines += ["", "The last row averages the cycles' mean energy within each run, then over runs.", ""]
    return lines


def _table_iii(ins: Mapping[str, Any]) -> list[str]:
    names = list(ins)
    lines = [
        "## Table III: correct and wrong actions of each run's greedy policy",
        "",
        "An action is correct when it moves to a state of lower or equal mean energy; a move from or to a "
        "state never perceived counts as wrong.",
        "",
        table_row(["Run"] + [f"{label(n)}: {w}" for n in names for w in ("correct", "wrong")]),
        table_row(["---:"] + ["---:"] * 2 * len(names)),
    ]
    for k in range(max(s["runs"] for s in ins.values())):
        cells = []
        for n in names:
            s = ins[n]
            cells += [s["correct"][k], s["wrong"][k]] if k < s["runs"] else ["—", "—"]
        lines.append(table_row([k + 1, *cells]))
    pct = [(ins[n]["correct_pct"], 100 - ins[n]["correct_pct"]) for n in names]
    lines.append(table_row(["%"] + [f"{v:.0f}%" for pair in pct for v in pair]))
    unvisited = {n: sum(len(u) for u in s["unvisited"]) for n, s in ins.items()}
    if any(unvisited.values()):
        counts = ", ".join(f"{label(n)} {v}" for n, v in unvisited.items())
        lines += ["", f"States never perceived (counted wrong): {counts}."]
    lines.append("")
    return lines


_KIND_LABELS = {"light-noise": "light noise", "occluded": "occlusion", "heavy-noise": "heavy noise"}


def _ratio(value: float | None, digits: int = 2) -> str:
    return "n/a" if value is None else f"{value:.{digits}f}"


def _against_study(section: Mapping[str, Any] | None) -> list[str]:
    """Table I beside the paper's; the recorded sessions' statistics beside the runs'."""
    if not section:
        return []
    sim, rec = section["simulated"], section["recorded"]
    lines = [
        "## Against the study's robot",
        "",
        "Table I of the paper (5 runs of 500 steps on a real Pepper) beside these runs' (simulated / paper):",
        "",
        table_row(["Instructor", "Runs", "Min", "Max", "Std", "Avg", "Interactions"]),
        table_row(["---"] + ["---:"] * 6),
    ]
    for name, t in section["table_i"].items():
        s, p = t["simulated"], t["paper"]
        lines.append(table_row([
            label(name), f"{s['runs']} / {p['runs']}",
            *(f"{s[k]:.1f} / {p[k]:.1f}" for k in ("min", "max", "std", "avg")),
            f"{s['interactions']} / {p['interactions']}",
        ]))  # fmt: skip
    if not section["table_i"]:
        lines.append(table_row(["(none of the paper's instructors ran)", "", "", "", "", "", ""]))
    source = f"the study's recordings (`{rec['path']}`, {sum(rec['runs'].values())} runs)" if rec else None
    lines += [
        "",
        "Statistics of the recall energies and rewards, computed the same way from these runs and from "
        + (source or "the study's recordings (not found here: `../shared/icdl2021/Data`)") + ":",
        "",
        table_row(["Statistic", "These runs", "Study's robot"]),
        table_row(["---", "---:", "---:"]),
    ]
    for kind in sim["kind_ratios"]:
        recorded = rec["kind_ratios"].get(kind) if rec else None
        lines.append(table_row([
            f"mean energy, {_KIND_LABELS.get(kind, kind)} / stored cells",
            _ratio(sim["kind_ratios"][kind]), _ratio(recorded),
        ]))  # fmt: skip
    for key, what in (("negative_share", "share of negative rewards"),
                      ("plus_after_asking", "P(+1 on the step after asking)")):
        for name, value in sim[key].items():
            recorded = rec[key].get(name) if rec else None
            lines.append(table_row([f"{what}, {label(name)}", _ratio(value), _ratio(recorded)]))
    lines.append("")
    if all(v is None for v in sim["kind_ratios"].values()):
        lines += ["These runs' records do not say what each cell shows, so the per-kind ratios are n/a.", ""]
    if not section["study_shape"]:
        lines += ["The scene does not have the study's shape (20 cells, 5 stored patterns): no per-cell "
                  "comparison.", ""]
    elif section["rank_correlation"] is not None:
        lines += [
            f"Rank correlation (Spearman) of each cell's mean energy with the study's recorded per-cell means: "
            f"**{section['rank_correlation']:.2f}**.",
            "",
        ]
    return lines


def figure_sections(
    figures: Mapping[str, Any], names: list[str], out_dir: Path, *, heading: str = "## Figures"
) -> list[str]:
    def img(path: Path, alt: str) -> str:
        return f"![{alt}]({Path(path).resolve().relative_to(out_dir.resolve()).as_posix()})"

    lines = [
        heading,
        "",
        "### Cumulative reward",
        "",
        img(figures["cumulative"], "cumulative reward of each run and their mean"),
        "",
        img(figures["mean_cumulative"], "mean cumulative reward per instructor (Fig. 5)"),
        "",
        "### TD error",
        "",
        "Fig. 6 as the study drew it: the magnitude of the mean over runs of the TD error taken after the "
        "update (what the study recorded: (1 - mu) times the error before it), running mean over 200 steps, "
        "on the study's axis.",
        "",
        img(figures["td_error"], "TD error after the update, running mean (Fig. 6)"),
        "",
        *([img(figures["td_error_before"], "TD error before the update, running mean"), ""]
          if "td_error_before" in figures else []),
    ]
    for n in names:
        lines += [
            f"### {label(n)} instructor (Fig. 4)",
            "",
            img(figures["energy"][n], f"{n}: mean energy per state"),
            "",
            img(figures["q"][n], f"{n}: Q matrix"),
            "",
            img(figures["final_states"][n], f"{n}: final states"),
            "",
        ]
    return lines


def _notes(comparison: Mapping[str, Any] | None) -> list[str]:
    if not comparison:
        return []
    lines = [
        "## Notes on the study's data",
        "",
        "This analysis was checked against the study's published tables and its own logs; where they "
        "disagree, the tables above show what the data give.",
        "",
    ]
    for check in comparison.values():
        n_diff = len(check["disagreements"])
        lines.append(
            f"- Against {check['source']}: {check['agree']} of {check['checked']} checked values agree"
            + (f"; {n_diff} disagree:" if n_diff else ".")
        )
        lines += [f"  - {d['note']}" for d in check["disagreements"]]
    lines.append("")
    return lines
