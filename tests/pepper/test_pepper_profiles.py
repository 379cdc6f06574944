"""Named simulated robots (clients/pepper/profiles.py): sim is Pepper, sim:nao films at Nao's resolution."""

from __future__ import annotations

import asyncio
import dataclasses

import numpy as np
import pytest

from clients.pepper.camera import CameraModel
from clients.pepper.factory import make_robot
from clients.pepper.profiles import PROFILES, camera_model, is_simulated, profile
from clients.pepper.robot import check_robot_spec
from domain.imaging import encode_png
from domain.perception import PERCEPTIONS
from services.agent.schemas import SessionCreate


def test_the_profiles_are_the_studys_cameras():
    assert profile("sim") is PROFILES["pepper"] is profile("sim:pepper")
    pepper, nao = PROFILES["pepper"].camera, PROFILES["nao"].camera
    assert (pepper.width, pepper.height, PROFILES["pepper"].fps) == (640, 480, 10.0)
    assert (nao.width, nao.height, PROFILES["nao"].fps) == (320, 240, 5.0)
    assert pepper == CameraModel()  # plain sim films as before
    assert PROFILES["nao"].spec == "sim:nao"
    # the same optics at half the pixels a side: half the focal length in pixels
    np.testing.assert_allclose(np.array(nao.focal) * 2, pepper.focal)


def test_the_field_of_view_sets_the_focal_length_and_is_checked():
    wide = CameraModel(hfov_deg=90.0, vfov_deg=90.0)
    np.testing.assert_allclose(wide.focal, (320.0, 240.0))
    with pytest.raises(ValueError, match="field of view"):
        CameraModel(hfov_deg=180.0)


def test_specs_are_checked_and_name_the_choices():
    for spec in ("sim", "sim:nao", "sim:pepper"):
        assert check_robot_spec(spec) == spec and is_simulated(spec)
    assert not is_simulated("tcp://10.0.0.5:9559")
    with pytest.raises(ValueError, match="sim:nao"):
        check_robot_spec("sim:romeo")
    with pytest.raises(ValueError, match="sim:nao"):
        SessionCreate(instructor="reliable", robot="sim:romeo")
    assert SessionCreate(instructor="reliable", robot="sim:nao").robot == "sim:nao"


def test_a_simulated_nao_films_at_its_resolution():
    frame = np.full((120, 160), 255, np.uint8)
    frame[30:90, 40:120] = 0
    png = encode_png(frame)

    async def frames():
        return png, 1

    async def film(spec: str) -> np.ndarray:
        robot = make_robot(spec, frames=frames)
        try:
            return await robot.capture(np.random.default_rng(0))
        finally:
            await robot.close()

    assert asyncio.run(film("sim:nao")).shape == (240, 320)
    assert asyncio.run(film("sim")).shape == (480, 640)


def test_a_sessions_camera_fields_apply_over_its_robots_profile():
    nao = camera_model({"noise_sigma": 2.0}, "sim:nao")
    assert (nao.width, nao.height, nao.noise_sigma) == (320, 240, 2.0)
    assert camera_model({}, "sim") == CameraModel()
    assert camera_model({"width": 400}, "sim:nao") == dataclasses.replace(PROFILES["nao"].camera, width=400)


def test_a_perception_profiles_camera_applies_over_the_robots():
    """The registry's camera fields (domain/perception.py), mapped onto each robot's camera."""
    for name, perception in PERCEPTIONS.items():
        for spec in ("sim", "sim:nao"):
            assert camera_model({}, spec, name) == dataclasses.replace(profile(spec).camera, **perception.camera)
    clean = camera_model({}, "sim:nao", "clean")
    assert (clean.width, clean.height, clean.screen_center, clean.noise_sigma) == (320, 240, (0.5, 0.5), 4.0)
    assert camera_model({}, "sim", "study") == CameraModel()  # the calibrated camera
    assert camera_model({}, "sim", "another-version") == CameraModel() == camera_model({}, "sim", None)
    assert camera_model({"noise_sigma": 2.0}, "sim", "clean").noise_sigma == 2.0  # the session's own over it
