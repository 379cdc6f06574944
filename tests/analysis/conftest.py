"""Fixtures of the analysis tests: the study's recordings (when present) and synthetic runs."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from domain.records import RunRecord

REPO = Path(__file__).resolve().parents[2]


def _study_root() -> Path:
    return Path(os.environ.get("TRUSTLAB_STUDY_DATA", REPO / ".." / "shared" / "icdl2021")).resolve()


@pytest.fixture(scope="session")
def study_root() -> Path:
    """``../shared/icdl2021`` (or $TRUSTLAB_STUDY_DATA): the study's Data/ and Logs/."""
    root = _study_root()
    if not (root / "Data").is_dir():
        pytest.skip(f"the study's recordings are absent ({root}/Data); set TRUSTLAB_STUDY_DATA to their folder")
    return root


@pytest.fixture(scope="session")
def paper_text() -> str:
    """The study's text (``../shared/study/paper.txt`` or $TRUSTLAB_STUDY_PAPER)."""
    path = Path(os.environ.get("TRUSTLAB_STUDY_PAPER", REPO / ".." / "shared" / "study" / "paper.txt"))
    if not path.is_file():
        pytest.skip(f"the study's text is absent ({path}); set TRUSTLAB_STUDY_PAPER to paper.txt")
    return path.read_text(encoding="utf-8")


def synthetic_run(
    instructor: str, run: int, *, seed: int, p_up: float, steps: int = 60, ask: float = 0.3, unvisited: tuple = ()
) -> RunRecord:
    """A plausible run: ±1 rewards (+1 with probability p_up), a random Q and energies."""
    rng = np.random.default_rng(seed)
    rewards = np.where(rng.random(steps) < p_up, 1, -1)
    visits = rng.integers(1, 30, size=20)
    visits[list(unvisited)] = 0
    energy = visits * rng.uniform(50, 900, size=20)
    suggestions = rng.integers(0, 20, size=int(ask * steps)).tolist()
    return RunRecord(
        instructor=instructor,
        run=run,
        seed=seed,
        cumulative=np.cumsum(rewards),
        td_errors=(td := rng.normal(0, 0.5, size=steps)),
        td_errors_after=0.3 * td,
        q=rng.uniform(-0.5, 1.0, size=(20, 20)),
        energy_total=energy,
        visits=visits,
        interactions=len(suggestions),
        suggestions=suggestions,
        stored_cells=[0, 1, 9, 11, 13],
        meta={"note": "synthetic"},
    )


@pytest.fixture
def make_run():
    """The synthetic_run factory."""
    return synthetic_run


def write_results(out: Path) -> Path:
    """A results folder as ``trustlab experiment`` writes it: 3 instructors x 3 runs."""
    for i, (name, p_up) in enumerate((("reliable", 0.8), ("less-reliable", 0.55), ("random", 0.45))):
        for k in range(3):
            rec = synthetic_run(name, k, seed=100 * i + k, p_up=p_up, unvisited=(19,) if name == "random" else ())
            rec.save(out / "runs" / name / f"run_{k}.json")
            (out / "runs" / name / f"run_{k}.steps.jsonl").write_text('{"step": 1}\n')
    return out


@pytest.fixture
def results_dir(tmp_path: Path) -> Path:
    return write_results(tmp_path / "results")


@pytest.fixture(scope="module")
def analyzed(tmp_path_factory) -> tuple[Path, Path, dict]:
    """(results folder, output folder, summary) of one analysis of a synthetic results folder."""
    from trustlab.analysis.folder import analyze

    base = tmp_path_factory.mktemp("analyzed")
    results = write_results(base / "results")
    return results, base / "out", analyze(results, base / "out", seed=1)
