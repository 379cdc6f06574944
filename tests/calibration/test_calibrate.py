"""The calibration: its statistics on the recordings, its profile file, the command end to end."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from trustlab.analysis.against_study import find_study_data
from trustlab.calibration.fit import SPACE, fit_statistics, objective, profile_of, residuals, targets
from trustlab.calibration.profile import Profile, ProfileError

DATA = find_study_data()
needs_data = pytest.mark.skipif(DATA is None, reason="the study's recordings (../shared/icdl2021) are not here")


@needs_data
def test_targets_are_the_recordings_statistics_and_table_i():
    from trustlab.analysis.study import load_study

    target = targets(load_study(DATA))
    assert {k: round(v, 2) for k, v in target["kind_ratios"].items()} == {
        "light-noise": 1.06, "occluded": 1.28, "heavy-noise": 2.25}
    assert {k: round(v, 2) for k, v in target["negative_share"].items()} == {
        "random": 0.43, "less-reliable": 0.41, "reliable": 0.39}
    assert target["final_reward"] == {"random": 72.8, "less-reliable": 88.4, "reliable": 105.2}
    assert target["interactions"] == {"random": 1063, "less-reliable": 1024, "reliable": 982}
    assert 0.1 < target["cell_spread"] < 0.25
    # the recordings' own statistics score (almost) nothing against themselves: Table I's
    # averages are the recordings' final rewards, its interactions their negative rewards
    recorded = fit_statistics(load_study(DATA))
    assert objective(recorded, target) < 1e-3
    assert max(abs(g) for g in residuals(recorded, target).values()) < 0.01


def test_a_point_of_the_space_is_a_camera_and_a_memory_setting():
    point = {p.name: (p.low + p.high) / 2 for p in SPACE}
    parts = profile_of(point)
    profile = Profile(parts["camera"], parts["memory"])  # validates the camera's fields
    assert profile.memory == {"perception": "study", "energy_window": round((500 + 6000) / 2)}
    assert profile.memory_env()["TRUSTLAB_MEMORY_PERCEPTION"] == "study"
    assert parts["camera"]["max_yaw_deg"] == point["pose_deg"] and parts["camera"]["gain"][0] < parts["camera"]["gain"][1]


def test_a_bad_profile_file_is_refused_with_its_problem(tmp_path):
    path = tmp_path / "p.json"
    path.write_text(json.dumps({"camera": {"noise_sigma": 4, "fisheye": True}}))
    with pytest.raises(ProfileError, match="fisheye"):
        Profile.load(path)
    path.write_text(json.dumps({"camera": {}, "memory": {"order": 3}}))
    with pytest.raises(ProfileError, match="order"):
        Profile.load(path)
    path.write_text("{not json")
    with pytest.raises(ProfileError, match="cannot read"):
        Profile.load(path)
    path.write_text(json.dumps({"noise_sigma": 6}))  # a plain object of camera fields
    assert Profile.load(path).camera == {"noise_sigma": 6}
    r = subprocess.run([sys.executable, "-m", "trustlab", "experiment", "--transport", "core", "--camera",
                        str(tmp_path / "p.json"), "--runs", "1", "--iterations", "5", "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    path.write_text(json.dumps({"camera": {"fisheye": 1}}))
    r = subprocess.run([sys.executable, "-m", "trustlab", "experiment", "--transport", "core", "--camera",
                        str(path)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "fisheye" in r.stderr


@needs_data
def test_calibrate_writes_its_profile_and_report_and_reproduces_them_by_seed(tmp_path):
    def calibrate(out: Path) -> dict:
        r = subprocess.run([sys.executable, "-m", "trustlab", "calibrate", "--data", str(DATA), "--out", str(out),
                            "--trials", "3", "--runs", "1", "--iterations", "30", "--seed", "4"],
                           capture_output=True, text=True, timeout=600)
        assert r.returncode == 0, r.stdout + r.stderr
        return json.loads((out / "profile.json").read_text())

    first, second = calibrate(tmp_path / "a"), calibrate(tmp_path / "b")
    assert first == second  # one seed, one search, one profile
    assert first["calibration"]["trials"] == 3 and len((tmp_path / "a" / "trials.jsonl").read_text().splitlines()) == 3
    report = (tmp_path / "a" / "report.md").read_text()
    assert "| share of negative rewards, reliable |" in report and "Study's robot" in report
    for name in ("kind_energies", "reward_traces", "search"):
        assert (tmp_path / "a" / "figures" / f"{name}.png").stat().st_size > 5000
    # the profile loads as an experiment's camera
    r = subprocess.run([sys.executable, "-m", "trustlab", "experiment", "--transport", "core", "--camera",
                        str(tmp_path / "a" / "profile.json"), "--runs", "1", "--iterations", "10", "--instructors",
                        "reliable", "--out", str(tmp_path / "run")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    run = json.loads((tmp_path / "run" / "runs" / "reliable" / "run_0.json").read_text())
    assert run["cell_kinds"][0] == "stored"


def test_the_defaults_are_the_shipped_calibration():
    """The shipped profile file, CameraModel's defaults and the study perception's U agree."""
    import dataclasses

    from clients.pepper.camera import CameraModel
    from domain.perception import DEFAULT_PERCEPTION, PERCEPTIONS
    from trustlab.calibration.profile import SHIPPED

    shipped = Profile.load(SHIPPED)
    defaults = CameraModel()
    for name, value in shipped.camera.items():
        have = getattr(defaults, name)
        assert (list(have) if isinstance(have, tuple) else have) == value, name
    assert shipped.memory == {"perception": "study", "energy_window": PERCEPTIONS["study"].pipeline.energy_window}
    assert DEFAULT_PERCEPTION == "study"
    cal = shipped.calibration
    assert (cal["seed"], cal["runs"], cal["iterations"]) == (0, 5, 500) and cal["trials"] >= 100
    assert set(dataclasses.asdict(defaults)) >= set(shipped.camera)
