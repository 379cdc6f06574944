"""The `trustlab` command: serve the services, run the study, analyse recordings."""

from __future__ import annotations

import asyncio
import functools
from collections.abc import Callable
from pathlib import Path

import typer

from domain.errors import DomainError, Invalid, kind_of
from domain.metrics import STUDY_INSTRUCTORS
from domain.params import bounds
from domain.perception import DEFAULT_PERCEPTION, PERCEPTIONS
from domain.sarsa import learner_fields
from domain.trust import MODELS
from services.common.serve import DEFAULT_HOST, SERVICES
from trustlab.calibration import DEFAULT_TRIALS
from trustlab.transports import TRANSPORTS, forks_workers
from trustlab.trust import DEFAULT_SCENARIOS

#: the exit code of an error whose kind is Invalid (what was given is wrong: an option, a file or an
#: id it names), as for a command line Click refuses; any other kind exits 1
EXIT_INVALID = 2


def _refusing(command: Callable) -> Callable:
    """``command`` with the CLI's one handler of the project's errors: a DomainError is printed as
    ``error: <message>`` and exits with :data:`EXIT_INVALID` when its kind is Invalid, else 1."""

    @functools.wraps(command)
    def run(*args, **kwargs):
        try:
            return command(*args, **kwargs)
        except DomainError as exc:
            _fail(exc.message, EXIT_INVALID if kind_of(exc) is Invalid else 1)

    return run


class _Commands(typer.Typer):
    """A Typer app whose every command refuses through :func:`_refusing`."""

    def command(self, *args, **kwargs):
        register = super().command(*args, **kwargs)
        return lambda command: register(_refusing(command))


app = _Commands(add_completion=False, no_args_is_help=True, help=__doc__)


@app.callback()
def main() -> None:
    """TrustLab: robot trust from the cost of visual recall (ICDL 2021, reimplemented)."""


def _learner_option(name: str):
    """The CLI option of a learner parameter: its default, bounds and help from LearnerParams' declaration."""
    field = learner_fields()[name]
    limits = bounds(field)  # open ends (mu > 0) are LearnerParams' to refuse, naming them
    return typer.Option(field.default, min=limits.get("ge", limits.get("gt")), max=limits.get("le", limits.get("lt")),
                        help=field.description)


def _perception_option(what: str):
    """``--perception PROFILE``: the memory's perception profile for ``what`` (one of domain.perception's)."""
    return typer.Option(None, help=f"{what}: perception profile, {'|'.join(PERCEPTIONS)} (sets "
                                   f"TRUSTLAB_MEMORY_PERCEPTION; default: that variable, else {DEFAULT_PERCEPTION})")


def _check_perception(perception: str | None) -> None:
    if perception is not None and perception not in PERCEPTIONS:
        _fail(f"--perception must be one of {', '.join(PERCEPTIONS)}, not {perception!r}", 2)


def _check_robot(robot: str) -> str:
    """``--robot`` normalised by the robot's one check (the agent's, for its requests), else exit 2 saying why."""
    from clients.pepper.robot import check_robot_spec

    try:
        return check_robot_spec(robot)
    except ValueError as exc:
        _fail(f"--robot: {exc}", 2)


def _fail(message: str, code: int = 1) -> None:
    typer.secho(f"error: {message}", fg=typer.colors.RED, err=True)
    raise typer.Exit(code)


@app.command()
def serve(
    name: str = typer.Argument(..., help=f"one of: {', '.join(SERVICES)}"),
    host: str = typer.Option(DEFAULT_HOST, help="address to bind (loopback unless told otherwise)"),
    port: int = typer.Option(None, help="port (default: the service's own, see DESIGN)"),
    log_level: str = typer.Option("info"),
    perception: str = _perception_option("memory"),
) -> None:
    """Run one service in the foreground."""
    import os

    from services.common.serve import serve as run

    if name not in SERVICES:
        _fail(f"unknown service {name!r}; choose one of {', '.join(SERVICES)}", 2)
    if perception is not None:
        if name != "memory":
            _fail(f"--perception is the memory service's: {', '.join(PERCEPTIONS)}", 2)
        _check_perception(perception)
        os.environ["TRUSTLAB_MEMORY_PERCEPTION"] = perception
    run(name, host=host, port=port, log_level=log_level)


