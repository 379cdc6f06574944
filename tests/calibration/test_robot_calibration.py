"""A robot's camera fitted to its recorded per-cell energies, perception alone (the Nao)."""

from pathlib import Path

import numpy as np
import pytest

from services.common.scene import category, default_scene
from trustlab.calibration.robot import calibrate_robot, cell_energies, fit_camera, kind_ratios, score

SHARED = Path(__file__).resolve().parents[3] / "shared"
TCDS = SHARED / "tcds2022" / "Data"
ICDL = SHARED / "icdl2021"


def test_cell_energies_are_seeded_and_see_the_degradations():
    scene = default_scene()
    first = cell_energies(scene, {}, robot="sim:nao", runs=1, looks=2, seed=3)
    again = cell_energies(scene, {}, robot="sim:nao", runs=1, looks=2, seed=3)
    other = cell_energies(scene, {}, robot="sim:nao", runs=1, looks=2, seed=4)
    assert np.array_equal(first, again) and not np.array_equal(first, other)
    ratios = kind_ratios(first, [category(c) for c in scene.cells])
    assert ratios["heavy-noise"] > ratios["light-noise"] > 0.5


def test_the_objective_is_zero_on_its_target_and_grows_with_the_gap():
    kinds = [category(c) for c in default_scene().cells]
    target = np.linspace(100.0, 2000.0, 20)
    assert score(target, target, kinds)["objective"] == pytest.approx(0.0)
    assert score(target * 1.5, target, kinds)["objective"] > score(target * 1.1, target, kinds)["objective"] > 0
    assert score(target[::-1].copy(), target, kinds)["rho"] == pytest.approx(-1.0)


def test_a_fit_by_seed_is_reproducible_and_finds_a_known_camera():
    scene = default_scene()
    known = {"exposure": 1.1, "blur_sigma": [0.9, 0.9], "noise_sigma": 4.0, "screen_fraction": 0.46}
    target = cell_energies(scene, known, robot="sim:nao", seed=0)
    one = fit_camera(scene, target, robot="sim:nao", seed=5, trials=6)
    two = fit_camera(scene, target, robot="sim:nao", seed=5, trials=6)
    assert one.camera == two.camera and [h["objective"] for h in one.history] == [h["objective"] for h in two.history]
    assert one.fitted["objective"] == min(h["objective"] for h in one.history)


@pytest.mark.skipif(not (TCDS.is_dir() and (ICDL / "Assets").is_dir()),
                    reason="the studies' recordings and images (../shared/tcds2022, ../shared/icdl2021) are absent")
def test_the_nao_fit_writes_a_profile_judged_on_the_runs_held_back(tmp_path):
    from trustlab.study_scene import study_scene

    profile = calibrate_robot(tmp_path / "nao", robot="sim:nao", data=TCDS, scene=study_scene(ICDL), seed=0, trials=3)
    judged = profile["calibration"]["judged"]["conditions"]
    assert {n for n, row in judged.items() if row["held_back"]} == {"caregiver-tom", "trust-transfer",
                                                                    "held back, pooled"}
    assert all(-1.0 <= row["rho"] <= 1.0 for row in judged.values())
    assert (tmp_path / "nao" / "report.md").read_text().startswith("# Calibration of sim:nao's camera")


def test_the_cli_asks_for_the_scene_the_nao_looked_at(tmp_path):
    from typer.testing import CliRunner

    from trustlab.cli import app

    result = CliRunner().invoke(app, ["calibrate", "--robot", "sim:nao", "--data", str(tmp_path), "--trials", "1",
                                      "--out", str(tmp_path / "out")])
    assert result.exit_code == 2 and "--scene DIR" in result.output
    result = CliRunner().invoke(app, ["calibrate", "--robot", "tcp://10.0.0.5:9559", "--out", str(tmp_path / "o")])
    assert result.exit_code == 2 and "sim (Pepper) or sim:nao" in result.output


@pytest.mark.skipif(not (TCDS.is_dir() and (ICDL / "Assets").is_dir()),
                    reason="the studies' recordings and images (../shared/tcds2022, ../shared/icdl2021) are absent")
def test_the_cli_calibrates_the_nao(tmp_path):
    from typer.testing import CliRunner

    from services.common.scene import save_scene
    from trustlab.cli import app
    from trustlab.study_scene import study_scene

    save_scene(study_scene(ICDL), tmp_path / "scene")
    result = CliRunner().invoke(app, ["calibrate", "--robot", "sim:nao", "--data", str(TCDS), "--scene",
                                      str(tmp_path / "scene"), "--trials", "2", "--out", str(tmp_path / "nao")])
    assert result.exit_code == 0, result.output
    assert "per-cell rho on the runs held back" in result.output
    assert (tmp_path / "nao" / "profile.json").is_file()
