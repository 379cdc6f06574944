"""An experiment (every instructor x runs x iterations) from this process, and its parts.

Runs over HTTP against the services at their URLs (``TRUSTLAB_*_URL``), starting them
on loopback itself when none answer, or inside this process: the same apps over ASGI
(``transport="inprocess"``) or their core modules called directly (``transport="core"``,
trustlab/core.py). Writes the results folder that `trustlab analyze` reads. Interrupted
(Ctrl-C), it cancels the experiment in the agent and writes what there is; an agent that
goes away (a restart) is waited for, a bounded time, and followed again once it is back,
where it resumed the experiment's sessions itself. trustlab/workers.py runs one over worker
processes with these parts, a system each; trustlab/protocol.py picks one of the two, then
analyses.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from domain.errors import Invalid, NotFound, Unavailable
from domain.metrics import STUDY_INSTRUCTORS
from domain.perception import PERCEPTIONS
from domain.records import RunRecord, run_path
from services.agent.schemas import ExperimentCreate, ExperimentInfo, Learner, SessionInfo
from services.common.serve import URL_ENV, default_url
from trustlab.spawning import warm_children
from trustlab.transports import LOCAL_TRANSPORTS, TRANSPORTS

if TYPE_CHECKING:  # the clients (httpx, aiohttp) are imported where a transport needs them: not on the core
    from services.agent.client import AgentClient
    from services.screen.client import ScreenClient

#: steps asked of the agent at a time when a run's steps are written
STEPS_PAGE = 10_000


class ExperimentError(Unavailable):
    """The experiment could not run to its end: what it needs (the services, the results folder)
    cannot be used, or its runs failed or were cancelled; the message says which."""


class OptionsError(Invalid, ExperimentError):
    """Options of an experiment that do not go together (the command line's: its exit code is 2)."""


class UnknownExperiment(NotFound, ExperimentError):
    """The agent has no experiment of the id given."""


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
    #: seconds to wait for an agent that stopped answering (restarting) before giving up
    agent_wait: float = 120.0
    #: processes of an in-process experiment, each running its share of the runs in a system of
    #: its own; None: as many as useful, min(cores, runs)
    workers: int | None = 1
    #: fields of the simulated camera (CameraModel's), for every session
    camera: dict[str, Any] = field(default_factory=dict)
    #: the memory's perception profile (one of PERCEPTIONS); None: the memory's own setting
    #: (TRUSTLAB_MEMORY_PERCEPTION, else services.memory.settings.DEFAULT_PERCEPTION)
    perception: str | None = None
    #: choosing sessions ({"name", "params"} of a domain.trust model): each run one session over all the
    #: instructors, the model choosing whom to ask; None: a session per instructor (the study's protocol)
    trust_model: dict[str, Any] | None = None

    def out_dir(self) -> Path:
        return self.out or Path("results") / datetime.now().strftime("%Y%m%d-%H%M%S")

    @property
    def total_runs(self) -> int:
        return len(self.sessions_of_a_run) * self.runs

    @property
    def sessions_of_a_run(self) -> tuple[str, ...]:
        """What each run's sessions are named: the instructors, or (choosing among them all) the trust model."""
        return (self.trust_model["name"],) if self.trust_model else self.instructors

    def processes(self) -> int:
        """How many worker processes run the experiment (1: this process alone)."""
        if self.workers is not None and self.workers < 1:
            raise OptionsError(f"--workers must be at least 1, not {self.workers}")
        if self.transport not in TRANSPORTS:
            raise OptionsError(f"transport must be one of {', '.join(TRANSPORTS)}, not {self.transport!r}")
        if self.perception is not None and self.perception not in PERCEPTIONS:
            raise OptionsError(f"--perception must be one of {', '.join(PERCEPTIONS)}, not {self.perception!r}")
        if self.transport not in LOCAL_TRANSPORTS:
            if (self.workers or 1) > 1:
                raise OptionsError("--workers is for --transport inprocess or core: over http the services "
                                   "are separate processes already (their agent runs every session)")
            return 1
        from clients.pepper.profiles import is_simulated

        if not is_simulated(self.robot):
            if self.transport == "core":
                raise OptionsError(f"--transport core runs the simulated robot only, not {self.robot}: "
                                   "use --transport http")
            if (self.workers or 1) > 1:
                raise OptionsError(f"--workers is for the simulated robot: the sessions of {self.robot} take "
                                   "turns before its one monitor, in one agent")
            return 1
        return min(self.workers or default_workers(self.total_runs), self.total_runs)

    def run_label(self, k: int) -> str:
        """The run at position k of the (instructor, run) order, as the progress bars name it."""
        return f"{self.sessions_of_a_run[k // self.runs]} run {k % self.runs + 1}"

    def request(self, shard: tuple[int, int] | None = None) -> ExperimentCreate:
        return ExperimentCreate(instructors=list(self.instructors), runs=self.runs, iterations=self.iterations,
                                seed=self.seed, robot=self.robot, learner=self.learner,
                                instructor_params=self.instructor_params, shard=shard,
                                camera=dict(self.camera), trust_model=self.trust_model)


def default_workers(runs: int, cores: int | None = None, warm: bool | None = None) -> int:
    """How many worker processes share ``runs`` on ``cores`` (default: this machine's): a core each,
    or, where workers start warm (forked: trustlab/spawning.py) and a few more share the runs out
    evenly, the fewest that do, up to two a core (15 runs on 2 cores: 3 workers of 5, not 8 and 7,
    the last of which would run on alone while a core waits)."""
    cores = cores or os.cpu_count() or 1
    if (warm_children() if warm is None else warm) and runs % cores:
        for count in range(cores + 1, 2 * cores + 1):
            if runs % count == 0:
                return count
    return cores


def configured_urls() -> dict[str, str]:
    """The services' URLs from TRUSTLAB_*_URL (DESIGN's defaults otherwise), checked."""
    import httpx

    from trustlab.launcher import ORDER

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
async def connected(opts: ExperimentOptions, out: Path, console: Console, db: str = "agent.sqlite",
                    defer: Callable[[Callable[[], None]], Any] | None = None,
                    on_launch: Callable[[Any], None] | None = None):
    """Yields (agent client, screen client), starting the services when needed (their
    agent's database: ``out / db``; ``on_launch`` is handed the launcher that started them).
    Services it started are stopped on the way out; given ``defer``, in a thread whose join is
    handed to it (the caller's analysis goes on meanwhile)."""
    if opts.transport == "core":
        from trustlab.core import core_system

        async with core_system(scene=opts.scene, db=out / db, perception=opts.perception) as pair:
            yield pair
        return
    from services.agent.client import AgentClient
    from services.screen.client import ScreenClient

    if opts.transport == "inprocess":
        from trustlab.system import inprocess_system

        async with inprocess_system(scene=opts.scene, db=out / db, perception=opts.perception) as clients:
            yield (AgentClient("http://agent.inprocess", http=clients["agent"]),
                   ScreenClient("http://screen.inprocess", http=clients["screen"]))
        return
    import httpx

    from trustlab.launcher import Launcher, LaunchError, answering

    urls = configured_urls()
    up = await asyncio.to_thread(answering, urls)
    launcher = None
    if all(up.values()):
        console.print(f"using the running services: agent {urls['agent']}")
        if opts.scene:
            console.print("[yellow]--scene is ignored: the services are already running with their own "
                          "scene[/yellow]")
        await check_perception(urls["memory"], opts.perception)
    elif not any(up.values()):
        env = {"TRUSTLAB_AGENT_DB": str(out / db)}
        if opts.perception:
            env["TRUSTLAB_MEMORY_PERCEPTION"] = opts.perception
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
        if on_launch is not None:
            on_launch(launcher)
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
        if launcher is not None and defer is not None:
            stopping = threading.Thread(target=launcher.stop, name="trustlab-stop-services")
            stopping.start()
            defer(stopping.join)
        elif launcher is not None:
            await asyncio.to_thread(launcher.stop)


async def check_perception(memory_url: str, perception: str | None) -> None:
    """Refuse a ``--perception`` that the running memory does not run: a flag cannot change
    the settings of a service started elsewhere."""
    if perception is None:
        return
    from services.memory.client import MemoryClient

    async with MemoryClient(memory_url, timeout=10) as memory:
        running = (await memory.memories()).perception
    if running != perception:
        raise ExperimentError(
            f"--perception {perception}: the memory service running at {memory_url} runs the {running!r} "
            f"profile, and a flag cannot change a service started elsewhere. Restart it with "
            f"TRUSTLAB_MEMORY_PERCEPTION={perception} (or `trustlab serve memory --perception {perception}`), "
            "or stop the services so that the experiment starts its own")


class RunsProgress:
    """The progress bars: one per run, in the (instructor, run) order, and one for all runs.

    Redrawn by :meth:`refresh` from the caller's polling loop, not by rich's refresh
    thread: in-process that thread drew while the sessions ran and, with the GIL
    hand-offs it forced, slowed the steps.
    """

    def __init__(self, opts: ExperimentOptions, console: Console) -> None:
        columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                   TextColumn("{task.fields[reward]}"), TimeElapsedColumn(), TimeRemainingColumn())
        self.progress = Progress(*columns, console=console, transient=False, auto_refresh=False)
        self.overall = self.progress.add_task("[bold]all runs", total=opts.total_runs * opts.iterations, reward="")
        self.bars = [self.progress.add_task(f"{name:>13} run {run + 1}", total=opts.iterations, reward="")
                     for name in opts.sessions_of_a_run for run in range(opts.runs)]
        self.done = [0] * len(self.bars)
        self.waiting: str | None = None

    def __enter__(self) -> RunsProgress:
        self.progress.start()
        return self

    def __exit__(self, *exc) -> None:
        self.progress.stop()

    def show(self, k: int, s: SessionInfo) -> None:
        """The session of the run at position k, as last seen."""
        self.progress.update(self.bars[k], completed=s.steps_done,
                             reward=f"reward {s.cumulative_reward:+d}  asked {s.interactions}" + _status_note(s))
        self.done[k] = s.steps_done
        self.progress.update(self.overall, completed=sum(self.done))

    def wait(self, note: str | None) -> None:
        """Say on the overall bar what the experiment waits for (None: nothing, it goes on)."""
        if note != self.waiting:
            self.waiting = note
            self.progress.update(self.overall, description=f"[yellow]all runs: {note}" if note else "[bold]all runs")

    def refresh(self) -> None:
        self.progress.refresh()