@app.command()
def up(
    host: str = typer.Option(DEFAULT_HOST, envvar="TRUSTLAB_HOST",
                             help="address the services bind (loopback by default; 0.0.0.0: every interface)"),
    scene: Path = typer.Option(None, help="scene folder (memory/, cells/, layout.json)", exists=True,
                               file_okay=False),
    perception: str = _perception_option("the memory"),
) -> None:
    """Start memory, instructors, screen and agent, print their URLs, stop them all on Ctrl-C or SIGTERM.

    Each runs on its DESIGN port, or on the one its TRUSTLAB_<NAME>_URL names.
    """
    from trustlab.launcher import Launcher, run_until_signal

    def announce(urls: dict[str, str]) -> None:
        typer.echo("TrustLab is up:")
        for name, url in urls.items():
            typer.echo(f"  {name:<12} {url}   (API docs {url}/docs)")
        typer.echo(f"  kiosk page   {urls['screen']}/")
        typer.echo(f"  perception   {_memory_perception(urls['memory'])}")
        typer.echo(f"  agent data   {_agent_data(urls['agent'])}")
        typer.echo(f"  try          curl '{urls['instructors']}/instructors/reliable/suggest?state=3'")
        typer.echo("Ctrl-C stops them all.")

    _check_perception(perception)
    env = {"TRUSTLAB_SCREEN_SCENE": str(scene), "TRUSTLAB_MEMORY_SCENE": str(scene)} if scene else {}
    if perception:
        env["TRUSTLAB_MEMORY_PERCEPTION"] = perception
    died = run_until_signal(Launcher(host=host, env=env), announce)
    if died:
        _fail(died)
    typer.echo("stopped.")


def _memory_perception(url: str) -> str:
    """The perception the memory launched by `up` runs, as it reports it."""
    import httpx

    try:
        p = httpx.get(f"{url}/healthz", timeout=5).json()["pipeline"]
    except (httpx.HTTPError, ValueError, KeyError, TypeError):
        return "(see GET /memories)"
    return f"{p['profile']} (order {p['order']}, energy rule {p['energy']}; GET /memories has every part)"


def _agent_data(url: str) -> str:
    """Where the agent launched by `up` keeps its sessions (it reads the same environment), and
    how many unfinished ones it found there and resumed."""
    import httpx
    from pydantic import ValidationError

    from services.agent.settings import AgentSettings

    try:
        where = str(AgentSettings().db.resolve())
    except ValidationError:  # the agent itself started, so this cannot be; say nothing wrong
        where = "(see TRUSTLAB_AGENT_DB)"
    try:
        resumed = httpx.get(f"{url}/healthz", timeout=5).json()["sessions_resumed"]
    except (httpx.HTTPError, ValueError, KeyError):
        return where
    if not resumed:
        return f"{where}   (no unfinished sessions to resume)"
    return (f"{where}   (resuming {resumed} unfinished session(s): `trustlab sessions` lists them, "
            "`trustlab cancel ID` stops one)")


