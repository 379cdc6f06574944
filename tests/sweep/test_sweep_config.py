"""Sweep files -> trials: grid and random search, stable ids, and refusals that say why."""

from __future__ import annotations

import pytest

from trustlab.sweep import SweepConfigError, build_sweep, load_sweep, trial_id

GRID = {"fixed": {"runs": 1, "iterations": 20}, "sweep": {"epsilon": [0.1, 0.3, 0.5], "seed": [1, 2]}}


def test_a_grid_is_every_combination_in_the_files_order():
    sweep = build_sweep(GRID)
    assert sweep.swept == ("epsilon", "seed")
    assert [(t.params["epsilon"], t.params["seed"]) for t in sweep.trials] == [
        (0.1, 1), (0.1, 2), (0.3, 1), (0.3, 2), (0.5, 1), (0.5, 2)]
    first = sweep.trials[0].params
    # fixed values and the agent's defaults for the rest
    assert (first["runs"], first["iterations"], first["mu"], first["gamma"]) == (1, 20, 0.7, 0.4)
    assert first["instructors"] == ["reliable", "less-reliable", "random"]
    request = sweep.trials[0].request()
    assert request.learner.epsilon == 0.1 and request.runs == 1 and request.robot == "sim"


def test_trial_ids_are_stable_and_ignore_spelling():
    a = build_sweep({"fixed": {"runs": 1, "mu": 1}, "sweep": {"gamma": [0.5]}}).trials[0]
    b = build_sweep({"sweep": {"gamma": [0.5]}, "fixed": {"mu": 1.0, "runs": 1}}).trials[0]
    assert a.id == b.id == trial_id(dict(reversed(list(a.params.items()))))
    assert a.params["mu"] == 1.0 and isinstance(a.params["mu"], float)
    assert build_sweep({"fixed": {"runs": 2, "mu": 1}, "sweep": {"gamma": [0.5]}}).trials[0].id != a.id


def test_random_search_is_seeded_and_bounded():
    data = {"search": "random", "trials": 8, "sampler_seed": 3,
            "sweep": {"epsilon": {"uniform": [0.05, 0.5]}, "mu": {"loguniform": [0.01, 1.0]},
                      "seed": {"randint": [0, 1000]},
                      "instructors": [["reliable", "random"], "reliable,less-reliable"]}}
    one, two = build_sweep(data), build_sweep(data)
    assert [t.params for t in one.trials] == [t.params for t in two.trials]
    assert len(one.trials) == 8
    for t in one.trials:
        p = t.params
        assert 0.05 <= p["epsilon"] <= 0.5 and 0.01 <= p["mu"] <= 1.0 and 0 <= p["seed"] < 1000
        assert p["instructors"] in (["reliable", "random"], ["reliable", "less-reliable"])
    other = build_sweep({**data, "sampler_seed": 4})
    assert [t.params for t in other.trials] != [t.params for t in one.trials]


def test_an_optuna_search_is_a_space_without_trials_up_front():
    from ray import tune

    sweep = build_sweep({"search": "optuna", "trials": 5, "sampler_seed": 2, "fixed": {"runs": 1},
                         "sweep": {"epsilon": {"uniform": [0.1, 0.5]}, "instructors": ["reliable,random"]}})
    assert sweep.trials == () and sweep.count == sweep.samples == 5 and sweep.sampler_seed == 2
    assert isinstance(sweep.space["epsilon"], tune.search.sample.Float) and sweep.space["runs"] == 1
    again = build_sweep({"search": "optuna", "trials": 5, "sampler_seed": 2, "fixed": {"runs": 1},
                         "sweep": {"epsilon": {"uniform": [0.1, 0.5]}, "instructors": ["reliable,random"]}})
    other = build_sweep({"search": "optuna", "trials": 6, "sampler_seed": 2, "fixed": {"runs": 1},
                         "sweep": {"epsilon": {"uniform": [0.1, 0.5]}, "instructors": ["reliable,random"]}})
    assert sweep.key == again.key != other.key  # another search, another Tune experiment


