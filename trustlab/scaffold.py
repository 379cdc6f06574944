"""`trustlab scaffold`: the successor study's robot-robot ablation, run end to end in one process.

First the *trust component*: a Pepper (``sim:pepper``) learns with the reliable instructor
(``trust_runs`` runs of ``trust_iterations`` steps, as in the study), and the Q matrix of
its best run by final reward is kept; or it is given (``--trust``: a run file or results
folder of this system, a session or experiment id in the agent's database, or a recorded
Q matrix such as ``../shared/tcds2022/Data/reliable_bot/q_mat_3.pkl``). Then each
condition's runs, the Nao learner (``sim:nao``) on the core transport:

- ``caregiver-tom``, ``caregiver-trust``, ``caregiver-base``: a caregiver Pepper of that
  kind (``domain.caregiver``) suggests when the learner's reward is
  negative and learns alongside, looking at the same cells with its own camera and memory;
- ``trust-transfer``: the Nao alone (it chooses epsilon-greedily after a negative reward
  too), its Q starting as the trust component.

The run ``k`` of every condition has the same seed (a paired comparison: the same initial
state and draws); the caregiver's draws come from a child of that seed's tree.

Output folder (``DIR``)::

    scaffold.json                                 the options and the trust component's source
    trust/runs/reliable/run_<k>.json, .steps.jsonl  the trust sessions (when learnt here)
    runs/<condition>/run_<k>.json                 the learner's RunRecord (as the agent's sessions)
    runs/<condition>/run_<k>.steps.jsonl          its step records (those of GET /sessions/{id}/steps)
    runs/<condition>/run_<k>.caregiver.json       the caregiver's RunRecord (meta: its theory of mind)
    runs/<condition>/run_<k>.caregiver.steps.jsonl  its records of each step
    summary.json, report.md, figures/

Resume: run again on the same folder with the same options; finished runs (their
``run_<k>.json``, written last) are kept, an unfinished run runs again from its start (the
same seed gives the same run).
"""

from __future__ import annotations

import json
import shlex
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from clients.pepper.profiles import is_simulated, profile, run_camera
from domain.caregiver import CAREGIVERS, SOURCES, Caregiver, CaregiverRobot, caregiver_seed, check_trust
from domain.errors import Invalid
from domain.records import DataNotFound, RecordError, RunRecord, load_results, run_path
from domain.sarsa import LearnerParams
from domain.step import LearnerState, StepRecord, perceive, run_learner, run_seed, run_sync
from trustlab.analysis.scaffolding import (
    CONDITIONS,
    RECORDED,
    ScaffoldRun,
    compare_with_recorded,
    condition_order,
    final_reward_stats,
    find_scaffolding_dir,
    load_scaffolding,
    summarize_conditions,
    write_outputs,
)
from trustlab.core import CoreSystem

FORMAT = "trustlab.scaffold/1"
TRUST_INSTRUCTOR = "reliable"
CAREGIVER_ROBOT = "sim:pepper"
#: the folder of the study's recordings (holding Data/), if not beside the repository
RECORDED_ENV = "TRUSTLAB_TCDS_DATA"


def recorded_data() -> Path | None:
    """The study's Data folder, to set beside the simulated runs: ``$TRUSTLAB_TCDS_DATA/Data``, else
    ``../shared/tcds2022/Data`` beside the repository or the current folder; None if none is there."""
    import os

    roots = [Path(os.environ[RECORDED_ENV])] if os.environ.get(RECORDED_ENV) else []
    roots += [Path(__file__).resolve().parents[2] / "shared" / "tcds2022", Path("../shared/tcds2022")]
    return next((root / "Data" for root in roots if (root / "Data").is_dir()), None)


class ScaffoldError(Invalid):
    """Options or an output folder that cannot run; the message says why."""


