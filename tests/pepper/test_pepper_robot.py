"""The robot spec strings and the factory."""

import pytest

from clients.pepper.factory import make_robot
from clients.pepper.naoqi import NaoqiPepper
from clients.pepper.robot import check_robot_spec
from clients.pepper.sim import SimulatedPepper
from domain.step import Robot


@pytest.mark.parametrize(
    "spec, normal",
    [("sim", "sim"), (" sim ", "sim"), ("tcp://127.0.0.1:9559", "tcp://127.0.0.1:9559"),
     ("tcps://10.0.0.5:9503/", "tcps://10.0.0.5:9503"),
     ("tcp://pepper.local:9559", "tcp://pepper.local:9559"), ("tcp://[::1]:9559", "tcp://[::1]:9559")],
)
def test_valid_specs(spec, normal):
    assert check_robot_spec(spec) == normal


@pytest.mark.parametrize(
    "spec, message",
    [("", "'sim' or a NAOqi URL"), ("pepper", "unknown robot"), ("http://1.2.3.4:9559", "unknown robot"),
     ("tcp://1.2.3.4", "needs a host and a port"), ("tcp://:9559", "needs a host and a port"),
     ("tcp://1.2.3.4:port", "needs a host and a port"), ("tcp://1.2.3.4:9559/x", "needs a host and a port")],
)
def test_invalid_specs_say_what_to_write(spec, message):
    with pytest.raises(ValueError, match=message):
        check_robot_spec(spec)


async def test_make_robot_sim():
    async def frames() -> tuple[bytes, int]:
        raise AssertionError("nothing is filmed yet")

    robot = make_robot("sim", frames=frames)
    try:
        assert isinstance(robot, SimulatedPepper) and isinstance(robot, Robot)
        assert robot.frames is frames
    finally:
        await robot.close()
    with pytest.raises(ValueError, match="frames="):
        make_robot("sim")


async def test_make_robot_naoqi_takes_credentials_from_kwargs_or_env(monkeypatch):
    monkeypatch.setenv("TRUSTLAB_ROBOT_USER", "nao")
    monkeypatch.setenv("TRUSTLAB_ROBOT_PASSWORD", "secret")
    robot = make_robot("tcps://127.0.0.1:9503", name="lab")
    assert isinstance(robot, NaoqiPepper) and isinstance(robot, Robot)
    assert robot.url == "tcps://127.0.0.1:9503"
    assert robot._auth.newAuthenticator().initialAuthData() == {"user": "nao", "token": "secret"}
    other = make_robot("tcp://127.0.0.1:9559", user="u", password="p")
    assert other._auth.newAuthenticator().initialAuthData() == {"user": "u", "token": "p"}
    monkeypatch.delenv("TRUSTLAB_ROBOT_USER")
    monkeypatch.delenv("TRUSTLAB_ROBOT_PASSWORD")
    assert make_robot("tcp://127.0.0.1:9559")._auth is None


def test_naoqi_options_are_checked():
    with pytest.raises(ValueError, match="colour space"):
        NaoqiPepper("tcp://127.0.0.1:9559", color_space=9)
    with pytest.raises(ValueError, match="resolution"):
        NaoqiPepper("tcp://127.0.0.1:9559", resolution=42)
    with pytest.raises(ValueError, match="both a user and a password"):
        NaoqiPepper("tcp://127.0.0.1:9559", user="nao")
    with pytest.raises(ValueError, match="tcp:// or tcps://"):
        NaoqiPepper("sim")
