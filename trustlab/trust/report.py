"""The comparison's results folder: ``summary.json`` (DESIGN's shape), ``metrics.json`` (every
measure, with intervals), ``report.md`` and ``figures/`` (trust over time per model with its
interval, regret curves, reliability diagrams; the study's rule, ``cumulative``, in each)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from domain.trust.base import LEVEL

#: summary.json's measures, as DESIGN names them
LIVE_KEYS = ("identified_share", "steps_to_identify", "regret", "final_reward", "interactions", "brier")
OFFLINE_KEYS = ("identified_share", "steps_to_identify", "brier")
COLOURS = ("#444444", "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf")


def _mean(entry: dict[str, Any] | None) -> float | None:
    return None if entry is None else entry.get("mean")


def summary_of(metrics: dict[str, Any]) -> dict[str, Any]:
    return {"identified_share": _mean(metrics["identified_share"]),
            "steps_to_identify": metrics["steps_to_identify"]["median"],
            "regret": metrics.get("regret"), "final_reward": _mean(metrics.get("final_reward")),
            "interactions": _mean(metrics.get("interactions")), "brier": metrics["calibration"]["brier"]}


def write_results(opts: Any, live: dict[str, Any], offline: dict[str, Any], skipped: dict[str, str],
                  timing: dict[str, Any]) -> dict[str, Any]:
    out = Path(opts.out)
    summary = {
        "live": {name: {spec: {k: summary_of(m)[k] for k in LIVE_KEYS} for spec, m in s["metrics"].items()}
                 for name, s in live.items()},
        "offline": {name: {spec: {k: summary_of(m)[k] for k in OFFLINE_KEYS} for spec, m in d["metrics"].items()}
                    for name, d in offline.items()},
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=1), encoding="utf-8")
    details = {
        "options": {"scenarios": list(live), "models": list(opts.models), "runs": opts.runs,
                    "iterations": opts.iterations, "seed": opts.seed, "window": opts.window,
                    "address": opts.address, "level": LEVEL},
        "timing": timing,
        "live": {name: {"description": s["scenario"].description, "instructors": s["scenario"].labels,
                        "best": s["scenario"].best, "switch": s["scenario"].switch,
                        "true_rates": [[None if np.isnan(v) else float(v) for v in row] for row in s["rates"]],
                        "phases": s["phases"],
                        "oracle_final_reward": float(np.mean([t["rewards"].sum() for t in s["oracle"]])),
                        "models": {spec: {k: v for k, v in m.items() if k != "regret_curve"}
                                   for spec, m in s["metrics"].items()}}
                 for name, s in live.items()},
        "offline": {name: {"instructors": d["labels"], "models": d["metrics"]} for name, d in offline.items()},
        "offline_skipped": skipped,
    }
    (out / "metrics.json").write_text(json.dumps(details, indent=1), encoding="utf-8")
    figures = render_figures(live, offline, out / "figures")
    (out / "report.md").write_text(render_report(details, figures, out), encoding="utf-8")
    return summary


# -- figures ------------------------------------------------------------------------------------


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def render_figures(live: dict[str, Any], offline: dict[str, Any], folder: Path) -> dict[str, Path]:
    folder.mkdir(parents=True, exist_ok=True)
    paths = {}
    for name, s in live.items():
        paths[f"trust-{name}"] = trust_figure(name, s, folder / f"trust-{name}.png")
    if live:
        paths["regret"] = regret_figure(live, folder / "regret.png")
    paths["calibration"] = calibration_figure(live, offline, folder / "calibration.png")
    return paths


def trust_figure(name: str, s: dict[str, Any], path: Path) -> Path:
    """Each model's trust in each instructor over the run (mean over runs) with its interval (mean of
    the runs' interval ends), and each instructor's true rate of helpful advice (dashed)."""
    plt = _plt()
    specs, labels = list(s["traces"]), s["scenario"].labels
    fig, axes = plt.subplots(1, len(specs), figsize=(3.4 * len(specs), 3.2), sharey=True, squeeze=False)
    for ax, spec in zip(axes[0], specs):
        trust = np.mean([t["trust"] for t in s["traces"][spec]], axis=0)  # steps x instructors x 3
        steps = np.arange(1, trust.shape[0] + 1)
        for i, label in enumerate(labels):
            colour = COLOURS[(i + 1) % len(COLOURS)]
            ax.plot(steps, trust[:, i, 0], color=colour, lw=1.4, label=label)
            ax.fill_between(steps, trust[:, i, 1], trust[:, i, 2], color=colour, alpha=0.12, lw=0)
            for (lo, hi), row in zip(s["phases"], s["rates"]):
                if not np.isnan(row[i]):
                    ax.hlines(row[i], max(lo, 1), min(hi, steps[-1]), colors=colour, linestyles="dashed", lw=0.9)
        at = s["scenario"].switch_at(len(steps))
        if at is not None:
            ax.axvline(at, color="#999999", lw=0.8, ls=":")
        ax.set_title(spec + (" (the study's rule)" if spec == "cumulative" else ""), fontsize=9)
        ax.set_xlabel("step")
        ax.set_ylim(0, 1)
    axes[0][0].set_ylabel("trust: P(advice helps)")
    axes[0][-1].legend(fontsize=7, loc="lower right")
    fig.suptitle(f"{name}: trust over time (mean of {len(next(iter(s['traces'].values())))} runs, "
                 f"band: its {LEVEL:.0%} interval; dashed: true rate)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def regret_figure(live: dict[str, Any], path: Path) -> Path:
    plt = _plt()
    fig, axes = plt.subplots(1, len(live), figsize=(3.6 * len(live), 3.2), squeeze=False)
    for ax, (name, s) in zip(axes[0], live.items()):
        for k, (spec, m) in enumerate(s["metrics"].items()):
            curve = np.asarray(m["regret_curve"])
            ax.plot(np.arange(1, curve.size + 1), curve, color=COLOURS[k % len(COLOURS)], lw=1.3,
                    ls="--" if spec == "cumulative" else "-", label=spec)
        at = s["scenario"].switch_at(len(curve))
        if at is not None:
            ax.axvline(at, color="#999999", lw=0.8, ls=":")
        ax.axhline(0, color="#cccccc", lw=0.8)
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("step")
    axes[0][0].set_ylabel("cumulative regret vs the oracle")
    axes[0][-1].legend(fontsize=7)
    fig.suptitle("regret: the oracle's cumulative reward minus the model's, same seeds (mean over runs)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def calibration_figure(live: dict[str, Any], offline: dict[str, Any], path: Path) -> Path:
    plt = _plt()
    panels = [(f"live: {n}", s["metrics"]) for n, s in live.items()] + \
             [(f"offline: {n}", d["metrics"]) for n, d in offline.items()]
    fig, axes = plt.subplots(1, max(len(panels), 1), figsize=(3.2 * max(len(panels), 1), 3.3), squeeze=False)
    for k_ax, (ax, (title, metrics)) in enumerate(zip(axes[0], panels)):
        ax.plot([0, 1], [0, 1], color="#cccccc", lw=0.8)
        for k, (spec, m) in enumerate(metrics.items()):
            bins = m["calibration"]["bins"]
            if bins:
                ax.plot([b["forecast"] for b in bins], [b["observed"] for b in bins], marker="o", ms=3,
                        color=COLOURS[k % len(COLOURS)], ls="--" if spec == "cumulative" else "-", lw=1.1,
                        label=spec)
        ax.set_title(title, fontsize=9)
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1)
        ax.set_xlabel("trust when asked")
        if k_ax == 0:  # (each model's ECE is in the report's tables)
            ax.legend(fontsize=7, loc="lower right")
    axes[0][0].set_ylabel("share of advice that helped")
    fig.suptitle("reliability diagrams: trust in the instructor asked against its advice's outcome", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# -- report -------------------------------------------------------------------------------------


def _ci(entry: dict[str, Any] | None, fmt: str = "{:.2f}") -> str:
    if not entry or entry.get("mean") is None:
        return "-"
    return f"{fmt.format(entry['mean'])} [{fmt.format(entry['low'])}, {fmt.format(entry['high'])}]"


def _steps(entry: dict[str, Any]) -> str:
    if entry.get("median") is None:
        return f"never (0/{entry['of']})"
    return f"{entry['median']:.0f} ({entry['n']}/{entry['of']})"


def render_report(details: dict[str, Any], figures: dict[str, Path], out: Path) -> str:
    o, t = details["options"], details["timing"]
    where = f"Ray at {o['address']}" if o["address"] else f"{t['workers']} worker process(es)"
    lines = [
        "# Trust models compared on the same episodes", "",
        f"{len(o['models'])} models ({', '.join(o['models'])}) x {len(o['scenarios'])} scenarios x {o['runs']} runs x "
        f"{o['iterations']} steps, seed {o['seed']}, on the core ({where}); "
        f"live runs {t['live_seconds']:.1f} s ({t['live_steps'] / t['live_seconds']:,.0f} steps/s), "
        f"everything {t['seconds']:.1f} s.", "",
        f"A model has *identified* the best instructor at the first step after which its next {o['window']} "
        "choices are all the best one; *correct at the end*: the runs whose model trusts the best instructor "
        f"at the last step. Intervals: {o['level']:.0%} bootstrap over runs. Regret: the oracle's final "
        "cumulative reward (it always asks the best instructor, same seeds) minus the model's. Calibration: the "
        "trust in the instructor asked against whether its advice helped (the next reward was +1).", "",
    ]
    for name, s in details["live"].items():
        rates = ", ".join(f"{label} " + "/".join("-" if r[i] is None else f"{r[i]:.2f}" for r in s["true_rates"])
                          for i, label in enumerate(s["instructors"]))
        lines += [f"## Live: {name}", "", f"{s['description']}. Best: {s['best']}"
                  + (f", then {s['switch']['best']} from step {s['phases'][1][0]}" if s["switch"] else "")
                  + f". True rate of helpful advice{' (before / after the switch)' if s['switch'] else ''}: "
                  f"{rates}. The oracle's mean final reward: {s['oracle_final_reward']:.1f}.", ""]
        head = "| model | correct at the end | steps to identify (median, runs) | regret (final, area) |"
        rule = "| --- | --- | --- | --- |"
        if s["switch"]:
            head += " switch noticed after (median, of the runs on the old best) | regret after the switch |"
            rule += " --- | --- |"
        head += " false switches | final reward | interactions | Brier | log loss | ECE |"
        rule += " --- | --- | --- | --- | --- | --- |"
        lines += [head, rule]
        for spec, m in s["models"].items():
            row = (f"| {spec} | {_ci(m['identified_share'])} | {_steps(m['steps_to_identify'])} | "
                   f"{m['regret']:.1f} ({m['regret_area']:.0f}) |")
            if s["switch"]:
                row += f" {_steps(m['detection_delay'])} | {m['regret_after_switch']:.1f} |"
            c = m["calibration"]
            row += (f" {_ci(m['false_switches'], '{:.1f}')} | {_ci(m['final_reward'], '{:.1f}')} | "
                    f"{m['interactions']['mean']:.0f} | {c['brier']:.3f} | {c['log_loss']:.3f} | {c['ece']:.3f} |")
            lines.append(row)
        if s["switch"]:
            noticed = [(spec, m["detection_delay"]) for spec, m in s["models"].items() if m["detection_delay"]["n"]]
            noticed.sort(key=lambda x: x[1]["median"])
            said = "; ".join(f"{spec} in {d['median']:.0f} steps (median; mean {_ci(d, '{:.0f}')}, "
                             f"{d['n']}/{d['of']} runs)" for spec, d in noticed) or "none"
            lines += ["", "Who notices the switch (of the runs whose last choice before it was the old best: "
                      f"the steps until its choices stay on the new best), fastest first: {said}."]
        lines += ["", f"![trust over time]({figures[f'trust-{name}'].relative_to(out)})", ""]
    if "regret" in figures:
        lines += ["## Regret", "", f"![regret]({figures['regret'].relative_to(out)})", ""]
    lines += ["## Offline: the studies' recordings", ""]
    if details["offline"]:
        lines += ["Each recorded instructor run's interactions in order (the outcome of each advice: the next "
                  "reward), three instructors' runs interleaved in a seeded order and fed to each model; steps "
                  "count the outcomes fed.", "",
                  "| dataset | model | correct at the end | outcomes to identify (median, runs) | Brier | log loss "
                  "| ECE |",
                  "| --- | --- | --- | --- | --- | --- | --- |"]
        for name, d in details["offline"].items():
            for spec, m in d["models"].items():
                c = m["calibration"]
                lines.append(f"| {name} | {spec} | {_ci(m['identified_share'])} | {_steps(m['steps_to_identify'])} | "
                             f"{c['brier']:.3f} | {c['log_loss']:.3f} | {c['ece']:.3f} |")
    for name, why in details["offline_skipped"].items():
        lines.append(f"- {name}: skipped, {why}")
    lines += ["", "## Calibration", "", f"![reliability diagrams]({figures['calibration'].relative_to(out)})", ""]
    return "\n".join(lines)
