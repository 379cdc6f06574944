"""`trustlab trust compare`: its measures by hand, the scenarios, the offline track, the results
folder in DESIGN's shape, locally and on a Ray cluster started with `ray start --head`."""

from __future__ import annotations

import json
import os
import secrets
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from domain.errors import Invalid
from domain.records import RunRecord
from trustlab.trust.compare import CompareOptions, run_compare
from trustlab.trust.metrics import calibration, false_switches, identified_at, true_rates
from trustlab.trust.offline import DATASETS, SHARED, load_dataset, outcomes
from trustlab.trust.report import LIVE_KEYS, OFFLINE_KEYS
from trustlab.trust.scenarios import DEFAULT_SCENARIOS, ScenarioError, load_scenario, resolve

ROOT = Path(__file__).resolve().parents[2]


def test_identification_regret_and_switches_by_hand():
    steps = [2, 5, 9, 11, 14, 20, 21]
    choices = [1, 0, 0, 0, 1, 0, 0]
    always = lambda s: 0  # noqa: E731
    assert identified_at(steps, choices, always, window=3) == 5  # 5, 9, 11 are all the best
    assert identified_at(steps, choices, always, window=4) is None
    assert identified_at(steps, choices, always, window=2, start=12) == 20
    swapped = lambda s: 0 if s < 14 else 1  # noqa: E731  (the best changes at step 14)
    assert identified_at(steps, choices, swapped, window=1, start=14) == 14
    assert false_switches(steps, choices, always, 5) == 1  # 11 -> 14 left the best, which had not changed
    assert false_switches(steps, choices, swapped, 5) == 1  # 11 -> 14 follows the switch; 14 -> 20 leaves it
    assert false_switches(steps, choices, always, None) == 0


def test_calibration_by_hand():
    c = calibration(np.array([0.15, 0.15, 0.85, 0.85, 0.85]), np.array([0, 1, 1, 1, 0]))
    assert c["brier"] == pytest.approx((0.15**2 + 0.85**2 + 2 * 0.15**2 + 0.85**2) / 5)
    assert c["log_loss"] == pytest.approx(-(np.log(0.85) + np.log(0.15) + 2 * np.log(0.85) + np.log(0.15)) / 5)
    # two bins: 0.15 forecast, 0.5 observed (2 of 5); 0.85 forecast, 2/3 observed (3 of 5)
    assert c["ece"] == pytest.approx(0.4 * 0.35 + 0.6 * abs(0.85 - 2 / 3))
    assert [(b["count"], b["observed"]) for b in c["bins"]] == [(2, 0.5), (3, pytest.approx(2 / 3))]


def test_true_rates_pool_the_advice_of_every_run_per_phase():
    trace = {"asked": np.array([0, -1, 1, 0, -1]), "rewards": np.array([-1, 1, -1, -1, 1])}
    # step 1 asked 0 -> step 2 +1; step 3 asked 1 -> step 4 -1; step 4 asked 0 -> step 5 +1
    rates = true_rates([trace], 2, [(0, 4), (4, 6)])
    assert rates[0].tolist() == [1.0, 0.0] and rates[1][0] == 1.0 and np.isnan(rates[1][1])


def test_the_scenarios_are_named_files_and_refuse_what_they_cannot_run(tmp_path):
    assert DEFAULT_SCENARIOS == ("study", "swap", "adversarial", "drift")
    swap = load_scenario("swap")
    assert swap.labels == ["reliable", "less-reliable", "random"] and swap.schedule(500) == [(0, 0), (250, 1)]
    assert swap.entries(500)[0]["params"] == {"reliability": 1.0, "reliability_after": 0.0, "after": 250}
    assert load_scenario("drift").entries(300)[0]["params"]["over"] == 300
    assert "adversarial" in [e["name"] for e in load_scenario("adversarial").instructors]
    assert resolve("50%", 41) == 20 and resolve(7, 41) == 7
    with pytest.raises(ScenarioError, match="unknown scenario 'calm'"):
        load_scenario("calm")
    bad = tmp_path / "bad.toml"
    for text, says in [('best = "a"\n[[instructors]]\nname = "reliable"\n[[instructors]]\nname = "oracle"\n',
                        "unknown instructor 'oracle'"),
                       ('best = "x"\n[[instructors]]\nname = "reliable"\n[[instructors]]\nname = "random"\n',
                        "best instructor 'x' is none of reliable, random"),
                       ('best = "random"\n[[instructors]]\nname = "mixed"\nparams = {reliability = 3}\n'
                        '[[instructors]]\nname = "random"\n', r"reliability must be within \[0, 1\]"),
                       ('best = "random"\n[[instructors]]\nname = "random"\n', "two instructors or more")]:
        bad.write_text(text)
        with pytest.raises(Invalid, match=says):
            load_scenario(bad)