@app.command()
def experiment(
    runs: int = typer.Option(5, min=1, help="runs per instructor"),
    iterations: int = typer.Option(500, min=1, help="learning steps per run"),
    seed: int = typer.Option(1, min=0, help="seed of the whole experiment (each run's seed derives from it)"),
    out: Path = typer.Option(None, help="results folder (default results/<timestamp>)"),
    instructors: str = typer.Option(",".join(STUDY_INSTRUCTORS), help="comma-separated instructor names"),
    scene: Path = typer.Option(None, help="scene folder", exists=True, file_okay=False),
    robot: str = typer.Option("sim", help='"sim" (Pepper; sim:nao, sim:pepper), or tcp://HOST:PORT of a NAOqi robot '
                                          '(or trustlab robot-sim)'),
    transport: str = typer.Option("http", help='"http" (services over HTTP), "inprocess" (the services\' apps '
                                  'in this process, no sockets) or "core" (their core modules: no ASGI either)'),
    epsilon: float = _learner_option("epsilon"),
    mu: float = _learner_option("mu"),
    gamma: float = _learner_option("gamma"),
    reliability: float = typer.Option(None, min=0, max=1, help="for the 'mixed' instructor"),
    workers: int = typer.Option(None, min=1, help="processes sharing the runs, each with an in-process system "
                                "of its own (inprocess and core only; default: a core each, or a few more "
                                "that share the runs out evenly: 3 for 15 runs on 2 cores)"),
    detach: bool = typer.Option(False, "--detach", help="post the experiment to the running agent, print its id "
                                "and return (follow it with `trustlab attach`, stop it with `trustlab cancel`)"),
    agent_wait: float = typer.Option(120.0, min=0, help="seconds to wait for an agent that stops answering "
                                     "(restarting) before giving up"),
    camera: Path = typer.Option(None, help="a calibrated profile (`trustlab calibrate`'s profile.json) or a JSON "
                                "object of camera fields: the simulated camera, and the memory's U when this "
                                "command starts the services", exists=True, dir_okay=False),
    perception: str = _perception_option("the memory the runs recall with (over http: the services this "
                                         "command starts; running ones must run it already)"),
    trust_model: str = typer.Option(None, help="choosing sessions: each run is one session over all the "
                                    "--instructors, this trust model (name[:key=value...], e.g. thompson) choosing "
                                    "whom to ask on each negative reward; default: one session per instructor"),
) -> None:
    """Run the study's protocol (instructors x runs x iterations) and decide whom the robot trusts.

    With --trust-model, each run is one session in which the robot chooses whom to ask among the
    instructors; it prints whom each run trusts at its end.

    Ctrl-C cancels the experiment in the agent and writes the runs' steps so far (exit code 130).
    """
    if forks_workers(transport, workers, detach):  # (started already by the command's entry, as a rule)
        from trustlab.spawning import start_warm_server

        start_warm_server()  # its imports beside this process' own: the workers are forked from it
    from rich.console import Console

    from domain.sarsa import LearnerParams
    from services.agent.schemas import Learner
    from trustlab.experiment import ExperimentOptions, print_decision
    from trustlab.protocol import run_experiment

    if transport not in TRANSPORTS:
        _fail(f"--transport must be one of {', '.join(TRANSPORTS)}, not {transport!r}", 2)
    _check_perception(perception)
    robot = _check_robot(robot)
    names = tuple(n.strip() for n in instructors.split(",") if n.strip())
    if not names:
        _fail("--instructors names no instructor", 2)
    camera_fields: dict = {}
    if camera is not None:
        import os

        from trustlab.calibration.profile import Profile

        profile = Profile.load(camera)
        camera_fields = profile.camera
        os.environ.update(profile.memory_env())  # the services this command starts read it
    learner = LearnerParams(epsilon=epsilon, mu=mu, gamma=gamma)  # refused naming the bound (exit 2)
    chooser = None
    if trust_model is not None:
        from domain.trust import parse_spec

        name, params = parse_spec(trust_model)  # an unknown model or a parameter out of bounds: exit 2
        if len(set(names)) < 2:
            _fail("--trust-model chooses among two instructors or more: name them with --instructors", 2)
        chooser = {"name": name, "params": params}
    opts = ExperimentOptions(trust_model=chooser,
        camera=camera_fields, runs=runs, iterations=iterations, seed=seed, out=out, instructors=names, scene=scene,
        robot=robot, transport=transport, learner=Learner(**learner.as_dict()),
        instructor_params={"reliability": reliability} if reliability is not None else {}, workers=workers,
        agent_wait=agent_wait, perception=perception,
    )
    opts.processes()
    console = Console()
    if detach:
        from trustlab.experiment import post_detached

        asyncio.run(post_detached(opts, console))
        return
    out_dir = opts.out_dir()
    opts.out = out_dir
    try:
        summary = asyncio.run(run_experiment(opts, console))
    except KeyboardInterrupt:
        console.print(f"[yellow]interrupted: finished runs are kept in {out_dir}[/yellow]")
        raise typer.Exit(130) from None
    if chooser is not None:
        from trustlab.trust.choosing import print_choosing

        print_choosing(out_dir, chooser["name"], runs, console)
        return
    print_decision(summary, out_dir, console)