def _status_note(s: SessionInfo) -> str:
    if s.status == "queued":
        return f"  [dim]queued #{s.queue_position}[/dim]" if s.queue_position else "  [dim]queued[/dim]"
    if s.status in ("failed", "cancelled"):
        return f"  [red]{s.status}[/red]"
    return ""


def failure(s: SessionInfo) -> str:
    return f"{s.instructor} run {s.config.get('run', 0) + 1}: {s.error}"


async def follow(agent: AgentClient, info: ExperimentInfo, opts: ExperimentOptions, console: Console,
                 gone: Callable[[], str | None] | None = None) -> ExperimentInfo:
    """Progress bars until every session has finished (or one failed, or was cancelled).

    An agent that stops answering is waited for, up to ``opts.agent_wait`` seconds, the wait on
    the progress display; back (restarted on its database), it has resumed the sessions itself.
    An agent this command started (``gone`` given) is not waited for once ``gone()`` says its
    process exited.
    """
    from services.common.errors import ServiceError

    lost_at = None
    with RunsProgress(opts, console) as progress:
        while True:
            try:
                info = await agent.experiment(info.id)
            except ServiceError as exc:
                if not exc.unreachable:
                    raise
                exited = None if gone is None else await exit_of(gone, grace=2.0 if lost_at is None else 0.0)
                if exited is not None:
                    raise ExperimentError(f"{exited}\nexperiment {info.id} stopped with it") from exc
                now = time.monotonic()
                if lost_at is None:
                    lost_at = now
                    console.print(f"[yellow]{exc}[/yellow]", soft_wrap=True)
                    console.print(f"[yellow]waiting up to {opts.agent_wait:.0f} s for it to come back[/yellow]")
                if now - lost_at > opts.agent_wait:
                    raise ExperimentError(
                        f"the agent at {agent.base_url} did not answer for {opts.agent_wait:.0f} s; experiment "
                        f"{info.id} goes on there if it comes back (`trustlab sessions`, `trustlab cancel "
                        f"{info.id}`)") from exc
                progress.wait(f"agent unreachable, waiting ({now - lost_at:.0f} s of {opts.agent_wait:.0f} s)")
                progress.refresh()
                await asyncio.sleep(max(opts.poll, 0.5))
                continue
            if lost_at is not None:
                console.print(f"the agent answers again after {time.monotonic() - lost_at:.1f} s: "
                              f"following experiment {info.id}")
                lost_at = None
                progress.wait(None)
            for k, s in enumerate(info.sessions):
                progress.show(k, s)
            progress.refresh()
            if info.status in ("done", "failed", "cancelled"):
                return info
            await asyncio.sleep(opts.poll)


