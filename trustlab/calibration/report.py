"""The calibration's report: each statistic beside its target, and figures of the fitted
profile's runs beside the recorded ones (per-kind energies, reward traces, the search)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from domain.metrics import instructor_order
from domain.records import RunRecord
from trustlab.analysis.against_study import KINDS
from trustlab.analysis.figures import save_figure
from trustlab.analysis.published import TABLE_I

from .fit import CELL_GROUPS, SPACE, STATISTIC_GROUPS, WEIGHTS, cell_terms, residuals
from .profile import Profile

_LABELS = {
    "kind_ratios": "mean energy, {} / stored cells",
    "negative_share": "share of negative rewards, {}",
    "plus_after_asking": "P(+1 on the step after asking), {}",
    "final_reward": "mean final cumulative reward (Table I), {}",
    "interactions": "interactions over the runs (Table I), {}",
    "cell_spread": "spread of a cell's mean energy across runs (mean CV)",
}


def relative_energies(runs: Mapping[str, Sequence[RunRecord]]) -> dict[str, np.ndarray]:
    """Per kind, each perceived cell's mean energy in a run over that run's stored cells' mean."""
    out: dict[str, list[float]] = {kind: [] for kind in ("stored", *KINDS)}
    for records in runs.values():
        for r in records:
            if r.cell_kinds is None:
                continue
            kinds = np.array(r.cell_kinds)
            means = np.where(r.visits > 0, r.energy_total / np.maximum(r.visits, 1), np.nan)
            stored = np.nanmean(means[kinds == "stored"])
            if not stored > 0:
                continue
            for kind in out:
                values = means[kinds == kind] / stored
                out[kind].extend(values[~np.isnan(values)].tolist())
    return {k: np.array(v) for k, v in out.items()}


def energy_figure(simulated: Mapping[str, Sequence[RunRecord]], recorded: Mapping[str, Sequence[RunRecord]],
                  path: Path) -> Path:
    fig = Figure(figsize=(7.5, 4.2))
    ax = fig.add_subplot()
    sim, rec = relative_energies(simulated), relative_energies(recorded)
    kinds = list(sim)
    positions = np.arange(len(kinds)) * 3.0
    for offset, data, colour, name in ((-0.5, rec, "#555555", "study's robot"), (0.5, sim, "#1f77b4", "simulated")):
        parts = ax.boxplot([data[k] if data[k].size else [np.nan] for k in kinds], positions=positions + offset,
                           widths=0.8, patch_artist=True, showfliers=False)
        for box in parts["boxes"]:
            box.set(facecolor=colour, alpha=0.55)
        ax.plot([], [], color=colour, lw=8, alpha=0.55, label=name)
    ax.set_xticks(positions, kinds)
    ax.set_ylabel("cell's mean energy / the run's stored cells'")
    ax.set_title("Per-kind recall energy: each cell in each run")
    ax.grid(alpha=0.3, axis="y")
    ax.legend()
    fig.tight_layout()
    return save_figure(fig, path)


def reward_figure(simulated: Mapping[str, Sequence[RunRecord]], recorded: Mapping[str, Sequence[RunRecord]],
                  path: Path) -> Path:
    names = instructor_order(list(simulated))
    fig = Figure(figsize=(11, 3.6))
    axes = fig.subplots(1, len(names), sharey=True)
    for ax, name in zip(np.atleast_1d(axes), names):
        for runs, colour, what in ((recorded, "#555555", "study's robot"), (simulated, "#1f77b4", "simulated")):
            for r in runs.get(name, []):
                ax.plot(r.cumulative, color=colour, alpha=0.25, lw=0.8)
            if runs.get(name):
                n = min(len(r.cumulative) for r in runs[name])
                ax.plot(np.mean([r.cumulative[:n] for r in runs[name]], axis=0), color=colour, lw=2, label=what)
        ax.set_title(name)
        ax.set_xlabel("step")
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].set_ylabel("cumulative reward")
    np.atleast_1d(axes)[0].legend()
    fig.tight_layout()
    return save_figure(fig, path)


def search_figure(history: Sequence[Mapping[str, Any]], path: Path) -> Path:
    fig = Figure(figsize=(6.5, 3.8))
    ax = fig.add_subplot()
    values = np.array([h["value"] for h in history])
    ax.plot(np.arange(1, values.size + 1), values, ".", color="#999999", label="trial")
    ax.plot(np.arange(1, values.size + 1), np.minimum.accumulate(values), color="#d62728", label="best so far")
    ax.set_yscale("log")
    ax.set_xlabel("trial")
    ax.set_ylabel("objective (weighted squared gaps)")
    ax.set_title("The search")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    return save_figure(fig, path)


def _fmt(value: Any) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, int):
        return str(value)
    return f"{value:.3g}" if abs(value) < 10 else f"{value:.1f}"