@app.command()
def sessions(
    status: str = typer.Option(None, help="only these: queued, running, paused, done, failed or cancelled"),
) -> None:
    """The agent's sessions (at TRUSTLAB_AGENT_URL): status, place in the queue, steps, reward, experiment."""
    from services.agent.schemas import STATUSES
    from trustlab.control import list_sessions, session_lines

    if status is not None and status not in STATUSES:
        _fail(f"--status must be one of {', '.join(STATUSES)}, not {status!r}", 2)
    found = asyncio.run(list_sessions(status))
    for line in session_lines(found):
        typer.echo(line)


@app.command()
def cancel(
    ids: list[str] = typer.Argument(..., help="ids of sessions or experiments (as `trustlab sessions` shows them)"),
) -> None:
    """Cancel sessions or whole experiments in the agent (at TRUSTLAB_AGENT_URL), their steps kept.

    A cancelled session stops at a step boundary and is never resumed.
    """
    from trustlab.control import cancel as cancel_ids

    done, refused = asyncio.run(cancel_ids(ids))
    for line in done:
        typer.echo(line)
    if refused:
        _fail("\n  ".join(["not cancelled:", *refused]))


@app.command()
def attach(
    experiment_id: str = typer.Argument(..., metavar="ID", help="the experiment's id (as `trustlab experiment "
                                        "--detach` prints it, beside its sessions in `trustlab sessions`)"),
    out: Path = typer.Option(None, help="results folder (default results/<timestamp>)"),
    agent_wait: float = typer.Option(120.0, min=0, help="seconds to wait for an agent that stops answering "
                                     "(restarting) before giving up"),
) -> None:
    """Follow an experiment posted earlier (at TRUSTLAB_AGENT_URL) and write its results folder.

    The same progress and results folder as a foreground `trustlab experiment`, from the agent's
    records; an experiment that ended is written at once, a cancelled one as far as it ran.
    Ctrl-C detaches and leaves the experiment running (exit code 130).
    """
    from rich.console import Console

    from trustlab.experiment import ExperimentOptions, print_decision
    from trustlab.protocol import attach_experiment

    console = Console()
    out_dir = ExperimentOptions(out=out).out_dir()
    try:
        summary, info = asyncio.run(attach_experiment(experiment_id, out_dir, console, agent_wait))
    except KeyboardInterrupt:
        raise typer.Exit(130) from None
    chooser = info.sessions[0].config.get("trust_model") if info.sessions else None
    if chooser:
        from trustlab.trust.choosing import print_choosing

        print_choosing(out_dir, chooser["name"], len(info.sessions), console)
        return
    print_decision(summary, out_dir, console)