@dataclass
class ScaffoldOptions:
    runs: int = 10
    iterations: int = 298
    conditions: tuple[str, ...] = CONDITIONS
    trust: str | None = None  #: SESSION_OR_FILE; None: learnt first
    learner: str = "sim:nao"
    seed: int = 1
    out: Path | None = None
    scene: Path | None = None
    trust_runs: int = 10
    trust_iterations: int = 498
    params: LearnerParams = field(default_factory=LearnerParams)
    recorded: Path | None = field(default_factory=recorded_data)  #: the study's Data (None: its figures only)

    def check(self) -> None:
        unknown = [c for c in self.conditions if c not in CONDITIONS]
        if unknown or not self.conditions:
            raise ScaffoldError(f"unknown conditions {unknown}; choose among {', '.join(CONDITIONS)}")
        if len(set(self.conditions)) != len(self.conditions):
            raise ScaffoldError(f"conditions repeat: {', '.join(self.conditions)}")
        if min(self.runs, self.iterations, self.trust_runs, self.trust_iterations) < 1:
            raise ScaffoldError("runs, iterations, trust runs and trust iterations must be at least 1")
        if not is_simulated(self.learner):
            raise ScaffoldError(f"the learner runs on the core transport: a simulated robot (sim:nao, sim:pepper), "
                                f"not {self.learner}")
        try:
            profile(self.learner)
        except ValueError as exc:
            raise ScaffoldError(str(exc)) from exc

    def identity(self) -> dict[str, Any]:
        """What a resumed folder must have been started with."""
        return {"format": FORMAT, "runs": self.runs, "iterations": self.iterations, "seed": self.seed,
                "learner": self.learner, "caregiver_robot": CAREGIVER_ROBOT, "trust": self.trust,
                "trust_runs": self.trust_runs, "trust_iterations": self.trust_iterations,
                "scene": str(self.scene) if self.scene else None, "params": self.params.as_dict()}

    def command(self, out: Path) -> str:
        parts = ["trustlab", "scaffold"]
        defaults = ScaffoldOptions()
        given = [("runs", "--runs"), ("iterations", "--iterations"), ("trust", "--trust"), ("learner", "--learner"),
                 ("scene", "--scene")]
        if not self.trust:
            given += [("trust_runs", "--trust-runs"), ("trust_iterations", "--trust-iterations")]
        for name, flag in given:
            value = getattr(self, name)
            if value != getattr(defaults, name) and value is not None:
                parts += [flag, str(value)]
        parts += ["--seed", str(self.seed)]
        if tuple(self.conditions) != CONDITIONS:
            parts += ["--conditions", ",".join(self.conditions)]
        parts += ["--out", str(out)]
        return shlex.join(parts)


def learner_seed(seed: int, run: int) -> int:
    """The learner's seed in run ``run`` of every condition (a paired comparison)."""
    return int(np.random.SeedSequence([seed, run], spawn_key=(15,)).generate_state(1)[0])


# ---------------------------------------------------------------------------------------------
# one run


@dataclass
class RunOutput:
    record: RunRecord
    steps: list[dict]
    caregiver: RunRecord | None = None
    caregiver_steps: list[dict] | None = None
    tom: np.ndarray | None = None


Progress = Callable[[int, int], None]  #: (steps done in this run, its cumulative reward)


def _record(who: str, run: int, seed: int, cumulative: Sequence[int], td: Sequence[float], final: Mapping,
            suggestions: list[int], system: CoreSystem, meta: dict) -> RunRecord:
    scene = system.scene
    return RunRecord(
        instructor=who, run=run, seed=seed, cumulative=np.asarray(cumulative), td_errors=np.asarray(td),
        q=np.asarray(final["q"]), energy_total=np.asarray(final["energy_total"]),
        visits=np.asarray(final["visits"]), interactions=len(suggestions), suggestions=suggestions,
        stored_cells=scene["stored_cells"], rows=scene["rows"], cols=scene["cols"], meta=meta,
        cell_kinds=scene.get("cell_kinds"),
    )


