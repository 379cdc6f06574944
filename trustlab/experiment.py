"""The study's protocol end to end: every instructor x runs x iterations, then the analysis.

Runs over HTTP against the services at their URLs (``TRUSTLAB_*_URL``), starting them
on loopback itself when none answer, or inside this process: the same apps over ASGI
(``transport="inprocess"``) or their core modules called directly (``transport="core"``,
trustlab/core.py); either of those may be split over worker processes, a system each
(trustlab/workers.py).
Writes the results folder that `trustlab analyze` reads, plus summary.json, report.md
and the figures. Interrupted (Ctrl-C), it keeps what has finished and says how to resume.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

import httpx
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from services.agent.client import AgentClient
from services.agent.schemas import ExperimentCreate, ExperimentInfo, Learner, SessionInfo
from services.common.serve import URL_ENV, default_url
from services.screen.client import ScreenClient
from trustlab.analysis import RunRecord, analyze, run_path
from trustlab.launcher import ORDER, LaunchError, Launcher, healthy

STUDY_INSTRUCTORS = ("reliable", "less-reliable", "random")
#: how the sessions reach the services: over HTTP (loopback or remote), in this process through
#: the apps (ASGI, no sockets), or in this process through their core modules (no ASGI either)
TRANSPORTS = ("http", "inprocess", "core")
#: the transports whose systems live in this process, so that worker processes can share the runs
LOCAL_TRANSPORTS = ("inprocess", "core")


class ExperimentError(RuntimeError):
    pass


@dataclass
class ExperimentOptions:
    runs: int = 5
    iterations: int = 500
    seed: int = 1
    out: Path | None = None
    instructors: tuple[str, ...] = STUDY_INSTRUCTORS
    scene: Path | None = None
    robot: str = "sim"
    transport: str = "http"  #: one of TRANSPORTS
    learner: Learner = field(default_factory=Learner)
    instructor_params: dict[str, Any] = field(default_factory=dict)
    poll: float = 0.25
    #: processes of an in-process experiment, each running its share of the runs in a system of
    #: its own; None: as many as useful, min(cores, runs)
    workers: int | None = 1

    def out_dir(self) -> Path:
        return self.out or Path("results") / datetime.now().strftime("%Y%m%d-%H%M%S")

    @property
    def total_runs(self) -> int:
        return len(self.instructors) * self.runs

    def processes(self) -> int:
        """How many worker processes run the experiment (1: this process alone)."""
        if self.workers is not None and self.workers < 1:
            raise ExperimentError(f"--workers must be at least 1, not {self.workers}")
        if self.transport not in TRANSPORTS:
            raise ExperimentError(f"transport must be one of {', '.join(TRANSPORTS)}, not {self.transport!r}")
        if self.transport not in LOCAL_TRANSPORTS:
            if (self.workers or 1) > 1:
                raise ExperimentError("--workers is for --transport inprocess or core: over http the services "
                                      "are separate processes already (their agent runs every session)")
            return 1
        if self.robot != "sim":
            if self.transport == "core":
                raise ExperimentError(f"--transport core runs the simulated robot only, not {self.robot}: "
                                      "use --transport http")
            if (self.workers or 1) > 1:
                raise ExperimentError(f"--workers is for the simulated robot: the sessions of {self.robot} take "
                                      "turns before its one monitor, in one agent")
            return 1
        return min(self.workers or os.cpu_count() or 1, self.total_runs)

    def run_label(self, k: int) -> str:
        """The run at position k of the (instructor, run) order, as the progress bars name it."""
        return f"{self.instructors[k // self.runs]} run {k % self.runs + 1}"

    def request(self, shard: tuple[int, int] | None = None) -> ExperimentCreate:
        return ExperimentCreate(instructors=list(self.instructors), runs=self.runs, iterations=self.iterations,
                                seed=self.seed, robot=self.robot, learner=self.learner,
                                instructor_params=self.instructor_params, shard=shard)


def configured_urls() -> dict[str, str]:
    """The services' URLs from TRUSTLAB_*_URL (DESIGN's defaults otherwise), checked."""
    urls = {}
    for name in ORDER:
        url = os.environ.get(URL_ENV[name], default_url(name))
        try:
            parsed = httpx.URL(url)
        except httpx.InvalidURL as exc:
            raise ExperimentError(f"{URL_ENV[name]}={url!r} is not a URL: {exc}") from exc
        if parsed.scheme not in ("http", "https") or not parsed.host:
            raise ExperimentError(f"{URL_ENV[name]}={url!r}: give a URL such as http://127.0.0.1:"
                                  f"{httpx.URL(default_url(name)).port}")
        urls[name] = url.rstrip("/")
    return urls


@contextlib.asynccontextmanager
async def connected(opts: ExperimentOptions, out: Path, console: Console, db: str = "agent.sqlite"):
    """Yields (agent client, screen client), starting the services when needed (their
    agent's database: ``out / db``)."""
    if opts.transport == "core":
        from trustlab.core import core_system

        async with core_system(scene=opts.scene, db=out / db) as pair:
            yield pair
        return
    if opts.transport == "inprocess":
        from trustlab.system import inprocess_system

        async with inprocess_system(scene=opts.scene, db=out / db) as clients:
            yield (AgentClient("http://agent.inprocess", http=clients["agent"]),
                   ScreenClient("http://screen.inprocess", http=clients["screen"]))
        return
    urls = configured_urls()
    up = {name: await asyncio.to_thread(healthy, url) for name, url in urls.items()}
    launcher = None
    if all(up.values()):
        console.print(f"using the running services: agent {urls['agent']}")
        if opts.scene:
            console.print("[yellow]--scene is ignored: the services are already running with their own "
                          "scene[/yellow]")
    elif not any(up.values()):
        env = {"TRUSTLAB_AGENT_DB": str(out / db)}
        if opts.scene:
            env |= {"TRUSTLAB_SCREEN_SCENE": str(opts.scene), "TRUSTLAB_MEMORY_SCENE": str(opts.scene)}
        console.print("no services answer: starting memory, screen, instructors and agent on loopback")
        ports = {name: httpx.URL(url).port or 80 for name, url in urls.items()}
        launcher = Launcher(ports=ports, env=env, log=None)
        try:
            await asyncio.to_thread(launcher.start)
        except LaunchError as exc:
            raise ExperimentError(f"cannot start the services: {exc}") from exc
        urls = launcher.urls
    else:
        down = ", ".join(f"{n} ({urls[n]})" for n, ok in up.items() if not ok)
        raise ExperimentError(f"some services answer but not all: {down} do not. Start them, or stop the "
                              "others so that the experiment starts its own.")
    agent, screen = AgentClient(urls["agent"], timeout=30), ScreenClient(urls["screen"], timeout=30)
    try:
        yield agent, screen
    finally:
        await agent.aclose()
        await screen.aclose()
        if launcher is not None:
            await asyncio.to_thread(launcher.stop)


class RunsProgress:
    """The progress bars: one per run, in the (instructor, run) order, and one for all runs.

    Redrawn by :meth:`refresh` from the caller's polling loop, not by rich's refresh
    thread: in-process that thread drew while the sessions ran and, with the GIL
    hand-offs it forced, cost a quarter of the steps' speed (one run: 7.7 s -> 5.8 s).
    """

    def __init__(self, opts: ExperimentOptions, console: Console) -> None:
        columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                   TextColumn("{task.fields[reward]}"), TimeElapsedColumn(), TimeRemainingColumn())
        self.progress = Progress(*columns, console=console, transient=False, auto_refresh=False)
        self.overall = self.progress.add_task("[bold]all runs", total=opts.total_runs * opts.iterations, reward="")
        self.bars = [self.progress.add_task(f"{name:>13} run {run + 1}", total=opts.iterations, reward="")
                     for name in opts.instructors for run in range(opts.runs)]
        self.done = [0] * len(self.bars)

    def __enter__(self) -> RunsProgress:
        self.progress.start()
        return self

    def __exit__(self, *exc) -> None:
        self.progress.stop()

    def show(self, k: int, s: SessionInfo) -> None:
        """The session of the run at position k, as last seen."""
        self.progress.update(self.bars[k], completed=s.steps_done,
                             reward=f"reward {s.cumulative_reward:+d}  asked {s.interactions}"
                             + ("  [red]failed[/red]" if s.status == "failed" else ""))
        self.done[k] = s.steps_done
        self.progress.update(self.overall, completed=sum(self.done))

    def refresh(self) -> None:
        self.progress.refresh()