@app.command()
def calibrate(
    data: Path = typer.Option(None, help="the study's Data/ folder (default: ../shared/icdl2021/Data if found)",
                              exists=True, file_okay=False),
    scene: Path = typer.Option(None, help="scene folder to calibrate on (default: the built-in scene); on the "
                               "study's scene (`trustlab scene import-study`) the fit also holds each cell's "
                               "mean energy against the study's", exists=True, file_okay=False),
    out: Path = typer.Option(Path("results/calibration"), help="where the profile and the report go"),
    seed: int = typer.Option(0, min=0, help="seed of the search and of every trial's protocol"),
    trials: int = typer.Option(DEFAULT_TRIALS, min=1, help="trials of the search (each one full protocol on the "
                               "core); the default keeps a calibration under 30 minutes on two cores"),
    workers: int = typer.Option(2, min=1, help="trials run at once, each in a process of its own"),
    runs: int = typer.Option(5, min=1, help="runs per instructor in a trial (the study's 5)"),
    iterations: int = typer.Option(500, min=1, help="steps per run in a trial (the study's 500)"),
    robot: str = typer.Option("sim", help="the simulated robot: sim (Pepper, fitted to the first study's sessions) "
                              "or sim:nao (fitted, perception alone, to the successor study's base runs: --data "
                              "its Data/ folder, --scene the study's scene)"),
) -> None:
    """Fit the simulated camera's physical parameters and the study profile's U to the study's recorded sessions.

    Writes OUT/profile.json (load it with `trustlab experiment --camera FILE`), OUT/report.md
    with each statistic beside its target, the out-of-sample checks (cross-validation over
    cells on the study's scene, Pepper's later sessions, the full protocol on both scenes
    beside Table I), its figures, and OUT/trials.jsonl. With --robot sim:nao: the Nao's camera
    fitted to its base runs' per-cell energies and judged on its runs held back.
    """
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from trustlab.calibration.run import calibrate as run

    robot = _check_robot(robot)
    if robot == "sim:nao":
        return _calibrate_nao(data, scene, out, seed, trials)
    if robot not in ("sim", "sim:pepper"):
        _fail(f"--robot: calibrate fits a simulated robot, sim (Pepper) or sim:nao, not {robot!r}", 2)
    with Progress(TextColumn("calibrating"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.description}"),
                  TimeElapsedColumn()) as bar:
        task = bar.add_task("", total=trials)

        def progress(done: int, value: float, best: float) -> None:
            bar.update(task, completed=done, description=f"objective {value:.3f}, best {best:.3f}")

        profile = run(out, data=data, scene=scene, seed=seed, trials=trials, workers=workers, runs=runs,
                      iterations=iterations, progress=progress)
    typer.echo(f"profile: {out / 'profile.json'} (objective {profile.calibration['objective']:.4f})")
    typer.echo(f"report: {out / 'report.md'}")