def test_a_recorded_runs_outcomes_are_the_rewards_after_each_negative_one():
    record = RunRecord(instructor="reliable", run=0, seed=None, cumulative=np.array([1, 0, -1, 0, 1, 0]),
                       td_errors=np.zeros(6), q=np.zeros((20, 20)), energy_total=np.zeros(20), visits=np.ones(20),
                       interactions=3, suggestions=[1, 2, 3], stored_cells=[0, 1, 9, 11, 13], rows=4, cols=5)
    # rewards +1 -1 -1 +1 +1 -1: asked after steps 2, 3 (and 6, the last: no outcome)
    assert outcomes(record).tolist() == [False, True]


@pytest.mark.parametrize("dataset", list(DATASETS))
def test_the_studies_recordings_give_each_interactions_outcome(dataset):
    data = load_dataset(dataset)
    if data is None:
        pytest.skip(f"{SHARED / DATASETS[dataset]} is absent (the study's recordings)")
    assert list(data) == ["reliable", "less-reliable", "random"]
    assert len(data["reliable"]) == (5 if dataset == "icdl2021" else 10)
    rates = {k: np.mean(np.concatenate(v)) for k, v in data.items()}
    assert rates["reliable"] > rates["less-reliable"] + 0.1 and rates["reliable"] > rates["random"] + 0.1
    assert all(180 < len(o) < 240 for runs in data.values() for o in runs)


def small(out: Path, **kw) -> CompareOptions:
    return CompareOptions(**{"scenarios": ("study", "swap"), "models": ("cumulative:rounds=2", "thompson"),
                             "runs": 2, "iterations": 40, "seed": 3, "out": out, "workers": 1} | kw)


def check_shape(summary: dict, scenarios, models, datasets) -> None:
    assert set(summary) == {"live", "offline"}
    assert list(summary["live"]) == list(scenarios)
    for per_model in summary["live"].values():
        assert list(per_model) == list(models)
        assert all(set(m) == set(LIVE_KEYS) for m in per_model.values())
    assert list(summary["offline"]) == list(datasets)
    for per_model in summary["offline"].values():
        assert list(per_model) == list(models) and all(set(m) == set(OFFLINE_KEYS) for m in per_model.values())


def present_datasets(shared: Path = SHARED) -> list[str]:
    return [d for d in DATASETS if (shared / DATASETS[d]).is_dir()]


def test_the_compare_writes_the_design_shape_report_and_figures_and_repeats(tmp_path):
    first = run_compare(small(tmp_path / "a"))
    check_shape(first, ("study", "swap"), ("cumulative:rounds=2", "thompson"), present_datasets())
    assert json.loads((tmp_path / "a" / "summary.json").read_text()) == first
    report = (tmp_path / "a" / "report.md").read_text()
    assert "## Live: swap" in report and "switch noticed after" in report and "## Offline" in report
    for figure in ("trust-study", "trust-swap", "regret", "calibration"):
        assert (tmp_path / "a" / "figures" / f"{figure}.png").read_bytes()[:4] == b"\x89PNG"
    details = json.loads((tmp_path / "a" / "metrics.json").read_text())
    swap = details["live"]["swap"]
    assert swap["phases"] == [[0, 20], [20, 41]] and "detection_delay" in swap["models"]["thompson"]
    for m in details["live"]["study"]["models"].values():
        assert 0 <= m["identified_share"]["low"] <= m["identified_share"]["mean"] <= m["identified_share"]["high"] <= 1
    again = run_compare(small(tmp_path / "b", workers=2))  # paired seeds: the same in two processes
    assert again == first


