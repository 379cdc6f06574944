"""The original study's recordings (ICDL 2021): safe pickle loading and the policy logs.

``Data/<instructor folder>/<name>_<run>.pkl`` are Python 2 pickles of lists and numpy
arrays. A pickle can name any importable callable and run it, so they are read with
:class:`SafeUnpickler`, which admits only the globals numpy's array reconstruction needs.
"""

from __future__ import annotations

import pickle
import re
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from domain.records import AnalysisError, DataNotFound, RecordError, RunRecord

try:  # numpy >= 2 keeps the implementation in numpy._core (numpy.core is a deprecated alias)
    from numpy._core import multiarray as _multiarray
    from numpy._core import numeric as _numeric
except ImportError:  # pragma: no cover - numpy 1.x
    from numpy.core import multiarray as _multiarray  # type: ignore[no-redef]
    from numpy.core import numeric as _numeric  # type: ignore[no-redef]



class UnsafePickleError(AnalysisError):
    """A pickle asked for a global outside the allow-list (it could run code)."""


STUDY_ROWS, STUDY_COLS = 4, 5
STUDY_STORED_CELLS = [0, 1, 9, 11, 13]
#: What each cell of the study's scene shows. The study's scene code lays its twenty
#: monitor images out through a fixed permutation, and the images come in four blocks of
#: five, one icon each; the clean copies' block lands on the stored cells above. Which of
#: the other blocks is which kind follows from the recordings: one block (cells 2, 5, 10,
#: 12, 18) costs more than any other cell (heavy noise on gray), one costs about what the
#: same icon's clean copy costs (light noise), and in the last each cell costs more than
#: its icon's clean copy (occlusion).
STUDY_CELL_KINDS = [
    "stored", "stored", "heavy-noise", "occluded", "occluded",
    "heavy-noise", "occluded", "light-noise", "light-noise", "stored",
    "heavy-noise", "stored", "heavy-noise", "stored", "light-noise",
    "occluded", "occluded", "light-noise", "heavy-noise", "light-noise",
]  # fmt: skip
#: the study's folder names -> this project's instructor names, in the paper's table order
STUDY_INSTRUCTORS = {
    "random_instructor": "random",
    "less_reliable_instructor": "less-reliable",
    "reliable_instructor": "reliable",
}
#: the bot names in the study's policy-log file names
LOG_BOTS = {"random": "bot_random", "less-reliable": "unreliable_bot", "reliable": "reliable_bot"}
_FIELDS = ("bot_states", "q_mat", "reward_trace", "st_energy", "state_visits", "td_error_trace")



def _latin1_bytes(text: str, encoding: str = "latin1") -> bytes:
    """What Python 3 pickles (protocol < 3) call to rebuild ``bytes``; only this use is admitted."""
    if encoding not in ("latin1", "latin-1") or not isinstance(text, str):
        raise UnsafePickleError(f"refused _codecs.encode with encoding {encoding!r}")
    return text.encode("latin1")


# Written under both module paths: numpy 1 pickles say numpy.core, numpy 2 numpy._core.
_ALLOWED: dict[tuple[str, str], Any] = {
    ("numpy", "ndarray"): np.ndarray,
    ("numpy", "dtype"): np.dtype,
    ("_codecs", "encode"): _latin1_bytes,
}
for _mod in ("numpy.core", "numpy._core"):
    _ALLOWED[(f"{_mod}.multiarray", "_reconstruct")] = _multiarray._reconstruct
    _ALLOWED[(f"{_mod}.multiarray", "scalar")] = _multiarray.scalar
    _ALLOWED[(f"{_mod}.numeric", "_frombuffer")] = _numeric._frombuffer  # protocol 5 arrays


class SafeUnpickler(pickle.Unpickler):
    """Unpickles plain containers, numbers, strings and numpy arrays/scalars; nothing else."""

    def __init__(self, file: BinaryIO, *, source: str = "pickle") -> None:
        super().__init__(file, encoding="latin1")
        self._source = source

    def find_class(self, module: str, name: str) -> Any:
        try:
            return _ALLOWED[(module, name)]
        except KeyError:
            raise UnsafePickleError(
                f"{self._source}: refused global {module}.{name}; only numpy arrays and plain "
                "containers may be loaded (a pickle can run code)"
            ) from None

    def persistent_load(self, pid: Any) -> Any:
        raise UnsafePickleError(f"{self._source}: refused a persistent id; not a plain data pickle")


def safe_load(path: str | Path) -> Any:
    path = Path(path)
    try:
        with path.open("rb") as f:
            return SafeUnpickler(f, source=str(path)).load()
    except FileNotFoundError as exc:
        raise DataNotFound(f"{path}: missing") from exc
    except UnsafePickleError:
        raise
    except Exception as exc:  # a truncated or garbled pickle fails in many ways
        raise RecordError(f"{path}: not a readable pickle ({type(exc).__name__}: {exc})") from exc


