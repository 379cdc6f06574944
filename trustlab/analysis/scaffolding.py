"""Robot-robot scaffolding (the successor study, IEEE TCDS): its conditions' summary, report and figures.

A Pepper caregiver scaffolds a Nao learner on the first study's task. One run of one
condition is a :class:`ScaffoldRun`: the learner's :class:`RunRecord` (its suggestions are
the caregiver's), the caregiver's own record where it learnt alongside, and its theory of
mind. :func:`summarize_conditions` takes such runs, from the study's recordings
(:func:`load_scaffolding`) or from simulated runs, and gives ``summary.json``'s
``{"conditions": {name: {"final_rewards", "avg", "std", "min", "max", "suggestions"}},
"best": name}``; :func:`write_outputs` adds ``report.md`` and ``figures/*.png``.

The study's ``Data/`` folder also holds three folders of the first study's online
instructors (10 runs of 498 steps); they are summarized with the first study's code
(:func:`domain.metrics.summarize`), with the sample std the successor reports.
"""

from __future__ import annotations

import itertools
import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from domain.metrics import SIGNIFICANCE, summarize
from domain.records import AnalysisError, DataNotFound, RecordError, RunRecord
from domain.stats import bootstrap_ci, permutation_test, std
from trustlab.analysis.study import STUDY_STORED_CELLS, load_instructor_runs, load_run_files

#: the conditions in report order: caregivers with a theory of mind, the trust component, memory
#: and reward only; then the learner alone, starting from the trust component
CONDITIONS = ("caregiver-tom", "caregiver-trust", "caregiver-base", "trust-transfer")
CONDITION_LABELS = {
    "caregiver-tom": "theory-of-mind caregiver",
    "caregiver-trust": "trust caregiver",
    "caregiver-base": "base caregiver",
    "trust-transfer": "trust transfer (no caregiver)",
}
#: the study's condition folders -> conditions (the trust caregiver's files are not published)
CONDITION_FOLDERS = {
    "trust_update_tom": "caregiver-tom",
    "base": "caregiver-base",
    "trust_transfer_nao": "trust-transfer",
}
#: its folders of the first study's instructors -> instructor names, in the first study's table order
INSTRUCTOR_FOLDERS = {"bot_random": "random", "lessreliable_bot": "less-reliable", "reliable_bot": "reliable"}
#: the study's figures (``../shared/tcds2022/README.md``): final cumulative reward, mean and sample std
#: over 10 runs; reference values to set beside the analysis, never used to produce it
RECORDED: dict[str, dict[str, float]] = {
    "caregiver-tom": {"avg": 78.0, "std": 23.9},
    "caregiver-base": {"avg": 39.0, "std": 13.8},
    "trust-transfer": {"avg": 45.8, "std": 11.1},
}
RECORDED_INSTRUCTORS: dict[str, dict[str, float]] = {
    "reliable": {"avg": 104.2, "std": 20.2},
    "less-reliable": {"avg": 83.0, "std": 16.7},
    "random": {"avg": 69.4, "std": 20.3},
}
#: read off the study's figure only (its files are not published)
RECORDED_TRUST_CAREGIVER_NOTE = "the trust caregiver's runs end near 50 (figure only; files not published)"
TD_WINDOW = 150
#: the learner's files, and the caregiver's where it learnt alongside (``<name>_pepper_<run>.pkl``)
_ROBOT_FIELDS = ("reward_trace", "td_error_trace", "q_mat", "st_energy", "state_visits")
_SUGGESTIONS = {"caregiver-tom": "all_states_pepper", "caregiver-base": "bot_states_pepper"}


