"""`trustlab scene import-study`: the study's own scene as a scene folder, read from its images.

Needs the study's images (``../shared/icdl2021/Assets``, or $TRUSTLAB_STUDY_DATA's); skips
with the reason where they are absent. The facts checked are its README's.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from clients.pepper.profiles import run_camera
from domain.step import StepDraws, perceive, run_seed, run_sync
from services.common.scene import Cell, Scene, category, load_scene, save_scene
from trustlab.cli import app
from trustlab.core import CoreSystem
from trustlab.envs.visual_recall import VisualRecallEnv
from trustlab.study_scene import DEFAULT_OUT, ORDER, study_scene

REPO = Path(__file__).resolve().parents[2]
STUDY = Path(os.environ.get("TRUSTLAB_STUDY_DATA", REPO / ".." / "shared" / "icdl2021")).resolve()

#: the README's facts
KINDS = {"stored": [0, 1, 9, 11, 13], "light-noise": [7, 8, 14, 17, 19], "heavy-noise": [2, 5, 10, 12, 18],
         "occluded": [3, 4, 6, 15, 16]}
PATTERNS = {"cart": [0, 4, 5, 17], "globe": [1, 6, 7, 12], "wifi": [2, 3, 8, 13], "web": [11, 14, 16, 18],
            "person": [9, 10, 15, 19]}
MEMORY = {"cart": 1, "globe": 2, "wifi": 3, "web": 4, "person": 5}


def _cli(*args: str):
    return CliRunner().invoke(app, list(args))


@pytest.fixture(scope="module")
def study() -> Path:
    if not (STUDY / "Assets").is_dir():
        pytest.skip(f"../shared/icdl2021 is absent: no study's images at {STUDY}/Assets "
                    "(set TRUSTLAB_STUDY_DATA to a clone of the study's repository)")
    return STUDY


@pytest.fixture(scope="module")
def imported(study, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("study") / "scene"
    result = _cli("scene", "import-study", str(study), "--out", str(out))
    assert result.exit_code == 0, result.output
    assert f"--scene {out}" in result.output
    return out


def _gray(file: Path) -> np.ndarray:
    return cv2.imread(str(file), cv2.IMREAD_GRAYSCALE)


def test_the_layout_is_the_studys(imported):
    layout = json.loads((imported / "layout.json").read_text())
    assert (layout["rows"], layout["cols"]) == (4, 5)
    cells = layout["cells"]
    assert [c["id"] for c in cells] == list(range(20))
    for kind, ids in KINDS.items():
        assert sorted(c["id"] for c in cells if category(Cell(c["id"], c["kind"], c["pattern"], c)) == kind) == ids
    assert {c["kind"] for c in cells} == {"stored", "noisy", "occluded"}
    assert all(("level" in c) == (c["kind"] == "noisy") for c in cells)
    for pattern, ids in PATTERNS.items():
        assert sorted(c["id"] for c in cells if c["pattern"] == pattern) == ids
    assert sorted(p.name for p in (imported / "memory").iterdir()) == [f"{n}.png" for n in sorted(MEMORY)]
    assert cells[2]["image"] == "monitor_patterns/12.png" and cells[12]["image"] == "monitor_patterns/11.png"


def test_the_cells_show_the_studys_images(imported, study):
    assets = study / "Assets"
    for cell, shown in ((2, 12), (12, 11), (0, 0), (19, 9)):
        img = _gray(imported / "cells" / f"{cell}.png")
        assert img.shape == (512, 512)
        assert np.array_equal(img, _gray(assets / "monitor_patterns" / f"{shown}.png"))
    for name, number in MEMORY.items():
        assert np.array_equal(_gray(imported / "memory" / f"{name}.png"), _gray(assets / "memory_patterns" / f"{number}.png"))
    # the clean copies are the stored patterns themselves; a degraded cell is not
    for cell in KINDS["stored"]:
        pattern = next(p for p, ids in PATTERNS.items() if cell in ids)
        assert np.array_equal(_gray(imported / "cells" / f"{cell}.png"), _gray(imported / "memory" / f"{pattern}.png"))
    assert not np.array_equal(_gray(imported / "cells" / "2.png"), _gray(imported / "memory" / "wifi.png"))


def test_the_folder_loads_and_the_monitor_shows_each_image_full_screen(imported, study):
    scene = load_scene(imported)
    assert scene.fingerprint == study_scene(study).fingerprint
    assert scene.stored_cells() == KINDS["stored"]
    assert scene.pattern_names == sorted(MEMORY)
    system = CoreSystem.of(imported)
    world = system.robot_world(None, camera=None)  # no camera: the robot gets the monitor's frame itself
    for cell in (2, 12):
        run_sync(world.screen.command(f"Open {cell}"))
        frame = run_sync(world.robot.capture())
        assert np.array_equal(frame, scene.images[cell])  # the displayed image alone, at its 512x512
    assert system.bank.memory.patterns.shape == (5, 1024)


def test_the_gymnasium_env_steps_on_it(imported):
    env = VisualRecallEnv(scene=imported, max_steps=3)
    obs, info = env.reset(seed=3)
    assert env.n_cells == 20 and env.kinds[2] == "noisy"
    energies = []
    for action in (2, 1, 12):
        obs, reward, terminated, truncated, info = env.step(action)
        assert obs == action and reward in (-1.0, 1.0)
        energies.append(info["energy"])
    assert truncated and all(e > 0 for e in energies)


def test_a_short_experiment_runs_on_it(imported, tmp_path):
    out = tmp_path / "run"
    result = _cli("experiment", "--transport", "core", "--scene", str(imported), "--runs", "1", "--iterations", "20",
                  "--workers", "1", "--seed", "4", "--out", str(out))
    assert result.exit_code == 0, result.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scene"]["stored_cells"] == KINDS["stored"]
    assert summary["trusted"] in ("reliable", "less-reliable", "random")
    against = summary["against_study"]
    assert against["study_shape"] is True
    assert set(against["simulated"]["kind_ratios"]) == {"light-noise", "occluded", "heavy-noise"}


def _assets_without(study: Path, tmp_path: Path, *missing: str) -> Path:
    """A copy of PATH's Assets/ (files linked, not copied) lacking the ``missing`` files or folders."""
    root = tmp_path / "clone"
    for folder in ("memory_patterns", "monitor_patterns"):
        if f"Assets/{folder}" in missing:
            continue
        (root / "Assets" / folder).mkdir(parents=True)
        for file in (study / "Assets" / folder).iterdir():
            if f"Assets/{folder}/{file.name}" not in missing:
                (root / "Assets" / folder / file.name).symlink_to(file)
    return root