async def exit_of(gone: Callable[[], str | None], grace: float) -> str | None:
    """What ``gone()`` tells of a process that stopped answering, looked at again for up to
    ``grace`` seconds: a killed process closes its sockets before its parent can reap it."""
    deadline = time.monotonic() + grace
    while (exited := gone()) is None and time.monotonic() < deadline:
        await asyncio.sleep(0.05)
    return exited


async def collect(agent: AgentClient, screen: ScreenClient, info: ExperimentInfo, out: Path,
                  scene: bool = True) -> int:
    """Write every run's steps so far, and the record of each finished run (and the scene's
    picture); returns how many runs finished (an interrupted run keeps its steps here and in
    the agent's database). The runs are asked for at once: over HTTP the agent encodes one
    while this process writes another; their steps come :data:`STEPS_PAGE` at a time."""

    async def one(s: SessionInfo) -> bool:
        path = run_path(out, s.instructor, s.config.get("run") or 0)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.stem + ".steps.jsonl.tmp")
        with tmp.open("w", encoding="utf-8") as f:  # page by page: a page of steps in memory at a time
            offset = 0
            while page := await agent.steps(s.id, offset=offset, limit=STEPS_PAGE):
                f.write("".join(json.dumps(step) + "\n" for step in page))
                offset = page[-1]["step"]
        tmp.replace(path.with_name(path.stem + ".steps.jsonl"))
        if s.status != "done":
            return False
        RunRecord.from_dict(await agent.record(s.id), source=f"session {s.id}").save(path)
        return True

    written = sum(await asyncio.gather(*(one(s) for s in info.sessions)))
    if scene:
        (out / "scene.png").write_bytes(await screen.scene_png())
    return written