def failure(s: SessionInfo) -> str:
    return f"{s.instructor} run {s.config.get('run', 0) + 1}: {s.error}"


async def follow(agent: AgentClient, info: ExperimentInfo, opts: ExperimentOptions, console: Console) -> ExperimentInfo:
    """Progress bars until every session has finished (or one failed)."""
    with RunsProgress(opts, console) as progress:
        while True:
            info = await agent.experiment(info.id)
            for k, s in enumerate(info.sessions):
                progress.show(k, s)
            progress.refresh()
            if info.status in ("done", "failed"):
                return info
            await asyncio.sleep(opts.poll)


async def collect(agent: AgentClient, screen: ScreenClient, info: ExperimentInfo, out: Path,
                  scene: bool = True) -> int:
    """Write every run's steps so far, and the record of each finished run (and the scene's
    picture); returns how many runs finished (an interrupted run keeps its steps here and in
    the agent's database)."""
    written = 0
    for s in info.sessions:
        path = run_path(out, s.instructor, s.config.get("run") or 0)
        path.parent.mkdir(parents=True, exist_ok=True)
        steps = await agent.steps(s.id)
        tmp = path.with_name(path.stem + ".steps.jsonl.tmp")
        tmp.write_text("".join(json.dumps(step) + "\n" for step in steps), encoding="utf-8")
        tmp.replace(path.with_name(path.stem + ".steps.jsonl"))
        if s.status == "done":
            RunRecord.from_dict(await agent.record(s.id), source=f"session {s.id}").save(path)
            written += 1
    if scene:
        (out / "scene.png").write_bytes(await screen.scene_png())
    return written