def test_missing_assets_are_named(study, tmp_path):
    clone = _assets_without(study, tmp_path, "Assets/monitor_patterns/12.png", "Assets/memory_patterns/4.png")
    result = _cli("scene", "import-study", str(clone), "--out", str(tmp_path / "out"))
    assert result.exit_code == 1
    assert "missing Assets/memory_patterns/4.png, Assets/monitor_patterns/12.png" in result.output
    assert not (tmp_path / "out").exists()  # nothing written


def test_missing_folders_are_named(study, tmp_path):
    clone = _assets_without(study, tmp_path, "Assets/memory_patterns")
    result = _cli("scene", "import-study", str(clone), "--out", str(tmp_path / "out"))
    assert result.exit_code == 1 and "missing Assets/memory_patterns/" in result.output
    result = _cli("scene", "import-study", str(tmp_path / "out"), "--out", str(tmp_path / "o2"))
    assert result.exit_code == 1 and "no such folder" in result.output
    (tmp_path / "empty").mkdir()
    result = _cli("scene", "import-study", str(tmp_path / "empty"), "--out", str(tmp_path / "o2"))
    assert result.exit_code == 1 and f"{tmp_path / 'empty'}: missing Assets/" in result.output


def test_other_images_are_refused(study, tmp_path):
    clone = _assets_without(study, tmp_path, "Assets/memory_patterns/1.png")
    (clone / "Assets" / "memory_patterns" / "1.png").symlink_to(study / "Assets" / "memory_patterns" / "2.png")
    result = _cli("scene", "import-study", str(clone), "--out", str(tmp_path / "out"))
    assert result.exit_code == 1 and "cell 0 should show the stored cart" in result.output