@dataclass
class ScaffoldRun:
    """One run of one condition.

    ``learner`` is Nao's record (``learner.suggestions`` are the caregiver's suggestions, in the
    order given; none for trust transfer), ``caregiver`` Pepper's own where it learnt alongside,
    ``tom[s, a]`` the caregiver's theory of mind: the learner's rewards summed per transition.
    """

    condition: str
    learner: RunRecord
    caregiver: RunRecord | None = None
    tom: np.ndarray | None = None

    def __post_init__(self) -> None:
        if self.condition not in CONDITIONS:
            raise RecordError(f"unknown condition {self.condition!r}; expected one of {', '.join(CONDITIONS)}")
        if self.tom is not None:
            n = self.learner.n_states
            self.tom = np.asarray(self.tom, dtype=np.float64)
            if self.tom.shape != (n, n):
                raise RecordError(
                    f"{self.condition} run {self.run}: theory-of-mind matrix has shape {self.tom.shape}, "
                    f"expected ({n}, {n})"
                )

    @property
    def run(self) -> int:
        return self.learner.run


# ---------------------------------------------------------------------------------------------
# the study's recordings


def find_scaffolding_dir(path: str | Path) -> Path | None:
    """The successor study's Data folder at ``path`` (or at ``path/Data``), else None."""
    path = Path(path)
    for candidate in (path, path / "Data"):
        if any((candidate / folder).is_dir() for folder in CONDITION_FOLDERS):
            return candidate
    return None


def load_scaffolding(data_dir: str | Path) -> tuple[dict[str, list[ScaffoldRun]], dict[str, list[RunRecord]]]:
    """The conditions' runs and the instructors' runs of the successor study's ``Data/`` folder.

    Either part holds the folders present (a condition folder at least).
    """
    data_dir = Path(data_dir)
    if find_scaffolding_dir(data_dir) != data_dir:
        raise DataNotFound(f"{data_dir}: none of the condition folders {', '.join(CONDITION_FOLDERS)}")
    conditions = {
        name: _load_condition(data_dir / folder, name)
        for folder, name in CONDITION_FOLDERS.items()
        if (data_dir / folder).is_dir()
    }
    instructors = {
        name: load_instructor_runs(data_dir / folder, name, source="tcds2022")
        for folder, name in INSTRUCTOR_FOLDERS.items()
        if (data_dir / folder).is_dir()
    }
    return conditions, instructors


def _load_condition(folder: Path, condition: str) -> list[ScaffoldRun]:
    pattern = re.compile(r"^reward_trace_(\d+)\.pkl$")
    runs = sorted(int(m.group(1)) for p in folder.iterdir() if (m := pattern.match(p.name)))
    if not runs:
        raise DataNotFound(f"{folder}: no runs (expected reward_trace_<run>.pkl and its companions)")
    if runs != list(range(len(runs))):
        raise DataNotFound(f"{folder}: runs {runs} are not numbered 0..{len(runs) - 1}")
    with_caregiver = condition in _SUGGESTIONS
    names = list(_ROBOT_FIELDS)
    if with_caregiver:
        names += [f"{n}_pepper" for n in _ROBOT_FIELDS] + [_SUGGESTIONS[condition]]
    if condition == "caregiver-tom":
        names.append("tom_mat")
    out = []
    for k in runs:
        raw = load_run_files(folder, names, k)
        try:
            suggestions = list(raw[_SUGGESTIONS[condition]]) if with_caregiver else []
            learner = _robot_record(raw, "", condition, k, suggestions, folder.name, "nao")
            caregiver = None
            if with_caregiver:
                caregiver = _robot_record(raw, "_pepper", condition, k, [], folder.name, "pepper")
            out.append(ScaffoldRun(condition, learner, caregiver, raw.get("tom_mat")))
        except (RecordError, TypeError, ValueError) as exc:
            raise RecordError(f"{folder}, run {k}: {exc}") from exc
    return out


def _robot_record(
    raw: Mapping[str, Any], suffix: str, condition: str, run: int, suggestions: list, folder: str, robot: str
) -> RunRecord:
    return RunRecord(
        instructor=condition,
        run=run,
        seed=None,
        cumulative=np.asarray(raw[f"reward_trace{suffix}"], dtype=np.float64),
        td_errors=np.asarray(raw[f"td_error_trace{suffix}"], dtype=np.float64),
        q=raw[f"q_mat{suffix}"],
        energy_total=raw[f"st_energy{suffix}"],
        visits=raw[f"state_visits{suffix}"],
        interactions=len(suggestions),
        suggestions=suggestions,
        stored_cells=STUDY_STORED_CELLS,
        meta={"source": "tcds2022", "folder": folder, "robot": robot},
    )