async def run_here(opts: ExperimentOptions, out: Path, console: Console,
                   on_start: Callable[[], None] | None = None,
                   defer: Callable[[Callable[[], None]], Any] | None = None) -> None:
    """The whole experiment from this process: every run's files in ``out``; ``on_start`` is
    called once the services answer and the experiment is posted; ``defer`` as :func:`connected`'s."""
    launched = []  # the launcher, when this command starts the services itself
    async with connected(opts, out, console, defer=defer, on_launch=launched.append) as (agent, screen):
        info = await agent.create_experiment(opts.request())
        (out / "experiment.json").write_text(json.dumps({"id": info.id, **opts.request().model_dump()}, indent=2))
        console.print(f"experiment {info.id}: {len(info.sessions)} runs x {opts.iterations} steps -> {out}")
        if on_start is not None:
            on_start()
        done = None  # the experiment as its last poll saw it finished: not asked for again
        try:
            info = await follow(agent, info, opts, console,
                                gone=(lambda: launched[0].exited("agent")) if launched else None)
            done = info if info.status == "done" else None
        except (asyncio.CancelledError, KeyboardInterrupt):  # Ctrl-C: the agent stops it too
            await cancel_posted(agent, info.id, console)
            raise
        finally:
            written = await collect_what_there_is(agent, screen, info.id, out, console, done)
        if info.status == "failed":
            raise runs_failed([failure(s) for s in info.sessions if s.status == "failed"], written, out)
        if info.status == "cancelled":
            raise ExperimentError(f"experiment {info.id} was cancelled in the agent ({written} finished run(s) "
                                  f"written to {out})")


async def cancel_posted(agent: AgentClient, experiment_id: str, console: Console) -> None:
    from services.common.errors import ServiceError

    try:
        info = await agent.cancel_experiment(experiment_id)
    except ServiceError as exc:
        console.print(f"[red]experiment {experiment_id} could not be cancelled: {exc}; `trustlab cancel "
                      f"{experiment_id}` stops it[/red]")
        return
    console.print(f"[yellow]experiment {experiment_id} cancelled in the agent after {info.steps_done} steps "
                  "(kept)[/yellow]")


async def collect_what_there_is(agent: AgentClient, screen: ScreenClient, experiment_id: str, out: Path,
                                console: Console, info: ExperimentInfo | None = None) -> int:
    """:func:`collect` (of ``info``, else of the experiment as the agent has it now), unless the
    agent is gone (then nothing is written, and it says so)."""
    from services.common.errors import ServiceError

    try:
        return await collect(agent, screen, info or await agent.experiment(experiment_id), out)
    except ServiceError as exc:
        if not exc.unreachable:
            raise
        console.print(f"[red]the runs' steps are not written: {exc}[/red]")
        return 0


