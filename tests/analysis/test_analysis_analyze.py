"""``analyze`` on a results folder as ``trustlab experiment`` writes it (synthetic runs)."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from matplotlib.image import imread, imsave

from domain.records import DataNotFound
from trustlab.analysis.folder import analyze

PNG = b"\x89PNG\r\n\x1a\n"


def test_analyze_results_folder_writes_summary_report_and_figures(analyzed):
    _, out, summary = analyzed
    assert summary["source"]["kind"] == "results" and "study_comparison" not in summary
    on_disk = json.loads((out / "summary.json").read_text())
    assert on_disk == json.loads(json.dumps(summary))
    assert set(on_disk["instructors"]) == {"reliable", "less-reliable", "random"}
    assert on_disk["trusted"] == "reliable"  # p_up 0.8 against 0.55 and 0.45
    for s in on_disk["instructors"].values():
        design = {"final_rewards", "min", "max", "std", "avg", "interactions", "correct", "wrong", "final_states"}
        assert design <= set(s)
        assert len(s["final_states"]) == 3

    report = (out / "report.md").read_text()
    for heading in ("## The free choice", "## Table I", "## Table II", "## Table III", "## Figures"):
        assert heading in report
    assert "Notes on the study's data" not in report
    assert "States never perceived (counted wrong): Random 3" in report
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", report)
    assert len(links) == 4 + 3 * 3  # Fig. 5, 6, the runs' rewards, the TD error before the update; per instructor 3
    for link in links:
        png = (out / link).read_bytes()
        assert png.startswith(PNG), link
        assert imread(out / link).shape[1] > 600, link  # rendered at a readable size


def test_the_scene_image_is_drawn_under_the_final_states(analyzed, tmp_path):
    results_dir, plain_out, _ = analyzed
    scene = np.zeros((80, 100, 3))
    scene[:, :, 1] = np.linspace(0, 1, 100)  # a green gradient nothing else in the figure has
    imsave(results_dir / "scene.png", scene)
    analyze(results_dir, tmp_path / "scene")
    (results_dir / "scene.png").unlink()
    plain = imread(plain_out / "figures" / "final_states_reliable.png")[..., :3]
    drawn = imread(tmp_path / "scene" / "figures" / "final_states_reliable.png")[..., :3]
    def greenish(img: np.ndarray) -> int:
        return np.count_nonzero((img[..., 1] > 0.3) & (img[..., 0] < 0.1) & (img[..., 2] < 0.1))

    assert greenish(plain) == 0 and greenish(drawn) > 10_000


def test_analyze_refuses_a_folder_that_is_neither(tmp_path):
    with pytest.raises(DataNotFound, match="neither a results folder"):
        analyze(tmp_path, tmp_path / "out")
    with pytest.raises(DataNotFound, match="no such folder"):
        analyze(tmp_path / "missing", tmp_path / "out")