def statistics_table(simulated: Mapping[str, Any], target: Mapping[str, Any]) -> list[str]:
    gaps = residuals(simulated, target)
    lines = ["| Statistic | Calibrated | Study's robot | Gap |", "| --- | ---: | ---: | ---: |"]
    for group in STATISTIC_GROUPS:
        if isinstance(target[group], Mapping):
            for key, want in target[group].items():
                lines.append(f"| {_LABELS[group].format(key)} | {_fmt(simulated[group].get(key))} | {_fmt(want)} "
                             f"| {gaps[f'{group}.{key}']:+.0%} |")
        else:
            lines.append(f"| {_LABELS[group]} | {_fmt(simulated[group])} | {_fmt(target[group])} "
                         f"| {gaps[group]:+.0%} |")
    return lines


def _rho(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.2f}"


def cell_lines(simulated: Mapping[str, Any], target: Mapping[str, Any]) -> list[str]:
    """The per-cell terms of the chosen profile's run on the search's seed, and its cells."""
    if "per_cell_energy" not in target or "cell_kinds" not in target:
        return ["The calibrated scene's cells are not the study's (its kinds or its shape differ), so the "
                "objective holds no per-cell terms: the recorded per-cell means belong to the study's images.", ""]
    terms = cell_terms(simulated, target)
    sim, rec = simulated["per_cell_energy"], target["per_cell_energy"]
    lines = [f"Mean squared log ratio {terms['cell_log_ratio']:.3f}, Spearman rho "
             f"{1 - terms['cell_rank']:.2f} (the chosen profile on the search's seed; in sample).", "",
             "| Cell | Kind | Simulated | Study's robot | Ratio |", "| ---: | --- | ---: | ---: | ---: |"]
    for c, (kind, want) in enumerate(zip(target["cell_kinds"], rec)):
        have = sim[c]
        ratio = f"{have / want:.2f}" if have and want else "n/a"
        lines.append(f"| {c} | {kind} | {_fmt(have)} | {_fmt(want)} | {ratio} |")
    return [*lines, ""]


def cross_validation_lines(cv: Mapping[str, Any] | None) -> list[str]:
    if cv is None:
        return ["Not made: the calibrated scene's cells are not the study's, so its cells have no recorded "
                "means to hold out (run `trustlab calibrate --scene DIR` on the study's scene, from "
                "`trustlab scene import-study`).", ""]
    lines = [
        f"Four folds over the study's twenty cells; each holds out five (one cell of each kind, and a "
        f"second of one kind), every cell once. For each fold, of the search's {cv['trials']} trials the one "
        "whose objective over the other fifteen cells is lowest (the kinds' ratios and the per-cell terms "
        "taken over those fifteen; the behaviour's statistics as they are) predicts the five held out. "
        "**The folds reuse the search's trials:** their points were proposed by the search on the "
        "objective over all twenty cells, so the held-out cells did not choose a fold's trial but did "
        "steer where the search looked. Each trial is the search's seed.", "",
        f"Pooled rho over the twenty held-out predictions: **{_rho(cv['pooled_rho'])}**.", "",
        "| Fold | Held out | Trial | Objective on the other 15 | rho (5 cells) |",
        "| ---: | --- | ---: | ---: | ---: |",
    ]
    for f, fold in enumerate(cv["folds"]):
        lines.append(f"| {f} | {', '.join(map(str, fold['held_out']))} | {fold['trial']} | "
                     f"{fold['train_objective']:.3f} | {_rho(fold['rho'])} |")
    lines += ["", "| Cell | Kind | Fold | Predicted | Study's robot | Ratio |",
              "| ---: | --- | ---: | ---: | ---: | ---: |"]
    for row in cv["cells"]:
        have, want = row["simulated"], row["recorded"]
        ratio = f"{have / want:.2f}" if have and want else "n/a"
        lines.append(f"| {row['cell']} | {row['kind']} | {row['fold']} | {_fmt(have)} | {_fmt(want)} | {ratio} |")
    return [*lines, ""]


def later_lines(later: Mapping[str, Any]) -> list[str]:
    if not later.get("available"):
        return [f"Not made: {later.get('why')}.", ""]
    ratios = later["kind_ratios"]
    lines = [f"Pepper's later sessions (`{later['path']}`, runs 5-9 of each instructor, the same scene): "
             f"per-cell rho of the calibrated profile's run on the study's scene against them: "
             f"**{_rho(later['rho'])}**" + (f" ({later['why']})" if later.get("why") else "") + ". "
             f"Their per-cell means against the first study's: rho {_rho(later['rho_first_study'])}; "
             "their kinds over their stored cells: "
             + ", ".join(f"{k} {_fmt(v)}" for k, v in ratios.items()) + ".", ""]
    return lines