def run_session(system: CoreSystem, condition: str, run: int, seed: int, iterations: int, *,
                robot: str, params: LearnerParams, trust: np.ndarray | None,
                on_step: Progress | None = None) -> RunOutput:
    """One run of ``condition`` (or of an instructor of the first study, e.g. ``reliable``)."""
    n = system.view.n_cells

    def cameras(machine: str, run: int):  # each robot films as an agent's session would
        return run_camera({}, machine, system.bank.perception, run)

    caregiver = alongside = None
    if condition in CAREGIVERS:  # a caregiver robot with a camera of its own: the learner's instructor and follower
        kind = CAREGIVERS[condition]
        caregiver = Caregiver(kind, n, caregiver_seed(seed), trust=None if kind == "base" else trust, params=params)
        alongside = CaregiverRobot(caregiver, system.robot_world(
            None, robot=CAREGIVER_ROBOT, camera=cameras(CAREGIVER_ROBOT, caregiver_seed(seed))))
        world = system.robot_world(alongside, robot=robot, camera=cameras(robot, seed))
    elif condition == "trust-transfer":
        world = system.robot_world(None, robot=robot, camera=cameras(robot, seed))
    else:
        from trustlab.core import CoreInstructor

        world = system.robot_world(CoreInstructor(system.view, condition, {}), robot=robot,
                                   camera=cameras(robot, seed))
    learner = LearnerState(params, n, seed, q=check_trust(trust, n) if condition == "trust-transfer" else None)
    start = run_sync(perceive(world, learner.initial_state, learner.draws(0)))
    learner.begin(start)
    if alongside is not None:  # it looks at the learner's first cell too
        run_sync(alongside.begin(learner.initial_state, seed))
    steps: list[dict] = []

    def on_record(record: StepRecord) -> None:
        steps.append(record.as_dict())
        if on_step is not None:
            on_step(record.step, record.cumulative_reward)

    run_sync(run_learner(world, learner, iterations, on_step=on_record))
    meta = {"condition": condition, "robot": robot, "learner": params.as_dict(), "start": start.__dict__,
            "transport": "core"}
    out = RunOutput(_record(condition, run, seed, [s["cumulative_reward"] for s in steps],
                            [s["td_error"] for s in steps], learner.final(),
                            [s["suggestion"] for s in steps if s["asked"]], system, meta), steps)
    if caregiver is not None and alongside is not None:
        final = caregiver.final()
        out.caregiver_steps = caregiver_steps = [rec.as_dict() for rec in alongside.records]
        out.tom = caregiver.tom.copy()
        sources = [s["source"] for s in caregiver_steps if s["suggestion"] is not None]
        out.caregiver = _record(
            condition, run, caregiver.seed, [s["cumulative_reward"] for s in caregiver_steps],
            [s["td_error"] for s in caregiver_steps], final, [], system,
            {"condition": condition, "robot": CAREGIVER_ROBOT, "caregiver": caregiver.kind, "tom": final["tom"],
             "suggestions_from": {src: sources.count(src) for src in SOURCES}},
        )
    return out


def save_run(out_dir: Path, name: str, output: RunOutput) -> Path:
    """The run's files; its record last (what marks it finished)."""
    path = run_path(out_dir, name, output.record.run)
    path.parent.mkdir(parents=True, exist_ok=True)
    _write_lines(path.with_name(path.stem + ".steps.jsonl"), output.steps)
    if output.caregiver is not None:
        _write_lines(path.with_name(path.stem + ".caregiver.steps.jsonl"), output.caregiver_steps or [])
        output.caregiver.save(path.with_name(path.stem + ".caregiver.json"))
    return output.record.save(path)