def test_repeated_points_are_one_trial():
    """Tune runs each of the 20 draws; the sweep's trials (the table's rows) are the two points."""
    sweep = build_sweep({"search": "random", "trials": 20, "sweep": {"seed": [1, 2]}})
    assert sorted(t.params["seed"] for t in sweep.trials) == [1, 2] and sweep.count == 20
    grid = build_sweep({"sweep": {"mu": [1, 1.0, 0.5]}})
    assert [t.params["mu"] for t in grid.trials] == [1.0, 0.5] and grid.count == 2  # a repeated value runs once


def test_toml_and_yaml_files_give_the_same_trials(tmp_path):
    (tmp_path / "s.toml").write_text('[fixed]\nruns = 1\n[sweep]\nepsilon = [0.1, 0.3]\ngamma = [0.2]\n')
    (tmp_path / "s.yaml").write_text("fixed: {runs: 1}\nsweep:\n  epsilon: [0.1, 0.3]\n  gamma: [0.2]\n")
    toml, yaml = load_sweep(tmp_path / "s.toml"), load_sweep(tmp_path / "s.yaml")
    assert [t.id for t in toml.trials] == [t.id for t in yaml.trials] and len(toml.trials) == 2
    assert toml.name == "s"


def test_a_scene_folder_is_found_beside_the_sweep_file(tmp_path):
    (tmp_path / "scenes" / "mine").mkdir(parents=True)
    (tmp_path / "s.toml").write_text('[fixed]\nscene = "scenes/mine"\n')
    trial = load_sweep(tmp_path / "s.toml").trials[0]
    assert trial.scene == (tmp_path / "scenes" / "mine").resolve()
    (tmp_path / "bad.toml").write_text('[fixed]\nscene = "nowhere"\n')
    with pytest.raises(SweepConfigError, match="scene 'nowhere': no such folder"):
        load_sweep(tmp_path / "bad.toml")


