"""Small sweeps on a local Ray instance: the table, the plot, resuming, failures, exit codes."""

from __future__ import annotations

import csv
import io
import json
import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from rich.console import Console

from trustlab.sweep import load_sweep, main, run_sweep

SWEEP = """
search = "grid"
[fixed]
runs = 1
iterations = 20
[sweep]
epsilon = [0.1, 0.5]
seed = [1, 2]
"""
INSTRUCTORS = ("reliable", "less-reliable", "random")


def quiet() -> Console:
    return Console(quiet=True)


@pytest.fixture(scope="module")
def swept(tmp_path_factory, local_ray):
    """The 4-trial sweep run once (what the tests below inspect and resume)."""
    root = tmp_path_factory.mktemp("sweep")
    config = root / "small.toml"
    config.write_text(SWEEP)
    result = run_sweep(load_sweep(config), root / "out", console=quiet())
    return config, result


def read_csv(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def test_every_trial_lands_in_one_table(swept):
    config, result = swept
    assert result.ran == 4 and result.failed == {}
    rows = read_csv(result.out / "results.csv")
    assert [(float(r["epsilon"]), int(r["seed"])) for r in rows] == [(0.1, 1), (0.1, 2), (0.5, 1), (0.5, 2)]
    assert len({r["trial"] for r in rows}) == 4
    for r in rows:
        rewards = {name: float(r[f"reward_{name}"]) for name in INSTRUCTORS}
        best_other = max(v for k, v in rewards.items() if k != "reliable")
        assert float(r["margin"]) == rewards["reliable"] - best_other
        assert rewards[r["runner_up"]] == best_other and r["runner_up"] != "reliable"
        assert rewards[r["trusted"]] == max(rewards.values())
        assert all(int(r[f"interactions_{name}"]) >= 1 for name in INSTRUCTORS)  # 20 steps: some ask
        assert (r["runs"], r["iterations"], r["mu"]) == ("1", "20", "0.7")
    assert pq.read_table(result.out / "results.parquet").num_rows == 4


def test_the_plot_and_the_trials_records(swept):
    _, result = swept
    assert result.plot == result.out / "margin.png"
    assert result.plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    (experiment,) = (result.out / "tune").iterdir()
    assert experiment.name.startswith("small-")
    saved = [json.loads(line) for f in experiment.glob("*/result.json") for line in f.read_text().splitlines()]
    assert sorted(s["trial"] for s in saved) == sorted(r["trial"] for r in result.rows)
    assert saved[0]["summary"]["instructors"]["reliable"]["steps"] == [20]
    assert set(result.summaries) == {r["trial"] for r in result.rows}


def test_a_rerun_runs_nothing_and_gives_the_same_table(swept):
    config, result = swept
    state = result.out / "tune"
    before = {f: f.stat().st_mtime_ns for f in state.rglob("*")}
    again = run_sweep(load_sweep(config), result.out, console=quiet())
    assert again.ran == 0 and again.rows == result.rows and not again.interrupted
    assert {f: f.stat().st_mtime_ns for f in state.rglob("*")} == before  # read, not rerun


def without_times(rows):
    return [{k: v for k, v in r.items() if k != "elapsed_s"} for r in rows]


@pytest.mark.parametrize("stop", [signal.SIGINT, signal.SIGKILL], ids=["ctrl-c", "killed"])
def test_a_sweep_stopped_midway_resumes_to_the_same_table(swept, tmp_path, stop):
    """`trustlab sweep` in its own process, stopped once its first trial has finished (Ctrl-C, or
    the process and its Ray killed), then the same command again: the table is the
    uninterrupted sweep's (same seeds, same experiments). Ctrl-C keeps the finished trial; a
    kill keeps what Tune had saved (every 5 s), so it may run again."""
    config, result = swept
    out = tmp_path / "out"
    command = [sys.executable, "-c", "from trustlab.cli import app; app()", "sweep", str(config), "--out", str(out),
               "--cpus", "2", "--parallel", "1"]  # one trial at a time: it is stopped with trials still to run
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2]), "COLUMNS": "200"}
    driver = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
                              start_new_session=True)
    lines = []
    for line in driver.stdout:
        lines.append(line)
        if "trusts" in line:  # a trial's line: it finished
            break
    else:
        raise AssertionError("the sweep ended before a trial finished:\n" + "".join(lines))
    if stop == signal.SIGKILL:
        os.killpg(driver.pid, stop)  # the driver, Ray and its workers, with no time to save anything
    else:
        driver.send_signal(stop)
    rest, _ = driver.communicate(timeout=120)
    if stop == signal.SIGINT:
        assert driver.returncode == 130, "".join(lines) + rest
        assert "interrupted: the finished trials are kept" in rest
        assert len(read_csv(out / "results.csv")) < 4  # the table of the trials finished so far
    else:
        assert driver.returncode == -signal.SIGKILL and not (out / "results.csv").exists()
    again = run_sweep(load_sweep(config), out, console=quiet())
    assert not again.interrupted and again.failed == {}
    assert again.ran <= 3 if stop == signal.SIGINT else again.ran <= 4  # Ctrl-C kept the finished trial
    assert again.ran >= 1
    assert without_times(again.rows) == without_times(result.rows)
    assert without_times(read_csv(out / "results.csv")) == without_times(read_csv(result.out / "results.csv"))