def _write_lines(path: Path, rows: list[dict]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text("".join(json.dumps(r) + "\n" for r in rows), encoding="utf-8")
    tmp.replace(path)


def load_run(out_dir: Path, name: str, run: int) -> ScaffoldRun | None:
    """A finished run of the folder (None if it has not finished)."""
    path = run_path(out_dir, name, run)
    if not path.is_file():
        return None
    record = RunRecord.load(path)
    caregiver_path = path.with_name(path.stem + ".caregiver.json")
    caregiver = tom = None
    if name in CAREGIVERS:
        caregiver = RunRecord.load(caregiver_path)
        tom = np.asarray(caregiver.meta["tom"])
    return ScaffoldRun(name, record, caregiver, tom)


# ---------------------------------------------------------------------------------------------
# the trust component


def load_trust(spec: str, n_states: int) -> tuple[np.ndarray, dict[str, Any]]:
    """The trust component named by ``spec`` and where it came from.

    A file: a run record of this system (``run_<k>.json``), a recorded Q matrix (a study
    pickle ``q_mat_<k>.pkl``, or ``.npy``); a folder: a results folder of this system (the
    best reliable run) or a scaffold output folder (its trust sessions); else a session id
    (or an experiment id: its best reliable run) in the agent's database.
    """
    path = Path(spec)
    if path.is_dir():
        folder = path / "trust" if (path / "trust" / "runs").is_dir() else path
        runs = load_results(folder).get(TRUST_INSTRUCTOR)
        if not runs:
            raise ScaffoldError(f"{spec}: no runs of the {TRUST_INSTRUCTOR} instructor to take the trust "
                                "component from")
        best = best_run(runs)
        return check_trust(best.q, n_states), {"kind": "results", "path": str(path), "run": best.run,
                                               "final_reward": best.final_reward}
    if path.is_file():
        if path.suffix == ".json":
            rec = RunRecord.load(path)
            return check_trust(rec.q, n_states), {"kind": "run", "path": str(path), "instructor": rec.instructor,
                                                  "run": rec.run, "final_reward": rec.final_reward}
        if path.suffix == ".pkl":
            from trustlab.analysis.study import safe_load

            return check_trust(safe_load(path), n_states), {"kind": "q-matrix", "path": str(path)}
        if path.suffix == ".npy":
            return check_trust(np.load(path, allow_pickle=False), n_states), {"kind": "q-matrix", "path": str(path)}
        raise ScaffoldError(f"{spec}: a trust component file is a run record (.json) or a Q matrix (.pkl, .npy)")
    return _trust_from_agent(spec, n_states)


def _trust_from_agent(ident: str, n_states: int) -> tuple[np.ndarray, dict[str, Any]]:
    from services.agent.results import run_record
    from services.agent.settings import AgentSettings
    from services.agent.store import Store

    db = AgentSettings().db
    if not Path(db).is_file():
        raise ScaffoldError(f"{ident!r} is no file or folder, and there is no agent database at {db} to find it as "
                            "a session in (TRUSTLAB_AGENT_DB)")
    store = Store(db)
    try:
        experiment = store.experiment(ident)
        ids = [s for s in experiment["sessions"]] if experiment else [ident]
        records = []
        for sid in ids:
            row = store.session(sid)
            if row is None:
                raise ScaffoldError(f"{ident!r} is no file, folder, session or experiment (agent database {db})")
            if row["status"] != "done":
                raise ScaffoldError(f"session {sid} has not finished ({row['status']}): its Q matrix is not final")
            records.append(run_record(row, store.steps(sid)))
    finally:
        store.close()
    if experiment:
        records = [r for r in records if r.instructor == TRUST_INSTRUCTOR]
        if not records:
            raise ScaffoldError(f"experiment {ident} has no {TRUST_INSTRUCTOR} sessions")
    best = best_run(records)
    return check_trust(best.q, n_states), {"kind": "session", "id": best.meta.get("session"),
                                           "instructor": best.instructor, "final_reward": best.final_reward}


def _learnt(opts: ScaffoldOptions, best: RunRecord) -> dict[str, Any]:
    """Where a trust component learnt here came from: the best of the folder's trust sessions."""
    return {"kind": "learnt", "instructor": TRUST_INSTRUCTOR, "robot": CAREGIVER_ROBOT, "runs": opts.trust_runs,
            "iterations": opts.trust_iterations, "run": best.run, "final_reward": best.final_reward,
            "file": str(run_path(Path("trust"), TRUST_INSTRUCTOR, best.run))}


def best_run(runs: Sequence[RunRecord]) -> RunRecord:
    """The run with the highest final reward (ties: the first)."""
    return max(sorted(runs, key=lambda r: r.run), key=lambda r: r.final_reward)


# ---------------------------------------------------------------------------------------------
# the whole ablation


class _Bars:
    """Rich progress: one bar for everything, one per run in flight."""

    def __init__(self, console: Any, total: int) -> None:
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self.progress = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                 TextColumn("{task.fields[reward]}"), TimeElapsedColumn(), TimeRemainingColumn(),
                                 console=console, auto_refresh=False)
        self.overall = self.progress.add_task("[bold]all steps", total=total, reward="")
        self.done = 0

    def __enter__(self) -> _Bars:
        self.progress.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.progress.stop()

    def skip(self, steps: int) -> None:
        self.done += steps
        self.progress.update(self.overall, completed=self.done)

    def run(self, label: str, iterations: int) -> Progress:
        task = self.progress.add_task(f"{label:>26}", total=iterations, reward="")
        base = self.done

        def update(k: int, cumulative: int) -> None:
            if k % 25 == 0 or k == iterations:
                self.done = base + k
                self.progress.update(task, completed=k, reward=f"reward {cumulative:+d}")
                self.progress.update(self.overall, completed=self.done)
                if k == iterations:  # a finished run leaves a line, not a bar
                    self.progress.remove_task(task)
                    self.progress.console.print(f"{label:>26}: final reward {cumulative:+d}")
                self.progress.refresh()

        return update


