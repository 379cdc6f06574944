"""The calibration: its statistics on the recordings, its profile file, the command end to end."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from trustlab.analysis.against_study import find_study_data
from trustlab.calibration.fit import (
    SPACE,
    cross_validate,
    fit_statistics,
    folds,
    objective,
    profile_of,
    residuals,
    targets,
)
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
    assert "per_cell_energy" not in target  # the built-in scene's cells are not the study's
    # on the study's scene the per-cell terms join in: the recordings still score nothing, and
    # a simulation off by a factor on every cell pays the squared log of it, its ranks nothing
    cells = targets(load_study(DATA), per_cell=True)
    assert cells["cell_kinds"][:3] == ["stored", "stored", "heavy-noise"] and len(cells["per_cell_energy"]) == 20
    assert objective(recorded, cells) < 1e-3
    doubled = {**recorded, "per_cell_energy": [2 * v for v in recorded["per_cell_energy"]]}
    assert objective(doubled, cells) == pytest.approx(2.0 * math.log(2) ** 2, abs=1e-3)


def test_the_folds_hold_out_every_cell_once_and_each_kind_in_every_fold():
    from trustlab.analysis.study import STUDY_CELL_KINDS

    held = folds(STUDY_CELL_KINDS)
    assert len(held) == 4 and all(len(f) == 5 for f in held)
    assert sorted(c for f in held for c in f) == list(range(20))
    for f in held:
        assert {STUDY_CELL_KINDS[c] for c in f} == {"stored", "light-noise", "heavy-noise", "occluded"}


@needs_data
def test_cross_validation_chooses_each_folds_trial_on_the_other_cells_alone():
    """A trial right on the held-out cells but wrong elsewhere is not chosen for that fold."""
    from trustlab.analysis.study import load_study

    target = targets(load_study(DATA), per_cell=True)
    recorded = fit_statistics(load_study(DATA))
    held = folds(target["cell_kinds"])[0]
    right = list(recorded["per_cell_energy"])
    skewed = [v * (1.0 if c in held else (3.0 if c % 2 else 0.3)) for c, v in enumerate(right)]
    reversed_held = list(right)
    for c, d in zip(held, reversed(held)):  # the held-out cells' ranks reversed, the others right
        reversed_held[c] = right[d]
    history = [{"trial": 0, "params": {}, "value": 0.0, "statistics": {**recorded, "per_cell_energy": skewed}},
               {"trial": 1, "params": {}, "value": 0.0, "statistics": {**recorded, "per_cell_energy": reversed_held}}]
    cv = cross_validate(history, target)
    assert cv["folds"][0]["trial"] == 1 and cv["folds"][0]["rho"] < 0  # chosen on the 15, wrong on the 5
    assert [row["cell"] for row in cv["cells"]] == list(range(20)) and -1 <= cv["pooled_rho"] <= 1


def test_a_point_of_the_space_is_a_physical_camera_and_a_memory_setting():
    assert [p.name for p in SPACE] == ["exposure", "noise_sigma", "blur_sigma", "run_shift_px", "energy_window"]
    point = {p.name: (p.low + p.high) / 2 for p in SPACE}
    parts = profile_of(point)
    profile = Profile(parts["camera"], parts["memory"])  # validates the camera's fields
    assert profile.memory == {"perception": "study", "energy_window": round((2000 + 12000) / 2)}
    assert profile.memory_env()["TRUSTLAB_MEMORY_PERCEPTION"] == "study"
    assert parts["camera"] == {"exposure": 1.5, "noise_sigma": 8.0, "blur_sigma": [0.9, 0.9], "run_shift_px": 1.5}
    # the screen's geometry is the study's crop's, never searched
    assert not {"screen_fraction", "screen_center", "pixel_aspect"} & set(parts["camera"])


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


def _calibrate(out: Path, *extra: str) -> dict:
    r = subprocess.run([sys.executable, "-m", "trustlab", "calibrate", "--data", str(DATA), "--out", str(out),
                        "--trials", "3", "--runs", "1", "--iterations", "30", "--seed", "4", *extra],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    return json.loads((out / "profile.json").read_text())


@needs_data
def test_calibrate_writes_its_profile_and_report_and_reproduces_them_by_seed(tmp_path):
    first, second = _calibrate(tmp_path / "a"), _calibrate(tmp_path / "b")
    assert first == second  # one seed, one search, one profile
    cal = first["calibration"]
    assert cal["trials"] == 3 and len((tmp_path / "a" / "trials.jsonl").read_text().splitlines()) == 3
    assert cal["scene"] == "built-in" and not cal["per_cell"] and cal["cross_validation"] is None
    report = (tmp_path / "a" / "report.md").read_text()
    assert "| share of negative rewards, reliable |" in report and "Study's robot" in report
    assert "### (c) The full protocol, Table I beside the paper's" in report and "| reliable |" in report
    for name in ("kind_energies", "reward_traces", "search"):
        assert (tmp_path / "a" / "figures" / f"{name}.png").stat().st_size > 5000
    # the profile loads as an experiment's camera
    r = subprocess.run([sys.executable, "-m", "trustlab", "experiment", "--transport", "core", "--camera",
                        str(tmp_path / "a" / "profile.json"), "--runs", "1", "--iterations", "10", "--instructors",
                        "reliable", "--out", str(tmp_path / "run")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    run = json.loads((tmp_path / "run" / "runs" / "reliable" / "run_0.json").read_text())
    assert run["cell_kinds"][0] == "stored"


@needs_data
def test_calibrate_on_the_studys_scene_fits_each_cell_and_cross_validates_reproducibly(tmp_path):
    from trustlab.study_scene import import_study

    try:
        import_study(DATA.parent, tmp_path / "scene")
    except Exception as exc:  # the recordings without the study's images
        pytest.skip(f"the study's images are not beside its recordings: {exc}")
    first = _calibrate(tmp_path / "a", "--scene", str(tmp_path / "scene"))
    second = _calibrate(tmp_path / "b", "--scene", str(tmp_path / "scene"))
    assert first == second
    cal = first["calibration"]
    assert cal["per_cell"] and len(cal["targets"]["per_cell_energy"]) == 20
    cv = cal["cross_validation"]
    assert len(cv["folds"]) == 4 and sorted(c["cell"] for c in cv["cells"]) == list(range(20))
    assert cv["pooled_rho"] is not None
    scenes = cal["protocol"]["scenes"]
    assert set(scenes) == {str((tmp_path / "scene").resolve()), "built-in"}
    assert scenes[str((tmp_path / "scene").resolve())]["study_scene"] and scenes["built-in"]["rho"] is None
    report = (tmp_path / "a" / "report.md").read_text()
    assert "Pooled rho over the twenty held-out predictions" in report and "reuse the search's trials" in report
    later = cal["later_sessions"]
    if later["available"]:
        assert later["runs"]["reliable"] == [5, 6, 7, 8, 9] and later["rho"] is not None
        assert "### (b) Pepper's later sessions" in report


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
    assert (cal["seed"], cal["runs"], cal["iterations"]) == (0, 5, 500) and cal["trials"] >= 50
    assert set(dataclasses.asdict(defaults)) >= set(shipped.camera)