CAMERA_SWEEP = """
reference = "mixed"
[fixed]
runs = 1
iterations = 20
instructors = ["reliable", "mixed", "random"]
reliability = 0.9
camera.noise_sigma = 12
perception = "clean"
[sweep]
camera.screen_fraction = [0.55, 0.15]
"""


def test_camera_and_reliability_reach_the_experiment(tmp_path, local_ray):
    """A camera that sees the monitor from farther away (fewer, noisier pixels per cell) costs the
    memory more energy under the clean perception, which finds the screen wherever it is (the
    study's fixed crop takes what the camera gives: docs/sweeps.md); reliability reaches mixed alone
    (reliable and random refuse parameters they do not take, which would fail the trial), and the
    trial still decides between three instructors."""
    config = tmp_path / "camera.toml"
    config.write_text(CAMERA_SWEEP)
    result = run_sweep(load_sweep(config), tmp_path / "out", console=quiet())
    assert result.failed == {} and result.ran == 2
    near, far = result.rows
    assert (near["camera.screen_fraction"], far["camera.screen_fraction"]) == (0.55, 0.15)
    assert near["camera.noise_sigma"] == far["camera.noise_sigma"] == 12.0 and near["reliability"] == 0.9
    for row in result.rows:
        assert row["reference"] == "mixed" and row["runner_up"] in ("reliable", "random")
        assert row["margin"] == row["reward_mixed"] - row[f"reward_{row['runner_up']}"]
        assert row["trusted"] in INSTRUCTORS + ("mixed",)
    summaries = [result.summaries[row["trial"]] for row in result.rows]
    for name in ("reliable", "mixed", "random"):
        # each state's mean energy in the one run; compared on the states both runs perceived
        near_e, far_e = (np.array(s["instructors"][name]["avg_energy"][0], dtype=float) for s in summaries)
        both = np.isfinite(near_e) & np.isfinite(far_e)
        assert both.sum() >= 3
        assert far_e[both].mean() > near_e[both].mean() + 50, name


def test_a_failed_trial_is_reported_and_retried_on_rerun(tmp_path, local_ray):
    broken = tmp_path / "broken-scene"
    broken.mkdir()  # a folder without layout.json: the services refuse it inside the worker
    config = tmp_path / "broken.toml"
    config.write_text('[fixed]\nruns = 1\niterations = 5\nscene = "broken-scene"\n')
    code = main(config, out=tmp_path / "out", console=quiet())
    assert code == 1
    shown = io.StringIO()
    result = run_sweep(load_sweep(config), tmp_path / "out", console=Console(file=shown, width=200))
    (error,) = result.failed.values()
    assert "layout.json" in error and "layout.json" in shown.getvalue()  # the rerun ran it again
    assert result.rows == [] and not result.interrupted
    assert not (tmp_path / "out" / "results.csv").exists()


RANDOM_SWEEP = """
search = "random"
trials = 3
sampler_seed = 5
[fixed]
runs = 1
iterations = 10
[sweep]
epsilon = {uniform = [0.05, 0.5]}
seed = {randint = [0, 1000]}
"""