def test_the_offline_track_is_skipped_with_a_reason_where_the_recordings_are_absent(tmp_path):
    summary = run_compare(small(tmp_path / "a", scenarios=("study",), shared=tmp_path / "nowhere"))
    assert summary["offline"] == {}
    skipped = json.loads((tmp_path / "a" / "metrics.json").read_text())["offline_skipped"]
    assert set(skipped) == set(DATASETS) and all("is absent" in why for why in skipped.values())
    assert "skipped" in (tmp_path / "a" / "report.md").read_text()


def test_bad_options_are_refused_naming_the_problem(tmp_path):
    for kw, says in [({"models": ("trust-me",)}, "unknown trust model 'trust-me'"),
                     ({"models": ("beta:forgetting=2",)}, r"forgetting must be in \(0, 1\], got 2"),
                     ({"scenarios": ("study", "study")}, "names a scenario twice")]:
        with pytest.raises(Invalid, match=says):
            run_compare(small(tmp_path, **kw))


@pytest.fixture
def ray_head(tmp_path, monkeypatch):
    """A Ray cluster of this machine, started as a user would: `ray start --head` (in the foreground,
    its own process group, ended by the test)."""
    ray = shutil.which("ray", path=str(Path(sys.executable).parent))
    if ray is None:
        pytest.skip("Ray is not installed (pip install -e '.[sweep]')")
    import tempfile

    from servers import free_port

    port = free_port()
    temp = tempfile.mkdtemp(prefix="ray-", dir="/tmp")  # short: Ray's socket paths must fit AF_UNIX's 107 bytes
    # Ray 2.61 on authenticates every cluster by a token that the head and its clients share
    token = secrets.token_hex(32)
    monkeypatch.setenv("RAY_AUTH_TOKEN", token)  # (this test's process is the cluster's client)
    env = os.environ | {"RAY_USAGE_STATS_ENABLED": "0"}
    head = subprocess.Popen([ray, "start", "--head", "--block", f"--port={port}", "--num-cpus=2",
                             "--node-ip-address=127.0.0.1", "--include-dashboard=false",
                             f"--temp-dir={temp}"],
                            env=env, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    import socket

    deadline = time.monotonic() + 180  # a loaded machine takes its time
    while time.monotonic() < deadline:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            break
        except OSError:
            time.sleep(0.5)
    else:
        os.killpg(head.pid, signal.SIGKILL)
        raise AssertionError("the Ray head did not start")
    try:
        yield f"127.0.0.1:{port}"
    finally:  # the head and every process it started (they keep its process group)
        for sig, grace in ((signal.SIGTERM, 5), (signal.SIGKILL, None)):
            try:
                os.killpg(head.pid, sig)
            except ProcessLookupError:  # all gone already
                break
            try:
                head.wait(timeout=grace)
            except subprocess.TimeoutExpired:
                pass
        shutil.rmtree(temp, ignore_errors=True)


def test_the_compare_runs_on_a_ray_cluster_and_gives_the_local_results(tmp_path, ray_head):
    opts = small(tmp_path / "ray", scenarios=("swap",), offline=False)
    opts.address = ray_head
    on_ray = run_compare(opts)
    local = run_compare(small(tmp_path / "local", scenarios=("swap",), offline=False))
    assert on_ray == local
    assert json.loads((tmp_path / "ray" / "metrics.json").read_text())["options"]["address"] == ray_head


def test_a_client_without_the_clusters_token_is_refused_naming_it(tmp_path, ray_head):
    """The command in a fresh process, as a user runs it on a machine that has not the token (Ray keeps
    the token it loaded for the rest of a process, so this test's own would not do)."""
    env = {k: v for k, v in os.environ.items() if k != "RAY_AUTH_TOKEN"} | {"HOME": str(tmp_path)}
    cli = Path(sys.executable).parent / "trustlab"
    done = subprocess.run([str(cli), "trust", "compare", "--address", ray_head, "--scenarios", "swap",
                           "--models", "cumulative", "--runs", "1", "--iterations", "20", "--no-offline",
                           "--out", str(tmp_path / "out")],
                          env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode != 0
    said = " ".join((done.stdout + done.stderr).split())
    assert f"cannot join the Ray cluster at {ray_head}" in said and "token" in said