def _calibrate_nao(data: Path | None, scene: Path | None, out: Path, seed: int, trials: int) -> None:
    """``calibrate --robot sim:nao``: the Nao's camera, perception alone (trustlab.calibration.robot)."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from services.common.scene import load_scene
    from trustlab.calibration.robot import calibrate_robot
    from trustlab.scaffold import recorded_data

    data = data or recorded_data()
    if data is None:
        _fail("no recordings of the Nao found: pass --data ../shared/tcds2022/Data", 2)
    if scene is None:
        _fail("--robot sim:nao needs the scene the Nao looked at: --scene DIR, the study's scene "
              "(trustlab scene import-study ../shared/icdl2021 --out DIR)", 2)
    with Progress(TextColumn("calibrating sim:nao"), BarColumn(), MofNCompleteColumn(),
                  TextColumn("{task.description}"), TimeElapsedColumn()) as bar:
        task = bar.add_task("", total=trials)

        def progress(done: int, value: float, best: float) -> None:
            bar.update(task, completed=done, description=f"objective {value:.3f}, best {best:.3f}")

        profile = calibrate_robot(out, robot="sim:nao", data=data, scene=load_scene(scene), seed=seed, trials=trials,
                                  progress=progress)
    pooled = profile["calibration"]["judged"]["conditions"]["held back, pooled"]
    typer.echo(f"profile: {out / 'profile.json'} (per-cell rho on the runs held back, pooled: {pooled['rho']:.2f})")
    typer.echo(f"report: {out / 'report.md'}")


@app.command()
def analyze(
    path: Path = typer.Argument(..., help="a results folder, or the study's Data/ folder of pickles"),
    out: Path = typer.Option(None, help="where to write (default: PATH itself for a results folder, "
                                        "else results/analysis-<name>)"),
) -> None:
    """The summary, report and figures from recorded sessions."""
    from rich.console import Console

    from domain.records import is_results_dir
    from trustlab.analysis.folder import analyze as run_analysis
    from trustlab.experiment import print_decision

    out = out or (path if is_results_dir(path) else Path("results") / f"analysis-{path.resolve().name}")
    summary = run_analysis(path, out)
    if "conditions" in summary:  # the successor study's scaffolding conditions
        from trustlab.analysis.scaffolding import print_summary

        print_summary(summary, out, Console())
    else:
        print_decision(summary, out, Console())


@app.command()
def scaffold(
    runs: int = typer.Option(10, min=1, help="runs per condition"),
    iterations: int = typer.Option(298, min=1, help="learning steps per run"),
    conditions: str = typer.Option("caregiver-tom,caregiver-trust,caregiver-base,trust-transfer",
                                   help="comma-separated conditions"),
    trust: str = typer.Option(None, help="the trust component: a run file or results folder of this system, a "
                                         "session or experiment id, or a Q matrix file (.pkl, .npy); "
                                         "default: learnt first (reliable instructor, best run)"),
    learner: str = typer.Option("sim:nao", help="the learner robot: sim:nao or sim:pepper"),
    seed: int = typer.Option(1, help="root seed of every run"),
    out: Path = typer.Option(None, help="output folder (default results/scaffold-seed<S>); rerun to resume"),
    scene: Path = typer.Option(None, help="scene folder (memory/, cells/, layout.json)", exists=True,
                               file_okay=False),
    trust_runs: int = typer.Option(10, min=1, help="runs of the reliable instructor to learn the trust component"),
    trust_iterations: int = typer.Option(498, min=1, help="steps of each of those runs"),
) -> None:
    """The successor study's robot-robot scaffolding ablation (caregivers and trust transfer), on the core."""
    from trustlab.analysis.scaffolding import print_summary
    from trustlab.scaffold import ScaffoldOptions, run_scaffold

    out = out or Path("results") / f"scaffold-seed{seed}"
    opts = ScaffoldOptions(runs=runs, iterations=iterations, trust=trust, learner=learner, seed=seed, out=out,
                           scene=scene, trust_runs=trust_runs, trust_iterations=trust_iterations,
                           conditions=tuple(c.strip() for c in conditions.split(",") if c.strip()))
    from rich.console import Console

    console = Console()
    summary = run_scaffold(opts, console)  # bad options, a folder begun with others, a wrong trust component: exit 2
    print_summary(summary, out, console)


@app.command()
def sweep(
    config: Path = typer.Argument(..., exists=True, dir_okay=False,
                                  help="sweep file (.toml, .yaml, .yml): a grid or random search"),
    address: str = typer.Option(None, help="an existing Ray cluster: auto, HOST:6379 or ray://HOST:10001 "
                                           "(default: a local Ray instance)"),
    out: Path = typer.Option(None, help="results folder (default results/sweep-<file name>); rerun to resume"),
    parallel: int = typer.Option(None, min=1, help="trials in flight at once (default: the cluster's CPUs)"),
    cpus: int = typer.Option(None, min=1, help="CPUs of the local Ray instance (default: all of this machine's)"),
    perception: str = _perception_option("every trial's memory (as `perception` in the file's [fixed])"),
) -> None:
    """Run a parameter sweep on Ray: one experiment per trial, one table, a trust-margin plot."""
    from trustlab.sweep import main as run_sweep

    _check_perception(perception)
    raise typer.Exit(run_sweep(config, address, out, parallel=parallel, cpus=cpus, perception=perception))