# ---------------------------------------------------------------------------------------------
# the summary


def condition_order(names: Sequence[str]) -> list[str]:
    return [c for c in CONDITIONS if c in names]


def final_reward_stats(finals: Sequence[float]) -> dict[str, Any]:
    """Final cumulative rewards, their mean, sample std (ddof 1, as the study), min and max."""
    finals = np.asarray(finals, dtype=np.float64)
    return {
        "final_rewards": finals.tolist(),
        "avg": float(finals.mean()),
        "std": std(finals, ddof=1),
        "min": float(finals.min()),
        "max": float(finals.max()),
    }


def summarize_conditions(runs: Mapping[str, Sequence[ScaffoldRun]], *, seed: int = 0) -> dict[str, Any]:
    """``{"conditions", "best", "caregivers", "statistics"}`` of the runs per condition.

    ``conditions[name]``: the learner's final rewards (run order), their statistics and
    ``suggestions``, the caregiver's suggestions summed over runs. ``best``: the highest mean
    (ties: the earlier condition of :data:`CONDITIONS`). ``caregivers``: the caregiver's own
    final rewards where it learnt alongside. ``statistics``: each condition's percentile
    bootstrap interval of the mean and a permutation test between each pair, seeded by ``seed``.
    """
    unknown = sorted(set(runs) - set(CONDITIONS))
    if unknown:
        raise AnalysisError(f"unknown conditions {unknown}; expected some of {', '.join(CONDITIONS)}")
    runs = {c: sorted(runs[c], key=lambda r: r.run) for c in condition_order([c for c in runs if runs[c]])}
    if not runs:
        raise AnalysisError("no runs to summarize")
    for name, recs in runs.items():
        wrong = sorted({r.condition for r in recs} - {name})
        if wrong:
            raise AnalysisError(f"runs of {wrong} filed under {name!r}")
    rng = np.random.default_rng(seed)
    conditions: dict[str, Any] = {}
    caregivers: dict[str, Any] = {}
    ci95: dict[str, list[float]] = {}
    finals = {name: np.array([r.learner.final_reward for r in recs]) for name, recs in runs.items()}
    for name, recs in runs.items():
        conditions[name] = {
            **final_reward_stats(finals[name]),
            "suggestions": int(sum(r.learner.interactions for r in recs)),
        }
        lo, hi = bootstrap_ci(finals[name], rng)
        ci95[name] = [lo, hi]
        if all(r.caregiver is not None for r in recs):
            caregivers[name] = final_reward_stats([r.caregiver.final_reward for r in recs])
    tests = []
    for a, b in itertools.combinations(runs, 2):
        test = permutation_test(finals[a], finals[b], rng)
        tests.append({
            "a": a, "b": b, "difference": test.difference, "p_value": test.p_value, "splits": test.splits,
            "exact": test.exact, "min_p_value": test.min_p_value,
        })  # fmt: skip
    best = max(runs, key=lambda c: (round(conditions[c]["avg"], 9), -CONDITIONS.index(c)))
    return {
        "conditions": conditions,
        "best": best,
        "caregivers": caregivers,
        "statistics": {
            "seed": seed,
            "ci95": ci95,
            "interval": "95% percentile bootstrap of the mean",
            "permutation_tests": tests,
            "test": "two-sided permutation test of the difference in mean final cumulative reward",
        },
    }


def compare_with_recorded(summary: Mapping[str, Any]) -> dict[str, Any]:
    """Each condition's (and instructor's) mean and std to one decimal beside the study's figures."""

    def rows(section: Mapping[str, Any], recorded: Mapping[str, Mapping[str, float]]) -> dict[str, Any]:
        out = {}
        for name, ref in recorded.items():
            if name in section:
                got = {f: round(section[name][f], 1) for f in ("avg", "std")}
                out[name] = {"recorded": dict(ref), "data": got, "agree": got == ref}
        return out

    return {
        "conditions": rows(summary["conditions"], RECORDED),
        "instructors": rows(summary.get("instructors", {}), RECORDED_INSTRUCTORS),
        "note": RECORDED_TRUST_CAREGIVER_NOTE,
    }