def _check_folder(out: Path, opts: ScaffoldOptions) -> None:
    """A new folder gets ``scaffold.json``; a folder begun before must have the same options."""
    path = out / "scaffold.json"
    ident = opts.identity()
    if path.is_file():
        try:
            before = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as exc:
            raise ScaffoldError(f"{path}: unreadable ({exc}); remove the folder or choose another --out") from exc
        changed = sorted(k for k in ident if before.get(k) != ident[k])
        if changed:
            was = ", ".join(f"{k}: {before.get(k)!r}" for k in changed)
            raise ScaffoldError(f"{out} was begun with other options ({was}); resume with the same options or "
                                "choose another --out")
    else:
        out.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(ident, indent=2), encoding="utf-8")


def run_scaffold(opts: ScaffoldOptions, console: Any = None, system: CoreSystem | None = None) -> dict[str, Any]:
    """The ablation into ``opts.out``: every run (resuming a partial folder), then the summary and report."""
    opts.check()
    out = Path(opts.out or "results/scaffold")
    _check_folder(out, opts)
    system = system or CoreSystem.of(opts.scene)
    n = system.view.n_cells
    pending: list[tuple[str, int]] = [(c, k) for c in condition_order(opts.conditions) for k in range(opts.runs)]
    trust_dir = out / "trust"
    trust_pending = [] if opts.trust else [k for k in range(opts.trust_runs)
                                           if not run_path(trust_dir, TRUST_INSTRUCTOR, k).is_file()]
    done = {(c, k): r for c, k in pending if (r := load_run(out, c, k)) is not None}
    total = len(trust_pending) * opts.trust_iterations + len(pending) * opts.iterations
    from rich.console import Console

    console = console or Console()
    if done or (not opts.trust and len(trust_pending) < opts.trust_runs):
        console.print(f"resuming {out}: {len(done)} of {len(pending)} runs finished"
                      + ("" if opts.trust else f", {opts.trust_runs - len(trust_pending)} of {opts.trust_runs} "
                                               "trust sessions"))
    with _Bars(console, total) as bars:
        if opts.trust:
            trust, source = load_trust(opts.trust, n)
            trust_runs: list[RunRecord] = []
        else:
            for k in trust_pending:
                seed = run_seed(opts.seed, 0, k)
                result = run_session(system, TRUST_INSTRUCTOR, k, seed, opts.trust_iterations,
                                     robot=CAREGIVER_ROBOT, params=opts.params, trust=None,
                                     on_step=bars.run(f"trust: reliable run {k + 1}", opts.trust_iterations))
                save_run(trust_dir, TRUST_INSTRUCTOR, result)
            trust_runs = load_results(trust_dir)[TRUST_INSTRUCTOR][: opts.trust_runs]
            best = best_run(trust_runs)
            trust = check_trust(best.q, n)
            source = _learnt(opts, best)
        for c, k in pending:
            if (c, k) in done:
                bars.skip(opts.iterations)
                continue
            result = run_session(system, c, k, learner_seed(opts.seed, k), opts.iterations, robot=opts.learner,
                                 params=opts.params, trust=trust, on_step=bars.run(f"{c} run {k + 1}", opts.iterations))
            save_run(out, c, result)
            done[(c, k)] = load_run(out, c, k)
    runs: dict[str, list[ScaffoldRun]] = {}
    for (c, _), r in sorted(done.items(), key=lambda item: (CONDITIONS.index(item[0][0]), item[0][1])):
        runs.setdefault(c, []).append(r)
    return write_scaffold(out, opts, runs, trust_runs, source)