@pytest.mark.parametrize(("data", "message"), [
    ({"sweep": {"alpha": [1]}}, "unknown parameter 'alpha'; a sweep varies: runs, iterations"),
    ({"sweep": {"camera.zoom": [2]}}, r"camera.zoom = 2: unknown camera setting\(s\) \['zoom'\]; CameraModel has"),
    ({"sweep": {"camera.noise_sigma": [8, 99]}}, r"camera.noise_sigma = 99: noise_sigma must be in \[0, 40\], got 99"),
    ({"fixed": {"camera": {"width": 640.5}}}, "camera.width = 640.5: width must be an integer in 16..2560"),
    ({"fixed": {"camera.blur_sigma": [2, 1]}}, r"camera.blur_sigma = \[2, 1\]: blur_sigma range is reversed"),
    ({"fixed": {"camera": 8}}, "camera must be a table of the camera's fields"),
    ({"fixed": {"camera": {"gain": [1, 1]}, "camera.gain": [1, 1]}}, "'camera.gain' is given twice"),
    ({"sweep": {"epsilon": 0.3}}, "epsilon: a grid needs a non-empty list"),
    ({"fixed": {"epsilon": 0.3}, "sweep": {"epsilon": [0.1]}}, "'epsilon' is both in"),
    ({"sweep": {"epsilon": [0.1, 1.5]}}, "not a valid experiment.*epsilon"),
    ({"fixed": {"q_low": 0.0, "q_high": -1.0}}, "q_low must be below q_high"),
    ({"sweep": {"reliability": [0.2, 0.8]}}, r"reliability is a parameter of mixed and scheduled; no instructor of the trial "
                                             r"\(reliable, less-reliable, random\) takes it"),
    ({"fixed": {"instructors": ["reliable", "mixed"]}, "sweep": {"reliability": [0.5, 1.5]}},
     r"reliability = 1.5 \(for 'mixed'\): reliability must be within \[0, 1\]"),
    ({"fixed": {"instructors": ["human"]}}, "instructor 'human' cannot be swept"),
    ({"fixed": {"instructors": ["random", "less-reliable"]}}, "reference instructor 'reliable' is in no trial"),
    ({"search": "random", "sweep": {"epsilon": [0.1]}}, "needs trials = N"),
    ({"search": "random", "trials": 2, "sweep": {"epsilon": {"normal": [0, 1]}}}, "give a list of choices"),
    ({"search": "random", "trials": 2, "sweep": {"mu": {"loguniform": [0, 1]}}}, "loguniform needs low > 0"),
    ({"search": "random", "trials": 2, "sweep": {"seed": {"randint": [0, 1.5]}}}, "randint bounds must be integers"),
    ({"trials": 3, "sweep": {"epsilon": [0.1]}}, "are for search = 'random'"),
    ({"serach": "grid"}, "unknown top-level key 'serach'"),
    ({"search": "optuna", "sweep": {"epsilon": {"uniform": [0.1, 0.5]}}}, "search = 'optuna' needs trials = N"),
    ({"search": "optuna", "trials": 2, "sweep": {"instructors": [["reliable", "random"], ["reliable"]]}},
     "optuna chooses among numbers or strings"),
    # the ends of an optuna range are checked before it runs
    ({"search": "optuna", "trials": 2, "sweep": {"epsilon": {"uniform": [0.1, 1.5]}}}, "not a valid experiment.*epsilon"),
    ({"search": "optuna", "trials": 2, "sweep": {"seed": {"randint": [-5, 3]}}}, "not a valid experiment.*seed"),
])
def test_refusals_name_the_problem(data, message):
    with pytest.raises(SweepConfigError, match=message):
        build_sweep(data)


def test_trials_without_the_new_keys_keep_their_ids():
    """Ids of trials made before camera settings and per-instructor parameters existed: a rerun resumes."""
    plain = build_sweep({"fixed": {"runs": 1, "iterations": 20}, "sweep": {"epsilon": [0.1], "seed": [1]}}).trials[0]
    assert plain.id == "135f7d68a5f277c1"
    assert plain.request().camera == {} and plain.request().params_by_instructor == {}
    mixed = build_sweep({"reference": "mixed", "fixed": {"runs": 1, "instructors": ["mixed"]},
                         "sweep": {"reliability": [0.2]}}).trials[0]
    assert mixed.id == "8165ed802eea4c35"
    assert mixed.request().params_by_instructor == {"mixed": {"reliability": 0.2}}


def test_reliability_reaches_only_the_instructors_that_take_it():
    sweep = build_sweep({"reference": "mixed", "fixed": {"instructors": ["reliable", "mixed", "random"]},
                         "sweep": {"reliability": [0.2, 1]}})
    requests = [t.request() for t in sweep.trials]
    assert [r.params_by_instructor for r in requests] == [{"mixed": {"reliability": 0.2}},
                                                          {"mixed": {"reliability": 1.0}}]
    assert all(r.instructor_params == {} for r in requests)  # nothing goes to every instructor
    assert sweep.trials[1].params["reliability"] == 1.0 and isinstance(sweep.trials[1].params["reliability"], float)


def test_camera_keys_become_the_requests_camera():
    sweep = build_sweep({"fixed": {"camera.blur_sigma": [1, 2]}, "sweep": {"camera.noise_sigma": [2, 16]}})
    assert sweep.swept == ("camera.noise_sigma",)
    assert [t.request().camera for t in sweep.trials] == [{"blur_sigma": [1.0, 2.0], "noise_sigma": 2.0},
                                                          {"blur_sigma": [1.0, 2.0], "noise_sigma": 16.0}]
    assert sweep.trials[0].params["camera.noise_sigma"] == 2.0
    plain = build_sweep({"sweep": {"seed": [1]}}).trials[0]
    assert len({plain.id, *(t.id for t in sweep.trials)}) == 3  # the camera is part of the trial's id


