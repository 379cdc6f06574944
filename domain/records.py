"""One recorded run of one instructor, and the results folder that holds them.

Layout of a results folder (written by ``trustlab experiment``, read by ``trustlab analyze``)::

    DIR/runs/<instructor>/run_<k>.json         one RunRecord each, k = 0, 1, ...
    DIR/runs/<instructor>/run_<k>.steps.jsonl  per-step records (not read here)
    DIR/scene.png                              the screen's grid image, optional

Written by the agent (a finished session's record) and by the experiment, read by the
analysis (trustlab.analysis). The errors are domain errors, so an API that hands a path
here answers them as JSON 4xx, and the CLI prints their message.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from domain.errors import Invalid, NotFound

FORMAT = "trustlab.run/1"
_RUN_FILE = re.compile(r"^run_(\d+)\.json$")


class AnalysisError(Invalid):
    """Recorded data that cannot be analysed; the message names the file and the problem."""


class DataNotFound(NotFound, AnalysisError):
    """A folder or file the analysis needs is absent."""


class RecordError(AnalysisError):
    """A run record (JSON or study pickle) is malformed."""


@dataclass
class RunRecord:
    """The end state and traces of one run: what every table and figure is computed from.

    ``cumulative[i]`` and ``td_errors[i]`` belong to step ``i + 1``; ``td_errors`` is the TD
    error before the update, ``td_errors_after`` the one after it, as the study recorded it
    (None in records written before runs kept it; the study's recordings hold only that
    one, so their ``td_errors`` hold it too); ``q[s, a]`` is the
    value of moving from state ``s`` to state ``a``; ``energy_total[s]`` is the recall
    energy spent on ``s`` over the run and ``visits[s]`` how often ``s`` was perceived;
    ``suggestions`` are the instructor's answers, one per interaction; ``cell_kinds``, when
    known, says what each cell shows (``stored``, ``light-noise``, ``heavy-noise``,
    ``occluded``, ...: :func:`services.common.scene.category`).
    """

    instructor: str
    run: int
    seed: int | None
    cumulative: np.ndarray
    td_errors: np.ndarray
    q: np.ndarray
    energy_total: np.ndarray
    visits: np.ndarray
    interactions: int
    suggestions: list[int]
    stored_cells: list[int]
    rows: int = 4
    cols: int = 5
    meta: dict[str, Any] = field(default_factory=dict)
    cell_kinds: list[str] | None = None
    td_errors_after: np.ndarray | None = None

    def __post_init__(self) -> None:
        where = f"run {self.run} of {self.instructor!r}"
        if not isinstance(self.instructor, str) or not self.instructor:
            raise RecordError(f"{where}: instructor must be a non-empty name")
        if int(self.run) < 0:
            raise RecordError(f"{where}: run must be >= 0")
        self.run = int(self.run)
        self.seed = None if self.seed is None else int(self.seed)
        self.rows, self.cols = int(self.rows), int(self.cols)
        n = self.rows * self.cols
        if self.rows < 1 or self.cols < 1:
            raise RecordError(f"{where}: rows and cols must be positive, got {self.rows}x{self.cols}")
        self.cumulative = _array(self.cumulative, np.float64, where, "cumulative", (None,))
        self.td_errors = _array(self.td_errors, np.float64, where, "td_errors", (None,))
        self.q = _array(self.q, np.float64, where, "q", (n, n))
        self.energy_total = _array(self.energy_total, np.float64, where, "energy_total", (n,))
        self.visits = _array(self.visits, np.int64, where, "visits", (n,))
        if self.cumulative.size == 0:
            raise RecordError(f"{where}: cumulative is empty (a run needs at least one step)")
        if self.td_errors.size != self.cumulative.size:
            raise RecordError(
                f"{where}: td_errors has {self.td_errors.size} steps but cumulative has {self.cumulative.size}"
            )
        if self.td_errors_after is not None:
            self.td_errors_after = _array(self.td_errors_after, np.float64, where, "td_errors_after", (None,))
            if self.td_errors_after.size != self.cumulative.size:
                raise RecordError(f"{where}: td_errors_after has {self.td_errors_after.size} steps but cumulative "
                                  f"has {self.cumulative.size}")
        if (self.visits < 0).any() or (self.energy_total < 0).any():
            raise RecordError(f"{where}: visits and energy_total must be >= 0")
        self.interactions = int(self.interactions)
        self.suggestions = [int(s) for s in self.suggestions]
        if self.interactions != len(self.suggestions):
            raise RecordError(
                f"{where}: interactions is {self.interactions} but there are {len(self.suggestions)} suggestions"
            )
        self.stored_cells = sorted({int(c) for c in self.stored_cells})
        for name, cells in (("suggestions", self.suggestions), ("stored_cells", self.stored_cells)):
            bad = [c for c in cells if not 0 <= c < n]
            if bad:
                raise RecordError(f"{where}: {name} holds cells outside 0..{n - 1}: {bad[:5]}")
        self.meta = dict(self.meta or {})
        if self.cell_kinds is not None:
            self.cell_kinds = list(self.cell_kinds)
            if len(self.cell_kinds) != n or not all(isinstance(k, str) and k for k in self.cell_kinds):
                raise RecordError(f"{where}: cell_kinds must name the kind of each of the {n} cells")

    @property
    def n_states(self) -> int:
        return self.rows * self.cols

    @property
    def final_reward(self) -> float:
        return float(self.cumulative[-1])

    def to_dict(self) -> dict[str, Any]:
        return {
            "format": FORMAT,
            "instructor": self.instructor,
            "run": self.run,
            "seed": self.seed,
            "rows": self.rows,
            "cols": self.cols,
            "interactions": self.interactions,
            "suggestions": self.suggestions,
            "stored_cells": self.stored_cells,
            "cumulative": self.cumulative.tolist(),
            "td_errors": self.td_errors.tolist(),
            "td_errors_after": None if self.td_errors_after is None else self.td_errors_after.tolist(),
            "q": self.q.tolist(),
            "energy_total": self.energy_total.tolist(),
            "visits": self.visits.tolist(),
            "meta": self.meta,
            "cell_kinds": self.cell_kinds,
        }

    @classmethod
    def from_dict(cls, data: Any, *, source: str = "record") -> RunRecord:
        if not isinstance(data, dict):
            raise RecordError(f"{source}: expected a JSON object, got {type(data).__name__}")
        if data.get("format", FORMAT) != FORMAT:
            raise RecordError(f"{source}: unknown format {data.get('format')!r} (expected {FORMAT!r})")
        required = (
            "instructor", "run", "cumulative", "td_errors", "q", "energy_total",
            "visits", "interactions", "suggestions", "stored_cells",
        )  # fmt: skip
        missing = [k for k in required if k not in data]
        if missing:
            raise RecordError(f"{source}: missing field(s) {', '.join(missing)}")
        try:
            return cls(
                instructor=data["instructor"],
                run=data["run"],
                seed=data.get("seed"),
                cumulative=data["cumulative"],
                td_errors=data["td_errors"],
                td_errors_after=data.get("td_errors_after"),
                q=data["q"],
                energy_total=data["energy_total"],
                visits=data["visits"],
                interactions=data["interactions"],
                suggestions=data["suggestions"],
                stored_cells=data["stored_cells"],
                rows=data.get("rows", 4),
                cols=data.get("cols", 5),
                meta=data.get("meta") or {},
                cell_kinds=data.get("cell_kinds"),
            )
        except RecordError as exc:
            raise RecordError(f"{source}: {exc.message}") from exc
        except (TypeError, ValueError) as exc:
            raise RecordError(f"{source}: {exc}") from exc

    def save(self, path: str | Path) -> Path:
        """Write the record as JSON (atomically: a reader never sees half a file)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(json.dumps(self.to_dict()), encoding="utf-8")
        tmp.replace(path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> RunRecord:
        path = Path(path)
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError as exc:
            raise DataNotFound(f"{path}: no such run record") from exc
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise RecordError(f"{path}: not a readable JSON run record ({exc})") from exc
        return cls.from_dict(data, source=str(path))


def run_path(results_dir: str | Path, instructor: str, run: int) -> Path:
    """Where run ``run`` (0-based) of ``instructor`` lives in a results folder."""
    return Path(results_dir) / "runs" / instructor / f"run_{int(run)}.json"


def is_results_dir(path: str | Path) -> bool:
    return (Path(path) / "runs").is_dir()


def load_results(results_dir: str | Path) -> dict[str, list[RunRecord]]:
    """Every run record of a results folder, per instructor, ordered by run."""
    runs_dir = Path(results_dir) / "runs"
    if not runs_dir.is_dir():
        raise DataNotFound(f"{results_dir}: no runs/ folder (expected runs/<instructor>/run_<k>.json)")
    out: dict[str, list[RunRecord]] = {}
    for folder in sorted(p for p in runs_dir.iterdir() if p.is_dir()):
        files = sorted(
            ((int(m.group(1)), f) for f in folder.iterdir() if (m := _RUN_FILE.match(f.name))),
        )
        records = []
        for k, f in files:
            rec = RunRecord.load(f)
            if rec.instructor != folder.name or rec.run != k:
                raise RecordError(
                    f"{f}: holds run {rec.run} of {rec.instructor!r}, but its path says run {k} of {folder.name!r}"
                )
            records.append(rec)
        if records:
            out[folder.name] = records
    if not out:
        raise DataNotFound(f"{runs_dir}: no run records (expected <instructor>/run_<k>.json)")
    return out


def _array(value: Any, dtype: type, where: str, name: str, shape: tuple[int | None, ...]) -> np.ndarray:
    try:
        raw = np.asarray(value, dtype=np.float64)
        arr = raw.astype(dtype)
    except (TypeError, ValueError) as exc:
        raise RecordError(f"{where}: {name} is not numeric ({exc})") from exc
    if dtype is np.int64 and not np.array_equal(arr, raw):
        raise RecordError(f"{where}: {name} must hold whole numbers")
    if arr.ndim != len(shape) or any(want is not None and got != want for got, want in zip(arr.shape, shape)):
        expected = " x ".join("n" if s is None else str(s) for s in shape)
        raise RecordError(f"{where}: {name} has shape {arr.shape}, expected ({expected})")
    if dtype is np.float64 and not np.isfinite(arr).all():
        raise RecordError(f"{where}: {name} holds NaN or infinite values")
    return arr