def write_scaffold(out: Path, opts: ScaffoldOptions, runs: dict[str, list[ScaffoldRun]],
                   trust_runs: list[RunRecord], source: dict[str, Any]) -> dict[str, Any]:
    """``summary.json``, ``report.md`` and the figures of the finished runs."""
    from domain.metrics import summarize

    summary = summarize_conditions(runs, seed=opts.seed)
    instructors = {TRUST_INSTRUCTOR: trust_runs} if trust_runs else {}
    if instructors:
        first = summarize(instructors, seed=opts.seed, ddof=1)
        summary["instructors"] = first["instructors"]
        summary["scene"] = first["scene"]
        summary["trust_component"] = {"instructor": TRUST_INSTRUCTOR, "run": source["run"],
                                      "final_reward": source["final_reward"], "file": source["file"]}
    summary["trust"] = source
    summary["recorded"] = compare_with_recorded(summary)
    recorded = _recorded_runs(opts.recorded)
    if recorded is not None:
        summary["recorded"]["data"] = {"path": str(opts.recorded),
                                       "conditions": {c: final_reward_stats([r.learner.final_reward for r in rs])
                                                      for c, rs in recorded.items()}}
    summary["source"] = {
        "kind": "scaffold", "path": str(out), "command": opts.command(out),
        "description": f"simulated robot-robot scaffolding ({opts.learner} learner, {CAREGIVER_ROBOT} caregiver, "
                       f"core transport, seed {opts.seed})",
        "learner_robot": opts.learner, "caregiver_robot": CAREGIVER_ROBOT, "runs": opts.runs,
        "iterations": opts.iterations, "seed": opts.seed,
    }
    write_outputs(summary, runs, instructors, out)
    _append_report(out, summary, runs, recorded)
    return summary


def _recorded_runs(path: Path | None) -> dict[str, list[ScaffoldRun]] | None:
    if path is None or find_scaffolding_dir(path) is None:
        return None
    try:
        conditions, _ = load_scaffolding(find_scaffolding_dir(path))
    except (DataNotFound, RecordError):
        return None
    return conditions


