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

from .fit import SPACE, WEIGHTS, residuals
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
    for group in WEIGHTS:
        if isinstance(target[group], Mapping):
            for key, want in target[group].items():
                lines.append(f"| {_LABELS[group].format(key)} | {_fmt(simulated[group].get(key))} | {_fmt(want)} "
                             f"| {gaps[f'{group}.{key}']:+.0%} |")
        else:
            lines.append(f"| {_LABELS[group]} | {_fmt(simulated[group])} | {_fmt(target[group])} "
                         f"| {gaps[group]:+.0%} |")
    return lines


def write_report(out: Path, profile: Profile, simulated_runs: Mapping[str, Sequence[RunRecord]],
                 recorded_runs: Mapping[str, Sequence[RunRecord]], history: Sequence[Mapping[str, Any]],
                 elapsed: float) -> Path:
    figures = out / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    energy_figure(simulated_runs, recorded_runs, figures / "kind_energies.png")
    reward_figure(simulated_runs, recorded_runs, figures / "reward_traces.png")
    search_figure(history, figures / "search.png")
    cal = profile.calibration
    best = cal["point"]
    lines = [
        "# Calibration against the study's robot",
        "",
        f"{cal['trials']} trials of Optuna's TPE sampler (seed {cal['seed']}), each the full protocol "
        f"({cal['runs']} runs x {cal['iterations']} steps per instructor) on the core, perception `study`; "
        f"{elapsed / 60:.1f} minutes. Recorded sessions: `{cal['data']}`.",
        "",
        f"The profile: `{out / 'profile.json'}` (load it with `trustlab experiment --camera FILE`). "
        f"Objective {cal['objective']:.4f} (its mean over the seeds it ran on; weighted squared relative gaps; weights "
        + ", ".join(f"{k} {v:g}" for k, v in WEIGHTS.items()) + ").",
        "",
        "## Each statistic beside its target",
        "",
        *statistics_table(cal["statistics"], cal["targets"]),
        "",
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
        "| Parameter | Value | Searched in | What it is |",
        "| --- | ---: | --- | --- |",
        *(f"| {p.name} | {_fmt(best[p.name])} | [{p.low:g}, {p.high:g}]{' (log)' if p.log else ''} | {p.help} |"
          for p in SPACE),
        "",
        "## Figures",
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