def test_camera_spellings_give_the_same_trials(tmp_path):
    files = {
        "dotted.toml": "[sweep]\ncamera.noise_sigma = [2, 16]\n[fixed]\ncamera.gain = [0.9, 1.0]\n",
        "quoted.toml": '[sweep]\n"camera.noise_sigma" = [2.0, 16.0]\n[fixed]\n"camera.gain" = [0.9, 1]\n',
        "tables.toml": "[sweep.camera]\nnoise_sigma = [2, 16]\n[fixed.camera]\ngain = [0.9, 1.0]\n",
        "nested.yaml": "sweep: {camera: {noise_sigma: [2, 16]}}\nfixed: {camera: {gain: [0.9, 1.0]}}\n",
        "flat.yaml": "sweep: {camera.noise_sigma: [2, 16]}\nfixed: {camera.gain: [0.9, 1.0]}\n",
    }
    ids = set()
    for name, text in files.items():
        (tmp_path / name).write_text(text)
        sweep = load_sweep(tmp_path / name)
        assert sweep.swept == ("camera.noise_sigma",), name
        ids.add(tuple(t.id for t in sweep.trials))
    (trials,) = ids
    assert len(trials) == 2


def test_a_random_search_draws_camera_fields(tmp_path):
    (tmp_path / "r.toml").write_text('search = "random"\ntrials = 5\n[sweep]\n'
                                     'camera.noise_sigma = {uniform = [2, 16]}\ncamera.jpeg_quality = [50, 90]\n')
    for trial in load_sweep(tmp_path / "r.toml").trials:
        camera = trial.request().camera
        assert 2 <= camera["noise_sigma"] <= 16 and camera["jpeg_quality"] in (50, 90)


def test_unreadable_files_are_refused(tmp_path):
    (tmp_path / "s.json").write_text("{}")
    with pytest.raises(SweepConfigError, match=r"ends in \.toml, \.yaml or \.yml"):
        load_sweep(tmp_path / "s.json")
    (tmp_path / "s.toml").write_text("[fixed\n")
    with pytest.raises(SweepConfigError, match="is not valid TOML"):
        load_sweep(tmp_path / "s.toml")
    (tmp_path / "s.yaml").write_text("sweep: [unclosed\n")
    with pytest.raises(SweepConfigError, match="is not valid YAML"):
        load_sweep(tmp_path / "s.yaml")
    (tmp_path / "list.yaml").write_text("- 1\n- 2\n")
    with pytest.raises(SweepConfigError, match="top level must be a table"):
        load_sweep(tmp_path / "list.yaml")
    with pytest.raises(SweepConfigError, match="cannot read"):
        load_sweep(tmp_path / "missing.toml")


def test_perception_is_a_setting_of_the_file_or_of_the_command_line():
    swept = build_sweep({"fixed": {"runs": 1}, "sweep": {"perception": ["clean", "study"]}})
    assert [t.perception for t in swept.trials] == ["clean", "study"]
    assert "perception" in swept.swept
    given = build_sweep({"fixed": {"runs": 1}}, perception="study")
    assert given.trials[0].perception == "study" and given.trials[0].params["perception"] == "study"
    unset = build_sweep({"fixed": {"runs": 1}})
    assert unset.trials[0].perception is None and "perception" not in unset.trials[0].params  # its id as before
    with pytest.raises(SweepConfigError, match="--perception study: the sweep file sets perception too"):
        build_sweep({"sweep": {"perception": ["clean"]}}, perception="study")
    with pytest.raises(SweepConfigError, match="perception = 'fuzzy': the profiles are clean, study"):
        build_sweep({"fixed": {"perception": "fuzzy"}})