def test_an_existing_folder_is_not_overwritten(imported, study):
    before = (imported / "layout.json").read_text()
    result = _cli("scene", "import-study", str(study), "--out", str(imported))
    assert result.exit_code == 1 and "refusing to overwrite" in result.output
    assert (imported / "layout.json").read_text() == before


def test_the_default_folder_is_under_results(study, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    result = _cli("scene", "import-study", str(study))
    assert result.exit_code == 0, result.output
    assert DEFAULT_OUT == Path("results/study-scene")
    assert load_scene(tmp_path / DEFAULT_OUT).stored_cells() == KINDS["stored"]


# --- the permuted-cells test -------------------------------------------------------------

#: runs (each with its room's lighting) and looks per run at each image
RUNS, LOOKS = 4, 12


def _permuted(scene: Scene, perm: list[int]) -> Scene:
    """The same images dealt to the cells in another order: new cell j shows old cell perm[j]'s
    image, with its kind, pattern and params."""
    cells = [Cell(j, scene.cells[i].kind, scene.cells[i].pattern, scene.cells[i].params) for j, i in enumerate(perm)]
    return Scene(scene.rows, scene.cols, cells, dict(scene.memory), [scene.images[i] for i in perm])


def _looks(system: CoreSystem, cell: int) -> np.ndarray:
    """Energies of RUNS x LOOKS looks at ``cell``: each run's camera in its room, each look with
    its step's draws (the same seeds whatever the cell)."""
    profile = system.bank.pipeline().profile
    energies = []
    for r in range(RUNS):
        seed = run_seed(7, 0, r)
        world = system.robot_world(None, camera=run_camera({}, "sim", profile, seed))
        for k in range(1, LOOKS + 1):
            energies.append(run_sync(perceive(world, cell, StepDraws(seed, k, system.view.n_cells))).energy)
    return np.array(energies, dtype=float)


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    """Means within 4 standard errors of their difference (plus one energy unit)."""
    return abs(a.mean() - b.mean()) <= 4 * np.sqrt(a.var(ddof=1) / a.size + b.var(ddof=1) / b.size) + 1.0


def test_each_image_keeps_its_energies_in_another_cell(study, tmp_path):
    scene = study_scene(study)
    perm = np.random.default_rng(21).permutation(scene.n_cells).tolist()
    assert sum(j == i for j, i in enumerate(perm)) <= 2  # (almost) every image moves
    save_scene(_permuted(scene, perm), tmp_path / "permuted")
    here, there = CoreSystem.of(scene), CoreSystem.of(tmp_path / "permuted")
    moved = {}
    original = {}
    for new, old in enumerate(perm):
        a, b = _looks(here, old), _looks(there, new)
        original[old] = a
        if not _same(a, b):
            moved[ORDER[old]] = (old, new, round(a.mean(), 1), round(b.mean(), 1))
    assert not moved, f"images whose energies moved with the cell (image: old cell, new cell, means): {moved}"
    # the looks vary and the comparison can tell images apart: it is not vacuous
    assert all(a.std() > 0 for a in original.values())
    pairs = [(i, j) for i in original for j in original if i < j]
    told_apart = sum(not _same(original[i], original[j]) for i, j in pairs)
    assert told_apart >= len(pairs) // 2, f"only {told_apart} of {len(pairs)} image pairs told apart"