def trust_component(instructors: Mapping[str, Sequence[RunRecord]]) -> RunRecord | None:
    """The reliable instructor's run with the highest final reward: its Q matrix is the trust component."""
    reliable = instructors.get("reliable")
    if not reliable:
        return None
    return max(sorted(reliable, key=lambda r: r.run), key=lambda r: r.final_reward)


def analyze_scaffolding(data_dir: str | Path, out_dir: str | Path, *, seed: int = 0) -> dict[str, Any]:
    """The successor study's recordings: ``summary.json``, ``report.md`` and figures in ``out_dir``."""
    data_dir = Path(data_dir)
    conditions, instructors = load_scaffolding(data_dir)
    summary = summarize_conditions(conditions, seed=seed)
    if instructors:
        first = summarize(instructors, seed=seed, ddof=1)
        summary["instructors"] = first["instructors"]
        summary["scene"] = first["scene"]
    component = trust_component(instructors)
    if component is not None:
        summary["trust_component"] = {"instructor": "reliable", "run": component.run,
                                      "final_reward": component.final_reward}  # fmt: skip
    summary["recorded"] = compare_with_recorded(summary)
    summary["source"] = {
        "kind": "tcds2022",
        "path": str(data_dir),
        "description": "the robot-robot scaffolding study's recordings on a real Pepper and Nao",
    }
    write_outputs(summary, conditions, instructors, out_dir)
    return summary