def test_a_random_search_runs_the_points_the_file_names(tmp_path, local_ray):
    """Tune draws the points when it runs; they are the ones checked before Ray started."""
    config = tmp_path / "random.toml"
    config.write_text(RANDOM_SWEEP)
    sweep = load_sweep(config)
    result = run_sweep(sweep, tmp_path / "out", console=quiet())
    assert result.failed == {} and result.ran == 3
    assert [r["trial"] for r in result.rows] == [t.id for t in sweep.trials]
    assert [r["epsilon"] for r in result.rows] == [t.params["epsilon"] for t in sweep.trials]


OPTUNA_SWEEP = """
search = "optuna"
trials = 3
sampler_seed = 0
[fixed]
runs = 1
iterations = 10
instructors = "reliable,random"
[sweep]
epsilon = {uniform = [0.05, 0.5]}
gamma = [0.2, 0.8]
"""


def test_an_optuna_search_maximizes_the_margin_and_resumes(tmp_path, local_ray):
    config = tmp_path / "optuna.toml"
    config.write_text(OPTUNA_SWEEP)
    result = run_sweep(load_sweep(config), tmp_path / "out", console=quiet())
    assert result.failed == {} and result.ran == 3 and len(result.rows) == 3
    for row in result.rows:
        assert 0.05 <= row["epsilon"] <= 0.5 and row["gamma"] in (0.2, 0.8)
        assert row["margin"] == row["reward_reliable"] - row["reward_random"]
    assert len({r["epsilon"] for r in result.rows}) == 3  # optuna's seeded sampler drew three points
    again = run_sweep(load_sweep(config), tmp_path / "out", console=quiet())
    assert again.ran == 0 and again.rows == result.rows


@pytest.mark.parametrize(("text", "message"), [
    ("[sweep]\nalpha = [1, 2]\n", "unknown parameter 'alpha'"),
    ("[sweep]\ncamera.noise_sigma = [8, 99]\n", "camera.noise_sigma = 99: noise_sigma must be in"),
])
def test_a_bad_sweep_file_exits_2_before_ray(tmp_path, text, message):
    config = tmp_path / "bad.toml"
    config.write_text(text)
    out = io.StringIO()
    assert main(config, out=tmp_path / "out", console=Console(file=out, width=200)) == 2
    assert message in out.getvalue()
    assert not (tmp_path / "out").exists()


def test_an_address_where_no_cluster_listens_is_refused_at_once(tmp_path):
    config = tmp_path / "s.toml"
    config.write_text(SWEEP)
    with socket.socket() as s:  # a port that was free a moment ago: nothing listens there
        s.bind(("127.0.0.1", 0))
        address = f"127.0.0.1:{s.getsockname()[1]}"
    out = io.StringIO()
    assert main(config, address=address, out=tmp_path / "out", console=Console(file=out, width=200)) == 2
    assert f"no Ray cluster answers at {address}" in out.getvalue()


def test_perception_reaches_each_trials_memory_from_the_file_or_the_command_line(tmp_path, local_ray):
    config = tmp_path / "perception.toml"
    config.write_text('[fixed]\nruns = 1\niterations = 10\ninstructors = ["reliable", "random"]\n'
                      '[sweep]\nperception = ["clean", "study"]\n')
    result = run_sweep(load_sweep(config), tmp_path / "out", console=quiet())
    assert result.failed == {} and [row["perception"] for row in result.rows] == ["clean", "study"]
    ran = [result.summaries[row["trial"]]["perception"] for row in result.rows]
    assert [(p["profile"], p["order"], p["energy"]) for p in ran] == [("clean", 3, "flips"), ("study", 2, "study")]
    plain = tmp_path / "plain.toml"
    plain.write_text('[fixed]\nruns = 1\niterations = 10\ninstructors = ["reliable", "random"]\n')
    out = io.StringIO()
    assert main(plain, out=tmp_path / "flag", perception="study", console=Console(file=out, width=200)) == 0
    rows = read_csv(tmp_path / "flag" / "results.csv")
    assert [r["perception"] for r in rows] == ["study"]
    assert main(config, out=tmp_path / "both", perception="study", console=Console(file=out, width=200)) == 2
    assert "--perception study: the sweep file sets perception too" in out.getvalue()