def load_run_files(folder: Path, names, run: int) -> dict[str, Any]:
    """``{name: value}`` of run ``run``'s pickles ``<name>_<run>.pkl`` in ``folder``; DataNotFound
    naming the missing ones."""
    files = {name: folder / f"{name}_{run}.pkl" for name in names}
    missing = [p.name for p in files.values() if not p.is_file()]
    if missing:
        raise DataNotFound(f"{folder}: run {run} is incomplete, missing {', '.join(missing)}")
    return {name: safe_load(p) for name, p in files.items()}


def find_data_dir(path: str | Path) -> Path | None:
    """The study's Data folder at ``path`` (or at ``path/Data``), else None."""
    path = Path(path)
    for candidate in (path, path / "Data"):
        if any((candidate / folder).is_dir() for folder in STUDY_INSTRUCTORS):
            return candidate
    return None


def load_study(data_dir: str | Path) -> dict[str, list[RunRecord]]:
    """All runs of the study, per instructor (``random``, ``less-reliable``, ``reliable``)."""
    data_dir = Path(data_dir)
    if not data_dir.is_dir():
        raise DataNotFound(f"{data_dir}: no such folder (expected the study's Data/ folder)")
    absent = [f for f in STUDY_INSTRUCTORS if not (data_dir / f).is_dir()]
    if absent:
        raise DataNotFound(f"{data_dir}: missing instructor folder(s) {', '.join(absent)}")
    return {name: load_instructor_runs(data_dir / folder, name) for folder, name in STUDY_INSTRUCTORS.items()}


def load_instructor_runs(folder: Path, instructor: str, *, source: str = "icdl2021") -> list[RunRecord]:
    """The runs of one instructor folder of the study (also the first three of its successor's)."""
    name = re.compile(r"^reward_trace_(\d+)\.pkl$")
    runs = sorted(int(m.group(1)) for p in folder.iterdir() if (m := name.match(p.name)))
    if not runs:
        raise DataNotFound(f"{folder}: no runs (expected reward_trace_<run>.pkl and its companions)")
    if runs != list(range(len(runs))):
        raise DataNotFound(f"{folder}: runs {runs} are not numbered 0..{len(runs) - 1}")
    records = []
    for k in runs:
        raw = load_run_files(folder, _FIELDS, k)
        try:
            records.append(
                RunRecord(
                    instructor=instructor,
                    run=k,
                    seed=None,
                    cumulative=_numbers(raw["reward_trace"]),
                    # the study took its TD error after the update: (1 - mu) delta
                    td_errors=_numbers(raw["td_error_trace"]),
                    td_errors_after=_numbers(raw["td_error_trace"]),
                    q=raw["q_mat"],
                    energy_total=raw["st_energy"],
                    visits=raw["state_visits"],
                    interactions=len(raw["bot_states"]),
                    suggestions=_numbers(raw["bot_states"]),
                    stored_cells=STUDY_STORED_CELLS,
                    rows=STUDY_ROWS,
                    cols=STUDY_COLS,
                    meta={"source": source, "folder": folder.name},
                    cell_kinds=STUDY_CELL_KINDS,
                )
            )
        except (RecordError, TypeError) as exc:
            raise RecordError(f"{folder}, run {k}: {exc}") from exc
    return records


def _numbers(value: Any) -> list:
    if not isinstance(value, (list, tuple, np.ndarray)):
        raise TypeError(f"expected a list of numbers, got {type(value).__name__}")
    return [v.item() if isinstance(v, np.generic) else v for v in value]


def load_policy_logs(logs_dir: str | Path) -> dict[str, list[dict[str, list]]]:
    """The study's greedy-policy logs: per instructor and run, ``next_state`` and ``correct`` per state.

    Reads ``policy_logs_with_nof_correct_steps/policy_500_<bot>_<run>.txt`` lines such as
    ``state: 0 next state 12 correct action HtoL: False``.
    """
    folder = Path(logs_dir) / "policy_logs_with_nof_correct_steps"
    if not folder.is_dir():
        raise DataNotFound(f"{folder}: no such folder (the study's policy logs)")
    line = re.compile(r"state:\s*(\d+)\s+next state\s+(\d+)\s+correct action HtoL:\s*(True|False)")
    out: dict[str, list[dict[str, list]]] = {}
    for instructor, bot in LOG_BOTS.items():
        name = re.compile(rf"^policy_\d+_{bot}_(\d+)\.txt$")
        files = sorted((int(m.group(1)), p) for p in folder.iterdir() if (m := name.match(p.name)))
        if [k for k, _ in files] != list(range(len(files))):
            raise RecordError(f"{folder}: {bot} logs are not numbered 0..{len(files) - 1}")
        runs = []
        for _, f in files:
            rows = sorted((int(s), int(n), c == "True") for s, n, c in line.findall(f.read_text(encoding="utf-8")))
            if [r[0] for r in rows] != list(range(len(rows))) or not rows:
                raise RecordError(f"{f}: expected one line per state 0..n-1")
            runs.append({"next_state": [r[1] for r in rows], "correct": [r[2] for r in rows]})
        if runs:
            out[instructor] = runs
    return out