def _append_report(out: Path, summary: Mapping[str, Any], runs: Mapping[str, Sequence[ScaffoldRun]],
                   recorded: Mapping[str, Sequence[ScaffoldRun]] | None) -> None:
    """The setup, the recorded runs' curves beside the simulated ones, and the closing note."""
    from trustlab.analysis.report import table_row
    from trustlab.analysis.scaffolding import CONDITION_LABELS, reward_curves

    report = out / "report.md"
    text = report.read_text(encoding="utf-8")
    head, sep, rest = text.partition("## Final cumulative reward of the learner")
    src, trust = summary["source"], summary["trust"]
    conds = summary["conditions"]
    data = summary["recorded"].get("data", {}).get("conditions", {})
    where = (f"learnt here: the best of {trust['runs']} runs of {trust['iterations']} steps of a {trust['robot']} "
             f"with the reliable instructor (run {trust['run'] + 1}, final reward {trust['final_reward']:.0f})"
             if trust["kind"] == "learnt" else f"given: {trust}")
    setup = [
        "## Setup",
        "",
        f"The learner is a simulated `{src['learner_robot']}`, the caregiver a simulated "
        f"`{src['caregiver_robot']}`, each "
        "with its own camera and memory, each learning with SARSA (ε 0.3, μ 0.7, γ 0.4); "
        f"{src['runs']} runs of {src['iterations']} steps per condition, the run k of every condition with the same "
        f"seed. The trust component was {where}.",
        "",
        "Defined here (not published by the study): the learner takes a caregiver's suggestion when its reward is "
        "negative, as in the first study; at each step the caregiver looks at the cell the learner looks at, with "
        "its own camera and memory, rewards it against its own energy of the previous cell, and makes its SARSA "
        "update on the learner's transition s → a → a' with that reward; the theory-of-mind caregiver suggests "
        "the best action of its matrix's row when that is positive, otherwise its own Q's best action.",
        "",
        "",
    ]
    parts = [""]
    if recorded:
        path = reward_curves(recorded, out / "figures" / "recorded_mean_cumulative_reward.png")
        parts += ["## The recorded runs", "", f"![the study's recorded runs: mean cumulative reward per condition]"
                  f"({path.relative_to(out).as_posix()})", ""]
    parts += [
        "## Closing note",
        "",
        "The simulated final cumulative rewards of the learner beside the study's recorded ones "
        "(mean ± SD, ddof 1):",
        "",
        table_row(["Condition", "Simulated", "Recorded (the study's figures)", "Recorded (from its files)"]),
        table_row(["---", "---:", "---:", "---:"]),
    ]
    for c in CONDITIONS:
        if c not in conds and c not in RECORDED:
            continue
        sim = f"{conds[c]['avg']:.1f} ± {conds[c]['std']:.1f}" if c in conds else "—"
        ref = RECORDED.get(c)
        fig = f"{ref['avg']:.1f} ± {ref['std']:.1f}" if ref else "near 50 (figure only)"
        rec = f"{data[c]['avg']:.1f} ± {data[c]['std']:.1f}" if c in data else "—"
        parts.append(table_row([f"{CONDITION_LABELS[c]} (`{c}`)", sim, fig, rec]))
    parts += ["", f"Command: `{src['command']}`", ""]
    text = head + "\n".join(setup) + sep + rest if sep else text + "\n".join(setup)
    report.write_text(text.rstrip() + "\n" + "\n".join(parts), encoding="utf-8")


def analyze_scaffold(path: str | Path, out_dir: str | Path | None = None) -> dict[str, Any]:
    """The summary, report and figures of a scaffold folder's finished runs, from its records alone
    (``trustlab analyze DIR``): the same as the run's own, for a finished folder."""
    path = Path(path)
    try:
        ident = json.loads((path / "scaffold.json").read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise ScaffoldError(f"{path / 'scaffold.json'}: unreadable ({exc})") from exc
    opts = ScaffoldOptions(runs=ident["runs"], iterations=ident["iterations"], seed=ident["seed"],
                           learner=ident["learner"], trust=ident.get("trust"), trust_runs=ident["trust_runs"],
                           trust_iterations=ident["trust_iterations"], out=path,
                           scene=Path(ident["scene"]) if ident.get("scene") else None,
                           params=LearnerParams(**ident["params"]))
    runs: dict[str, list[ScaffoldRun]] = {}
    for c in CONDITIONS:
        found = [r for k in range(opts.runs) if (r := load_run(path, c, k)) is not None]
        if found:
            runs[c] = found
    if not runs:
        raise DataNotFound(f"{path}: no finished runs (runs/<condition>/run_<k>.json)")
    opts.conditions = tuple(runs)
    n = next(iter(runs.values()))[0].learner.n_states
    if opts.trust:
        trust_runs: list[RunRecord] = []
        _, source = load_trust(opts.trust, n)
    else:
        trust_runs = load_results(path / "trust")[TRUST_INSTRUCTOR][: opts.trust_runs]
        source = _learnt(opts, best_run(trust_runs))
    return write_scaffold(Path(out_dir or path), opts, runs, trust_runs, source)
