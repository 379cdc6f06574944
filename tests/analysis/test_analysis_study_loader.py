"""The restricted unpickler and the study folder loader."""

from __future__ import annotations

import os
import pickle

import numpy as np
import pytest

from domain.records import DataNotFound, RecordError
from trustlab.analysis.study import STUDY_INSTRUCTORS, UnsafePickleError, load_policy_logs, load_study, safe_load


class _RunsCode:
    """Unpickling this would call os.system and create the marker file."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_a_pickle_that_would_run_code_is_refused_and_nothing_runs(tmp_path):
    marker = tmp_path / "pwned"
    path = tmp_path / "evil.pkl"
    path.write_bytes(pickle.dumps([1, 2, _RunsCode(marker)], protocol=2))
    assert pickle.loads(path.read_bytes()) == [1, 2, 0] and marker.exists()  # the payload is real
    marker.unlink()
    with pytest.raises(UnsafePickleError, match=r"evil\.pkl: refused global (posix|os)\.system"):
        safe_load(path)
    assert not marker.exists()


def test_python2_style_globals_are_refused(tmp_path):
    path = tmp_path / "eval.pkl"
    path.write_bytes(b"c__builtin__\neval\n(S'1+1'\ntR.")  # protocol 0, as Python 2 writes
    with pytest.raises(UnsafePickleError, match="refused global __builtin__.eval"):
        safe_load(path)
    path.write_bytes(b"cnumpy\nload\n(S'x'\ntR.")  # numpy, but not array reconstruction
    with pytest.raises(UnsafePickleError, match="refused global numpy.load"):
        safe_load(path)


@pytest.mark.parametrize("protocol", [0, 2, 4, 5])
def test_numpy_arrays_scalars_and_containers_load(tmp_path, protocol):
    value = {"q": np.arange(6, dtype=np.float32).reshape(2, 3), "xs": [1, 2.5, np.float64(0.25)], "t": (np.int64(3),)}
    path = tmp_path / "ok.pkl"
    path.write_bytes(pickle.dumps(value, protocol=protocol))
    back = safe_load(path)
    np.testing.assert_array_equal(back["q"], value["q"])
    assert back["q"].dtype == np.float32 and back["xs"] == [1, 2.5, 0.25] and back["t"] == (3,)


def test_a_garbled_pickle_is_a_record_error(tmp_path):
    path = tmp_path / "cut.pkl"
    path.write_bytes(pickle.dumps([1, 2, 3], protocol=2)[:-3])
    with pytest.raises(RecordError, match="cut.pkl: not a readable pickle"):
        safe_load(path)


def _write_study(data_dir, runs=2, skip=()):
    rng = np.random.default_rng(0)
    for folder in STUDY_INSTRUCTORS:
        d = data_dir / folder
        d.mkdir(parents=True)
        for k in range(runs):
            fields = {
                "bot_states": [int(x) for x in rng.integers(0, 20, 7)],
                "q_mat": rng.uniform(-1, 1, (20, 20)).astype(np.float32),
                "reward_trace": [int(x) for x in np.cumsum(rng.choice([-1, 1], 30))],
                "st_energy": rng.uniform(100, 900, 20).astype(np.float32),
                "state_visits": rng.integers(1, 9, 20),
                "td_error_trace": [np.float64(x) for x in rng.normal(size=30)],
            }
            for name, value in fields.items():
                if (folder, name, k) not in skip:
                    (d / f"{name}_{k}.pkl").write_bytes(pickle.dumps(value, protocol=2))


def test_load_study_maps_fields_and_names(tmp_path):
    _write_study(tmp_path)
    runs = load_study(tmp_path)
    assert list(runs) == ["random", "less-reliable", "reliable"]
    rec = runs["reliable"][1]
    assert (rec.run, rec.seed, rec.interactions, len(rec.suggestions)) == (1, None, 7, 7)
    assert rec.cumulative.shape == rec.td_errors.shape == (30,)
    assert rec.stored_cells == [0, 1, 9, 11, 13] and (rec.rows, rec.cols) == (4, 5)


def test_missing_and_partial_study_folders_are_named(tmp_path):
    with pytest.raises(DataNotFound, match="no such folder"):
        load_study(tmp_path / "nope")
    _write_study(tmp_path / "a", skip={("reliable_instructor", "q_mat", 1)})
    with pytest.raises(DataNotFound, match=r"reliable_instructor: run 1 is incomplete, missing q_mat_1\.pkl"):
        load_study(tmp_path / "a")
    _write_study(tmp_path / "b")
    (tmp_path / "b" / "random_instructor").rename(tmp_path / "b" / "elsewhere")
    with pytest.raises(DataNotFound, match="missing instructor folder\\(s\\) random_instructor"):
        load_study(tmp_path / "b")


def test_study_pickle_with_wrong_shape_is_named(tmp_path):
    _write_study(tmp_path)
    (tmp_path / "random_instructor" / "q_mat_0.pkl").write_bytes(pickle.dumps(np.zeros((3, 3)), protocol=2))
    with pytest.raises(RecordError, match=r"random_instructor, run 0: .*q has shape \(3, 3\)"):
        load_study(tmp_path)


def test_policy_logs_parse(tmp_path):
    folder = tmp_path / "policy_logs_with_nof_correct_steps"
    folder.mkdir()
    lines = [f"state: {s} next state {(s + 1) % 3} correct action HtoL: {s != 2}" for s in range(3)]
    (folder / "policy_500_reliable_bot_0.txt").write_text("\n".join(lines) + "\nnum of correct actions: 2\n")
    (folder / "policy_500_unreliable_bot_0.txt").write_text(lines[0] + "\n")
    logs = load_policy_logs(tmp_path)
    assert logs["reliable"] == [{"next_state": [1, 2, 0], "correct": [True, True, False]}]
    assert logs["less-reliable"] == [{"next_state": [1], "correct": [True]}]
    assert "random" not in logs


def test_bytes_rebuilding_admits_latin1_only(tmp_path):
    path = tmp_path / "codec.pkl"
    path.write_bytes(b"c_codecs\nencode\n(Vx\nVrot13\ntR.")
    with pytest.raises(UnsafePickleError, match="refused _codecs.encode with encoding 'rot13'"):
        safe_load(path)