def write_outputs(
    summary: Mapping[str, Any],
    runs: Mapping[str, Sequence[ScaffoldRun]],
    instructors: Mapping[str, Sequence[RunRecord]],
    out_dir: str | Path,
) -> Path:
    """``summary.json``, ``figures/`` and ``report.md`` in ``out_dir``; returns the report's path."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2), encoding="utf-8")
    figures = render_figures(summary, runs, instructors, out_dir / "figures")
    path = out_dir / "report.md"
    path.write_text(render_report(summary, figures, out_dir), encoding="utf-8")
    return path


# ---------------------------------------------------------------------------------------------
# figures (drawn with the first study's figure machinery)


def _label(name: str) -> str:
    return CONDITION_LABELS.get(name, name)


def render_figures(
    summary: Mapping[str, Any],
    runs: Mapping[str, Sequence[ScaffoldRun]],
    instructors: Mapping[str, Sequence[RunRecord]],
    out_dir: str | Path,
) -> dict[str, Any]:
    """Every figure of the report; returns their paths by kind."""
    from trustlab.analysis.figures import render_all

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    runs = {c: sorted(runs[c], key=lambda r: r.run) for c in condition_order(list(runs))}
    figures: dict[str, Any] = {
        "final_rewards": final_rewards_figure(summary, out_dir / "final_rewards.png"),
        "curves": reward_curves(runs, out_dir / "mean_cumulative_reward.png"),
        "td_error": td_error_curves(runs, out_dir / "td_error_abs.png"),
        "q": mean_q_heatmaps(runs, trust_component(instructors), out_dir / "q_matrices.png"),
    }
    tom = {c: rs for c, rs in runs.items() if all(r.tom is not None for r in rs)}
    if tom:
        figures["tom"] = tom_heatmaps(tom, out_dir / "tom_matrix.png")
    if instructors:
        figures["instructors"] = render_all(instructors, out_dir / "instructors", td_before=False)
    return figures


def _colour(name: str) -> str:
    from trustlab.analysis.figures import colour

    return colour(name, CONDITIONS)


def final_rewards_figure(summary: Mapping[str, Any], path: Path) -> Path:
    """Each run's final reward, the mean with its bootstrap interval, and the study's mean ± SD beside it."""
    from matplotlib.lines import Line2D

    from trustlab.analysis.figures import axes_title, panel_grid, save_figure
    from trustlab.analysis.figures import label as instructor_label

    panels = [("conditions", summary["conditions"], RECORDED, _label, _colour)]
    if summary.get("instructors"):
        from trustlab.analysis.figures import colour

        names = list(summary["instructors"])
        panels.append(("instructors", summary["instructors"], RECORDED_INSTRUCTORS,
                       instructor_label, lambda n: colour(n, names)))  # fmt: skip
    fig, axes, _ = panel_grid(len(panels), (4.6, 3.6), top=0.75, gaps=(0.9, 0.0), left=0.85, bottom=1.05, right=0.2)
    ci95 = summary["statistics"]["ci95"]
    for ax, (kind, section, recorded, name_of, colour_of) in zip(axes, panels):
        names = list(section)
        for i, name in enumerate(names):
            s = section[name]
            finals = np.asarray(s["final_rewards"])
            jitter = np.linspace(-0.12, 0.12, finals.size) if finals.size > 1 else np.zeros(1)
            ax.plot(i - 0.1 + jitter, np.sort(finals), "o", color=colour_of(name), alpha=0.55, ms=4)
            lo, hi = ci95[name] if kind == "conditions" else s["ci95"]
            ax.errorbar([i + 0.12], [s["avg"]], yerr=[[s["avg"] - lo], [hi - s["avg"]]], fmt="D", color="black",
                        ms=5, capsize=4, label="mean, 95% bootstrap interval" if i == 0 else None)  # fmt: skip
            if name in recorded:
                ref = recorded[name]
                ax.errorbar([i + 0.3], [ref["avg"]], yerr=[ref["std"]], fmt="s", mfc="white", color="grey",
                            ms=5, capsize=4, label="the study: mean ± SD" if i == 0 else None)  # fmt: skip
        ax.set_xticks(range(len(names)))
        ax.set_xticklabels(["\n".join(name_of(n).split(" ", 1)) for n in names], fontsize=8)
        ax.set_xlim(-0.6, len(names) - 0.4)
        ax.grid(alpha=0.3, axis="y")
        steps = "298" if kind == "conditions" else "498"
        axes_title(ax, f"{'Nao with a caregiver' if kind == 'conditions' else 'Pepper with an instructor'} "
                   f"({steps} steps)", fontsize=10)  # fmt: skip
    axes[0].set_ylabel("final cumulative reward")
    handles, labels = axes[0].get_legend_handles_labels()
    handles.insert(0, Line2D([], [], marker="o", ls="none", color="grey", alpha=0.55, ms=4))
    labels.insert(0, "a run's final reward")
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8, frameon=False,
               bbox_to_anchor=(0.5, 0.08 / fig.get_figheight()))  # fmt: skip
    fig.suptitle("Final cumulative reward per condition", y=1 - 0.12 / fig.get_figheight())
    return save_figure(fig, path)


def _mean_over_runs(series: Sequence[np.ndarray]) -> np.ndarray:
    from trustlab.analysis.figures import stacked_runs

    return stacked_runs(series).mean(axis=0)


def _robot_lines(ax: Any, runs: Mapping[str, Sequence[ScaffoldRun]], curve: Any) -> None:
    """One line per condition and robot: Nao solid, Pepper (the caregiver) dashed."""
    for name, recs in runs.items():
        ax.plot(*curve([r.learner for r in recs]), color=_colour(name), lw=2, label=f"{_label(name)}: Nao")
        if all(r.caregiver is not None for r in recs):
            ax.plot(*curve([r.caregiver for r in recs]), color=_colour(name), lw=1.6, ls="--",
                    label=f"{_label(name)}: Pepper (caregiver)")  # fmt: skip


def reward_curves(runs: Mapping[str, Sequence[ScaffoldRun]], path: Path) -> Path:
    """Mean cumulative reward over runs per condition: the learner's, and the caregiver's where recorded."""
    from trustlab.analysis.figures import axes_title, line_figure, save_figure

    def curve(records: Sequence[RunRecord]) -> tuple[np.ndarray, np.ndarray]:
        mean = _mean_over_runs([r.cumulative for r in records])
        return np.arange(1, mean.size + 1), mean

    fig, ax = line_figure()
    _robot_lines(ax, runs, curve)
    ax.set_xlabel("iteration step")
    ax.set_ylabel("mean cumulative reward over runs")
    axes_title(ax, "Mean cumulative reward per condition")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, title="condition: robot", title_fontsize=8)
    return save_figure(fig, path)


def td_error_curves(runs: Mapping[str, Sequence[ScaffoldRun]], path: Path, *, window: int = TD_WINDOW) -> Path:
    """Running mean of |TD error| (mean over runs) per condition and robot."""
    from domain.metrics import running_mean
    from trustlab.analysis.figures import axes_title, line_figure, save_figure

    shown = window

    def curve(records: Sequence[RunRecord]) -> tuple[np.ndarray, np.ndarray]:
        nonlocal shown
        mean = _mean_over_runs([np.abs(r.td_errors) for r in records])
        shown = min(window, mean.size)
        return np.arange(shown, mean.size + 1), running_mean(mean, shown)

    fig, ax = line_figure()
    _robot_lines(ax, runs, curve)
    ax.set_xlabel(f"iteration step (end of a {shown}-step window)")
    ax.set_ylabel("|TD error|, mean over runs")
    axes_title(ax, f"|TD error| per condition, running mean over {shown} steps")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, title="condition: robot", title_fontsize=8)
    return save_figure(fig, path)


def _heatmaps(
    panels: Sequence[tuple[str, np.ndarray]], path: Path, *, title: str, cbar: str, cmap: str, centred: bool,
    marks: Any,
) -> Path:
    """Square matrices side by side on one colour scale, ``marks(m)`` (a row's marked column, -1 none) in red.

    ``centred``: a symmetric logarithmic scale around 0 (a few large sums would wash out the rest).
    """
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize, SymLogNorm

    from trustlab.analysis.figures import axes_title, figure_title, matrix_axes, panel_grid, save_figure

    values = np.concatenate([m.ravel() for _, m in panels])
    lo, hi = float(values.min()), float(values.max())
    if centred:
        edge = max(abs(lo), abs(hi), 1.0)
        norm: Normalize = SymLogNorm(linthresh=1.0, vmin=-edge, vmax=edge, base=10)
    else:
        norm = Normalize(vmin=lo, vmax=hi if hi > lo else lo + 1.0)
    top = 0.6 + 0.2 * (title.count("\n") + 1)
    fig, axes, cax = panel_grid(len(panels), (2.75, 2.75), top=top, gaps=(0.6, 0.75), left=0.55, bottom=0.5,
                           right=0.95, colorbar=True)  # fmt: skip
    n = panels[0][1].shape[0]
    matrix_axes(axes, n, n)
    ticks = np.arange(0, n, 2 if n > 10 else 1)
    for ax, (name, m) in zip(axes, panels):
        ax.imshow(m, cmap=cmap, norm=norm)
        cols = marks(m)
        rows = np.flatnonzero(cols >= 0)
        ax.plot(cols[rows], rows, "o", ls="none", color="red", ms=2.2)
        ax.set_xticks(ticks)
        ax.set_yticks(ticks)
        ax.tick_params(labelsize=7)
        ax.set_xlabel("action (next state)", fontsize=8)
        ax.set_ylabel("state", fontsize=8)
        axes_title(ax, name, fontsize=9)
    fig.colorbar(ScalarMappable(norm, cmap), cax=cax, label=cbar)
    figure_title(fig, title)
    return save_figure(fig, path)


def mean_q_heatmaps(runs: Mapping[str, Sequence[ScaffoldRun]], component: RunRecord | None, path: Path) -> Path:
    """Final Q matrices, mean over runs: the learner's per condition, then the caregivers' and the trust component."""
    from domain.metrics import greedy_policy

    learners = [(f"{_label(c)}: Nao", np.mean([r.learner.q for r in rs], axis=0)) for c, rs in runs.items()]
    others = [
        (f"{_label(c)}: Pepper", np.mean([r.caregiver.q for r in rs], axis=0))
        for c, rs in runs.items()
        if all(r.caregiver is not None for r in rs)
    ]
    if component is not None:
        others.append((f"trust component (reliable run {component.run + 1})", component.q))
    return _heatmaps(
        [(_short(t), m) for t, m in learners + others], path, cmap="Blues", centred=False, marks=greedy_policy,
        title="Final Q matrices, mean over runs (greedy action of each state in red)", cbar="Q(state, action)",
    )  # fmt: skip


def tom_suggestions(tom: np.ndarray) -> np.ndarray:
    """Per state, the theory of mind's best action where it is positive, else -1 (the caregiver's Q decides)."""
    best = np.asarray(tom).argmax(axis=1)
    return np.where(np.asarray(tom).max(axis=1) > 0, best, -1)


def tom_heatmaps(runs: Mapping[str, Sequence[ScaffoldRun]], path: Path) -> Path:
    """The caregiver's theory of mind, mean over runs: the learner's summed reward per transition."""
    panels = [(_short(f"{_label(c)}: mean of {len(rs)} runs"), np.mean([r.tom for r in rs], axis=0))
              for c, rs in runs.items()]  # fmt: skip
    return _heatmaps(
        panels, path, cmap="RdBu", centred=True, marks=tom_suggestions,
        title="Theory of mind: the learner's rewards\nsummed per transition s → a\n"
              "(red: best positive action of a state)",
        cbar="learner's summed rewards (symlog scale)",
    )  # fmt: skip


def _short(title: str) -> str:
    """A panel title on two lines at its colon (a 2.75 in panel holds about 34 characters a line)."""
    return title.replace(": ", ":\n", 1) if len(title) > 34 else title


# ---------------------------------------------------------------------------------------------
# report


def render_report(summary: Mapping[str, Any], figures: Mapping[str, Any], out_dir: str | Path) -> str:
    """``report.md``: the conditions' table beside the study's figures, the tests, the instructors, the figures."""
    from trustlab.analysis.report import figure_sections, table_i, table_row

    out_dir = Path(out_dir)
    conds, stats = summary["conditions"], summary["statistics"]
    recorded = summary.get("recorded", {})
    source = summary.get("source", {})

    def img(path: Path, alt: str) -> str:
        return f"![{alt}]({Path(path).resolve().relative_to(out_dir.resolve()).as_posix()})"

    def ref(name: str, table: Mapping[str, Any]) -> str:
        r = table.get(name)
        return "—" if r is None else f"{r['recorded']['avg']:.1f} ± {r['recorded']['std']:.1f}"

    best = summary["best"]
    parts = [
        "# TrustLab report: robot-robot scaffolding",
        "",
        f"Source: {source.get('description', 'scaffolding runs')} (`{source.get('path', '?')}`). "
        "Conditions: " + ", ".join(f"{_label(c)} ({len(s['final_rewards'])} runs)" for c, s in conds.items()) + ".",
        "",
        "## Final cumulative reward of the learner (Nao)",
        "",
        f"**Best: {_label(best)}** (`{best}`), mean final cumulative reward {conds[best]['avg']:.1f}.",
        "",
        table_row(["Condition", "Runs", "Min", "Max", "Std", "Avg", "95% CI of Avg", "Suggestions", "The study"]),
        table_row(["---"] + ["---:"] * 8),
    ]
    for c, s in conds.items():
        lo, hi = stats["ci95"][c]
        parts.append(table_row([
            f"{_label(c)} (`{c}`)", len(s["final_rewards"]), f"{s['min']:.1f}", f"{s['max']:.1f}", f"{s['std']:.1f}",
            f"{s['avg']:.1f}", f"{lo:.1f} to {hi:.1f}", s["suggestions"], ref(c, recorded.get("conditions", {})),
        ]))  # fmt: skip
    parts += [
        "",
        "Std is the sample standard deviation (ddof 1) over runs, as the study reports it; Suggestions is "
        "the caregiver's suggestions summed over runs; the interval is a percentile bootstrap of the mean "
        f"(seed {stats['seed']}); the last column is the study's mean ± SD. "
        + (f"Not recorded: {recorded['note']}." if recorded.get("note") else ""),
        "",
    ]
    if summary.get("caregivers"):
        parts += [
            "The caregiver's (Pepper's) own final cumulative reward: "
            + "; ".join(f"{_label(c)} {s['avg']:.1f} ± {s['std']:.1f}" for c, s in summary["caregivers"].items())
            + ".",
            "",
        ]
    parts += [
        "## Permutation tests between conditions",
        "",
        table_row(["Ordering", "Difference in mean", "p (two-sided)", f"At {SIGNIFICANCE:.0%}", "Splits"]),
        table_row(["---", "---:", "---:", "---", "---:"]),
    ]
    for t in stats["permutation_tests"]:
        hi, lo = (t["a"], t["b"]) if t["difference"] >= 0 else (t["b"], t["a"])
        kind = "all" if t["exact"] else "sampled"
        parts.append(table_row([
            f"{_label(hi)} {'=' if t['difference'] == 0 else '>'} {_label(lo)}", f"{abs(t['difference']):.1f}",
            f"{t['p_value']:.4f}", "significant" if t["p_value"] < SIGNIFICANCE else "not significant",
            f"{t['splits']} ({kind})",
        ]))  # fmt: skip
    parts += ["", f"Each row: {stats['test']} (seeded with {stats['seed']}).", ""]
    ins = summary.get("instructors")
    if ins:
        table = table_i(ins)
        table[0] = "## The instructors' runs (first study's instructors, Pepper learning)"
        parts += table
        rec = recorded.get("instructors", {})
        if rec:
            parts += [
                "The study's figures (mean ± SD, ddof 1, the same as the table's Std): "
                + "; ".join(f"{n} {ref(n, rec)}" for n in ins if n in rec) + ".",
                "",
            ]
        if summary.get("trust_component"):
            tc = summary["trust_component"]
            parts += [
                f"The trust component is the Q matrix of the reliable instructor's run {tc['run'] + 1} "
                f"(`{tc.get('file') or 'q_mat_{}.pkl'.format(tc['run'])}`), the highest final reward, "
                f"{tc['final_reward']:.0f}.",
                "",
            ]
    parts += [
        "## Figures",
        "",
        img(figures["final_rewards"], "final cumulative reward per condition, with the study's figures"),
        "",
        img(figures["curves"], "mean cumulative reward per condition"),
        "",
        img(figures["td_error"], f"|TD error|, running mean over {TD_WINDOW} steps"),
        "",
        img(figures["q"], "final Q matrices, mean over runs"),
        "",
    ]
    if "tom" in figures:
        parts += [img(figures["tom"], "theory-of-mind matrix, mean over runs"), ""]
    if "instructors" in figures and ins:
        parts += figure_sections(figures["instructors"], list(ins), out_dir,
                                 heading="## Figures of the instructors' runs")
    return "\n".join(parts).rstrip() + "\n"


def print_summary(summary: Mapping[str, Any], out: Path, console: Any) -> None:
    """The conditions' figures (and the instructors') on the console."""
    console.print()
    console.print(f"[bold]best: {summary['best']}[/bold]")
    rec = summary.get("recorded", {})
    runs_of = ("the trust sessions" if summary.get("source", {}).get("kind") == "scaffold"
               else "instructors (first three folders)")
    for section, title in (("conditions", "final cumulative reward, mean ± std (ddof 1)"),
                           ("instructors", f"{runs_of}, mean ± std (ddof 1)")):  # fmt: skip
        if not summary.get(section):
            continue
        console.print(f"{title}:")
        for name, s in summary[section].items():
            r = rec.get(section, {}).get(name)
            study = f"  (study {r['recorded']['avg']:.1f} ± {r['recorded']['std']:.1f})" if r else ""
            count = (f"{s['suggestions']} suggestions" if section == "conditions"
                     else f"{s['interactions']} interactions")  # fmt: skip
            console.print(f"  {name:>14} {s['avg']:6.1f} ± {s['std']:4.1f}{study}  "
                          f"{len(s['final_rewards'])} runs, {count}")  # fmt: skip
    console.print(f"report: {out / 'report.md'}")