def protocol_lines(protocol: Mapping[str, Any]) -> list[str]:
    lines = [f"The calibrated profile, the full protocol ({protocol['runs']} runs x {protocol['iterations']} "
             f"steps per instructor) on seed {protocol['seed']} (not the search's, nor its rechecks').", ""]
    for name, scene in protocol["scenes"].items():
        label = "the built-in scene" if name == "built-in" else f"`{name}`"
        if scene["study_scene"]:
            label += " (the study's scene)"
        ratios = scene["kind_ratios"]
        lines += [f"On {label}: kinds over stored " + ", ".join(f"{k} {_fmt(v)}" for k, v in ratios.items())
                  + " (study's robot 1.06 / 1.28 / 2.25)"
                  + (f"; per-cell rho against the study's recordings {_rho(scene['rho'])}" if scene["study_scene"]
                     else "") + ".", "",
                  "| Instructor | min | max | std | avg | interactions | paper's avg | paper's interactions |",
                  "| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
        for n in instructor_order(list(scene["table_i"])):
            row, paper = scene["table_i"][n], TABLE_I.get(n, {})
            lines.append(f"| {n} | {row['min']:.0f} | {row['max']:.0f} | {row['std']:.1f} | {row['avg']:.1f} | "
                         f"{row['interactions']} | {_fmt(paper.get('avg'))} | {_fmt(paper.get('interactions'))} |")
        lines.append("")
    return lines


def write_report(out: Path, profile: Profile, simulated_runs: Mapping[str, Sequence[RunRecord]],
                 recorded_runs: Mapping[str, Sequence[RunRecord]], history: Sequence[Mapping[str, Any]],
                 timings: Mapping[str, float]) -> Path:
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    energy_figure(simulated_runs, recorded_runs, figures / "kind_energies.png")
    reward_figure(simulated_runs, recorded_runs, figures / "reward_traces.png")
    search_figure(history, figures / "search.png")
    cal = profile.calibration
    best = cal["point"]
    oos = cal
    rechecks = sum(len(f["seeds"]) - 1 for f in cal["finalists"])
    evaluations = cal["trials"] + rechecks
    scene = "the built-in scene" if cal["scene"] == "built-in" else f"the scene `{cal['scene']}`"
    groups = [*STATISTIC_GROUPS, *(CELL_GROUPS if oos["per_cell"] else ())]
    lines = [
        "# Calibration against the study's robot",
        "",
        f"{cal['trials']} trials of Optuna's TPE sampler (seed {cal['seed']}), each the full protocol "
        f"({cal['runs']} runs x {cal['iterations']} steps per instructor) on the core, perception `study`, on "
        f"{scene}; recorded sessions: `{cal['data']}`. The search and its {rechecks} rechecks took "
        f"{timings['search'] / 60:.1f} minutes ({timings['search'] / max(evaluations, 1):.1f} s per protocol, "
        f"{timings['search'] / max(cal['trials'], 1):.1f} s per trial with the rechecks shared out); the whole "
        f"calibration {timings['total'] / 60:.1f} minutes.",
        "",
        f"The profile: `{out / 'profile.json'}` (load it with `trustlab experiment --camera FILE`). "
        f"Objective {cal['objective']:.4f} (its mean over the seeds it ran on; weighted squared relative gaps"
        + (" plus the per-cell terms" if oos["per_cell"] else "") + "; weights "
        + ", ".join(f"{k} {WEIGHTS[k]:g}" for k in groups) + ").",
        "",
        "## Each statistic beside its target",
        "",
        *statistics_table(cal["statistics"], cal["targets"]),
        "",
        "## Each cell beside the study's",
        "",
        *cell_lines(cal["statistics"], cal["targets"]),
        "## Out of sample",
        "",
        "### (a) Cross-validation over cells",
        "",
        *cross_validation_lines(oos["cross_validation"]),
        "### (b) Pepper's later sessions",
        "",
        *later_lines(oos["later_sessions"]),
        "### (c) The full protocol, Table I beside the paper's",
        "",
        *protocol_lines(oos["protocol"]),
        "## The finalists, run again on other seeds",
        "",
        "The search ran every trial on seed " + str(cal["seed"]) + "; its best "
        + str(len(cal["finalists"])) + " ran again on other seeds, and the one with the lowest mean "
        "objective is the profile (the statistics above are its run on the search's seed).",
        "",
        "| Trial | Objective per seed | Mean |",
        "| ---: | --- | ---: |",
        *(f"| {f['trial']} | " + ", ".join(f"{s}: {v:.3f}" for s, v in zip(f["seeds"], f["values"]))
          + f" | {f['mean']:.3f}{' (chosen)' if f['params'] == best else ''} |" for f in cal["finalists"]),
        "",
        "## The fitted parameters",
        "",
        "The screen's place and size in the image are not fitted: the study's fixed crop framed the picture "
        "(`CameraModel`'s screen_fraction, pixel_aspect, screen_center). The other camera fields keep their "
        "defaults.",
        "",
        "| Parameter | Value | Searched in | What it is |",
        "| --- | ---: | --- | --- |",
        *(f"| {p.name} | {_fmt(best[p.name])} | [{p.low:g}, {p.high:g}]{' (log)' if p.log else ''} | {p.help} |"
          for p in SPACE),
        "",
        "## Figures",
        "",
        f"The calibrated scene's run on seed {oos['protocol']['seed']} beside the recordings.",
        "",
        "![per-kind energies, simulated beside recorded](figures/kind_energies.png)",
        "",
        "![cumulative reward traces, simulated beside recorded](figures/reward_traces.png)",
        "",
        "![the objective per trial](figures/search.png)",
        "",
    ]
    path = out / "report.md"
    path.write_text("\n".join(lines))
    return path