async def run_experiment(opts: ExperimentOptions, console: Console | None = None) -> dict:
    console = console or Console()
    out = opts.out_dir()
    workers = opts.processes()
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write-test"
        probe.write_text("ok")
        probe.unlink()
    except OSError as exc:
        raise ExperimentError(f"cannot write results to {out}: {exc}") from exc
    if workers > 1:
        from trustlab.workers import run_in_workers

        await run_in_workers(opts, out, workers, console)
    else:
        await run_here(opts, out, console)
    return await asyncio.to_thread(analyze, out, out)


async def run_here(opts: ExperimentOptions, out: Path, console: Console) -> None:
    """The whole experiment from this process: every run's files in ``out``."""
    async with connected(opts, out, console) as (agent, screen):
        info = await agent.create_experiment(opts.request())
        (out / "experiment.json").write_text(json.dumps({"id": info.id, **opts.request().model_dump()}, indent=2))
        console.print(f"experiment {info.id}: {len(info.sessions)} runs x {opts.iterations} steps -> {out}")
        try:
            info = await follow(agent, info, opts, console)
        finally:
            written = await collect(agent, screen, await agent.experiment(info.id), out)
        if info.status == "failed":
            raise runs_failed([failure(s) for s in info.sessions if s.status == "failed"], written, out)


def runs_failed(failures: list[str], written: int, out: Path) -> ExperimentError:
    return ExperimentError(f"{len(failures)} run(s) failed ({written} written to {out}):\n  " + "\n  ".join(failures))


def print_decision(summary: dict, out: Path, console: Console) -> None:
    console.print()
    console.print(f"[bold]trusted: {summary['trusted']}[/bold]")
    console.print(summary.get("decision", {}).get("statement", ""))
    for name, s in summary["instructors"].items():
        console.print(f"  {name:>13}: mean final reward {s['avg']:.1f} (min {s['min']:.0f}, max {s['max']:.0f}, "
                      f"std {s['std']:.1f}), {s['interactions']} interactions")
    console.print(f"report: {out / 'report.md'}")
