"""The parameter sets' one declaration: the API's schema, the CLI's options and construction read
it, and a refusal names the field, what it must be and what it got."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys

import numpy as np
import pytest

from clients.pepper.camera import CameraModel
from clients.pepper.profiles import camera_model
from domain.errors import Invalid
from domain.params import InvalidParams, bounds, fields_of
from domain.sarsa import LearnerParams, learner_fields
from services.agent.schemas import Learner, SessionCreate
from services.memory.preprocess import Preprocessing


@pytest.mark.parametrize("build, message", [
    (lambda: LearnerParams(epsilon=2), "epsilon must be in [0, 1], got 2"),
    (lambda: LearnerParams(mu=0), "mu must be in (0, 1], got 0"),
    (lambda: LearnerParams(gamma="high"), "gamma must be a number in [0, 1], got 'high'"),
    (lambda: LearnerParams(epsilon=2, mu=5), "epsilon must be in [0, 1], got 2; mu must be in (0, 1], got 5"),
    (lambda: LearnerParams(q_low=0, q_high=0), "q_low must be below q_high, got [0.0, 0.0)"),
    (lambda: CameraModel(width=8), "width must be an integer in 16..2560, got 8"),
    (lambda: CameraModel(noise_sigma=41), "noise_sigma must be in [0, 40], got 41"),
    (lambda: CameraModel(screen_center=(0.5, 1.5)), "screen_center[1] must be in [0, 1], got 1.5"),
    (lambda: CameraModel(gain=(0.0, 1.0)), "gain[0] must be a number > 0, got 0.0"),
    (lambda: CameraModel(gain=(1.0, 2.0, 3.0)), "gain must be two numbers, got (1.0, 2.0, 3.0)"),
    (lambda: CameraModel(jpeg_quality=0), "jpeg_quality must be None or an integer in 1..100, got 0"),
    (lambda: CameraModel(zoom=2), "zoom: Unexpected keyword argument"),
    (lambda: Preprocessing(size=True), "size must be an integer in 2..256, got True"),
    (lambda: Preprocessing(resize="cubic"), "resize must be one of area, linear, got 'cubic'"),
])
def test_a_refusal_names_the_field_its_bounds_and_the_value(build, message):
    with pytest.raises(InvalidParams) as info:
        build()
    assert info.value.message == message
    assert isinstance(info.value, Invalid) and isinstance(info.value, ValueError)


def test_the_api_schema_is_the_declaration():
    schema = Learner.model_json_schema()["properties"]
    for name, field in learner_fields().items():
        assert schema[name]["default"] == field.default
        assert schema[name]["description"] == field.description
    assert (schema["mu"]["exclusiveMinimum"], schema["mu"]["maximum"]) == (0.0, 1.0)
    assert bounds(learner_fields()["mu"]) == {"gt": 0.0, "le": 1.0}
    assert Learner().model_dump() == LearnerParams().as_dict()
    # the shortcut fields take the same bounds
    shortcut = SessionCreate.model_json_schema()["properties"]["epsilon"]["anyOf"][0]
    assert (shortcut["minimum"], shortcut["maximum"]) == (0.0, 1.0)
    # the camera's document gives each field's bounds from CameraModel itself
    camera = SessionCreate.model_json_schema()["properties"]["camera"]["properties"]
    assert (camera["width"]["minimum"], camera["width"]["maximum"]) == (16, 2560)
    assert camera["noise_sigma"]["maximum"] == 40.0 and camera["color"]["enum"] == ["gray", "bgr"]
    assert camera["gain"]["prefixItems"][0]["exclusiveMinimum"] == 0.0


def test_the_cli_options_are_the_declaration():
    shown = subprocess.run([sys.executable, "-m", "trustlab", "experiment", "--help"], capture_output=True,
                           text=True, timeout=60, env=os.environ | {"COLUMNS": "200"})
    assert shown.returncode == 0, shown.stderr
    assert learner_fields()["gamma"].description in shown.stdout
    refused = subprocess.run([sys.executable, "-m", "trustlab", "experiment", "--mu", "0"], capture_output=True,
                             text=True, timeout=60)
    assert refused.returncode == 2 and "error: mu must be in (0, 1], got 0.0" in refused.stderr, refused.stderr
    assert "Traceback" not in refused.stderr


def test_the_sets_keep_their_dataclass_behaviour():
    params = LearnerParams(epsilon=0.2)
    assert params == LearnerParams(epsilon=0.2) and hash(params) == hash(LearnerParams(epsilon=0.2))
    assert dataclasses.replace(params, mu=0.5).as_dict() == {**params.as_dict(), "mu": 0.5}
    with pytest.raises(dataclasses.FrozenInstanceError):
        params.epsilon = 0.9  # type: ignore[misc]
    with pytest.raises(InvalidParams, match="mu must be in"):
        dataclasses.replace(params, mu=2.0)  # a replaced set is checked as a new one
    assert [f.name for f in dataclasses.fields(CameraModel)] == list(fields_of(CameraModel))
    assert CameraModel(gain=[1, 2]).gain == (1.0, 2.0)  # a JSON list is the range's pair
    camera = CameraModel().for_run(np.random.default_rng(0))
    assert camera.run_gain == (1.0, 1.0) and camera == CameraModel().for_run(np.random.default_rng(0))


def test_a_session_camera_is_refused_in_the_same_words():
    with pytest.raises(InvalidParams, match=r"^noise_sigma must be in \[0, 40\], got 99$"):
        camera_model({"noise_sigma": 99})
    with pytest.raises(InvalidParams, match=r"^blur_sigma range is reversed: 2.0 > 1.0$"):
        camera_model({"blur_sigma": [2, 1]})
    with pytest.raises(InvalidParams, match=r"^width must be an integer in 16..2560, got '640'$"):
        camera_model({"width": "640"})  # strict, as the request is
    assert camera_model({"width": 320.0}).width == 320  # JSON's 320.0 is an integer