trust_app = _Commands(no_args_is_help=True, help="Trust models: whom the robot trusts among several instructors.")
app.add_typer(trust_app, name="trust")


@trust_app.command("compare")
def trust_compare(
    scenarios: str = typer.Option(",".join(DEFAULT_SCENARIOS), help="comma-separated scenario names (files of "
                                  "trustlab/trust/scenarios/) or .toml files"),
    models: str = typer.Option(",".join(MODELS), help="comma-separated trust models, each name[:key=value...] "
                               "(e.g. bayes-net:episodic=true)"),
    runs: int = typer.Option(10, min=1, help="runs of each model in each scenario (paired seeds) and of each "
                             "offline interleaving"),
    iterations: int = typer.Option(500, min=2, help="learning steps per live run"),
    seed: int = typer.Option(1, min=0, help="root seed (a run's seed derives from it, the scenario and the run)"),
    out: Path = typer.Option(None, help="results folder (default results/trust-seed<S>)"),
    address: str = typer.Option(None, help="an existing Ray cluster (auto, HOST:6379 or ray://HOST:10001); "
                                           "default: worker processes on this machine"),
    workers: int = typer.Option(None, min=1, help="local worker processes (default: the machine's cores)"),
    offline: bool = typer.Option(True, help="also the offline track over the studies' recordings"),
) -> None:
    """Trust models compared on the same episodes: live (the robot choosing whom to ask, on the core) and
    offline (the studies' recordings); writes summary.json, metrics.json, report.md and figures."""
    from rich.console import Console

    from trustlab.trust.compare import CompareOptions, run_compare

    opts = CompareOptions(scenarios=tuple(s.strip() for s in scenarios.split(",") if s.strip()),
                          models=tuple(m.strip() for m in models.split(",") if m.strip()), runs=runs,
                          iterations=iterations, seed=seed, out=out or Path("results") / f"trust-seed{seed}",
                          address=address, workers=workers, offline=offline)
    run_compare(opts, Console())


scene_app = typer.Typer(no_args_is_help=True, help="Scene folders (memory/, cells/, layout.json) for --scene.")
app.add_typer(scene_app, name="scene")


@scene_app.command("import-study")
def scene_import_study(
    path: Path = typer.Argument(..., help="a clone of the study's repository, or ../shared/icdl2021 (its Assets/)"),
    out: Path = typer.Option(None, help="the scene folder to write, new or empty (default results/study-scene)"),
) -> None:
    """The study's own scene from its images, as a scene folder for --scene (read from PATH, never shipped)."""
    from services.common.scene import SceneError
    from trustlab.study_scene import DEFAULT_OUT, import_study

    out = out or DEFAULT_OUT
    try:
        scene = import_study(path, out)
    except SceneError as exc:
        _fail(exc.message)
    typer.echo(f"scene: {out} ({scene.rows}x{scene.cols} cells, stored patterns {', '.join(scene.memory)}); "
               f"run it with --scene {out}")


@app.command("robot-sim")
def robot_sim(
    port: int = typer.Option(9559, help="NAOqi port to listen on"),
    screen: str = typer.Option(None, help="the screen service (default TRUSTLAB_SCREEN_URL or :8003)"),
    host: str = typer.Option(DEFAULT_HOST, help="address to listen on"),
    seed: int = typer.Option(0, help="seed of the camera model"),
) -> None:
    """A simulated Pepper served as NAOqi services over qi (ALTextToSpeech, ALVideoDevice)."""
    import logging
    import os

    from clients.pepper.robot_sim import run
    from services.common.serve import URL_ENV, default_url

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
    run(port=port, screen_url=screen or os.environ.get(URL_ENV["screen"], default_url("screen")), seed=seed,
        host=host)


if __name__ == "__main__":  # pragma: no cover
    app()