async def post_detached(opts: ExperimentOptions, console: Console) -> ExperimentInfo:
    """`--detach`: post the experiment to the running agent and return; it runs on there."""
    if opts.transport != "http":
        raise OptionsError("--detach posts to running services: it is for --transport http")
    url = configured_urls()["agent"]
    from services.agent.client import AgentClient
    from trustlab.launcher import healthy

    if not await asyncio.to_thread(healthy, url):
        raise ExperimentError(f"--detach needs a running agent, and none answers at {url} (start the services "
                              "with `trustlab up`): services this command started would stop as it returns")
    await check_perception(configured_urls()["memory"], opts.perception)
    async with AgentClient(url, timeout=30) as agent:
        info = await agent.create_experiment(opts.request())
    for line in (f"experiment {info.id} posted to the agent at {url}: {len(info.sessions)} runs x {opts.iterations} "
                 "steps", f"  follow  trustlab attach {info.id}   (its results folder once it ends; or "
                 f"trustlab sessions, curl {url}/experiments/{info.id})",
                 f"  cancel  trustlab cancel {info.id}"):
        console.print(line, soft_wrap=True, highlight=False)
    return info


def options_of(info: ExperimentInfo, out: Path, agent_wait: float) -> ExperimentOptions:
    """What the progress display and the results folder need of a posted experiment, from the
    agent's view of it: its sessions, named and ordered (instructor, run) as the request's."""
    names = tuple(dict.fromkeys(s.instructor for s in info.sessions))
    return ExperimentOptions(runs=max(len(info.sessions) // max(len(names), 1), 1), instructors=names,
                             iterations=max(info.steps_total // max(len(info.sessions), 1), 1), out=out,
                             agent_wait=agent_wait)


async def attach(experiment_id: str, out: Path, console: Console, agent_wait: float = 120.0,
                 on_start: Callable[[], None] | None = None) -> ExperimentInfo:
    """`trustlab attach`: follow an experiment posted earlier (running, queued, paused or ended) in
    the agent at TRUSTLAB_AGENT_URL with :func:`follow`'s display, then write its runs into
    ``out`` with :func:`collect`, as :func:`run_here` does. Ctrl-C detaches: the experiment goes on."""
    from services.agent.client import AgentClient
    from services.common.errors import ServiceError
    from services.screen.client import ScreenClient
    from trustlab.launcher import healthy

    urls = configured_urls()
    async with AgentClient(urls["agent"], timeout=30) as agent, ScreenClient(urls["screen"], timeout=30) as screen:
        try:
            info = await agent.experiment(experiment_id)
        except ServiceError as exc:
            if exc.status == 404:
                raise UnknownExperiment(f"no experiment {experiment_id!r} at {agent.base_url} (`trustlab sessions` "
                                        "shows the experiments beside their sessions)") from exc
            if exc.unreachable:
                raise ExperimentError(f"no agent answers at {agent.base_url}: point TRUSTLAB_AGENT_URL at the "
                                      f"agent that runs experiment {experiment_id}") from exc
            raise
        opts = options_of(info, out, agent_wait)
        (out / "experiment.json").write_text(json.dumps({"id": info.id, "agent": agent.base_url}, indent=2))
        console.print(f"attached to experiment {info.id} at {agent.base_url}: {len(info.sessions)} runs x "
                      f"{opts.iterations} steps -> {out}", soft_wrap=True, highlight=False)
        if on_start is not None:
            on_start()
        try:
            info = await follow(agent, info, opts, console)
        except (asyncio.CancelledError, KeyboardInterrupt):
            console.print(f"[yellow]detached: experiment {info.id} goes on in the agent; `trustlab attach "
                          f"{info.id}` follows it again, `trustlab cancel {info.id}` stops it[/yellow]",
                          soft_wrap=True, highlight=False)
            raise
        scene = await asyncio.to_thread(healthy, urls["screen"])
        if not scene:
            console.print(f"[yellow]no screen answers at {urls['screen']}: the scene's picture is left out "
                          "(TRUSTLAB_SCREEN_URL)[/yellow]")
        written = await collect(agent, screen, info, out, scene=scene)
    if info.status == "failed":
        raise runs_failed([failure(s) for s in info.sessions if s.status == "failed"], written, out)
    if info.status == "cancelled":
        raise ExperimentError(f"experiment {info.id} was cancelled in the agent: what ran is written to {out} "
                              f"({written} finished run(s) and the steps of every run; `trustlab analyze {out}` "
                              "summarises the finished ones)")
    return info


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
