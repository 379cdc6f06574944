"""The robot spec strings and the factory."""

import re

import jsonschema_rs
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from clients.pepper.factory import make_robot
from clients.pepper.naoqi import NaoqiPepper
from clients.pepper.profiles import PROFILES
from clients.pepper.robot import check_robot_spec, robot_spec_pattern
from clients.pepper.sim import SimulatedPepper
from domain.step import Robot

#: the pattern as a JSON Schema validator reads it (the OpenAPI document's ``robot``; ECMA's
#: reading: ``$`` is the end of the string, never before a last newline as in Python's ``re``)
DOCUMENT = jsonschema_rs.Draft202012Validator({"type": "string", "pattern": robot_spec_pattern()})


def documented(spec: str) -> bool:
    return DOCUMENT.is_valid(spec)


def accepted(spec: str) -> bool:
    try:
        check_robot_spec(spec)
    except ValueError:
        return False
    return True


@pytest.mark.parametrize(
    "spec, normal",
    [("sim", "sim"), ("sim:nao", "sim:nao"), ("sim:pepper", "sim:pepper"),
     ("tcp://127.0.0.1:9559", "tcp://127.0.0.1:9559"), ("tcps://10.0.0.5:9503/", "tcps://10.0.0.5:9503"),
     ("tcp://Pepper.local:9559", "tcp://pepper.local:9559"), ("tcp://[::1]:9559", "tcp://[::1]:9559"),
     ("tcp://pepper:65535", "tcp://pepper:65535")],
)
def test_valid_specs(spec, normal):
    assert check_robot_spec(spec) == normal
    assert documented(spec)


@pytest.mark.parametrize(
    "spec, message",
    [("", "'sim' or a NAOqi URL"), ("pepper", "unknown robot 'pepper': use one of sim, sim:pepper, sim:nao"),
     ("http://1.2.3.4:9559", "unknown robot"), ("sim:romeo", "unknown simulated robot 'sim:romeo'"),
     (" sim ", "spaces around it: write 'sim'"), ("sim\n", "spaces around it"),
     ("tcp://1.2.3.4", "needs a host and a port"), ("tcp://:9559", "needs a host and a port"),
     ("tcp://1.2.3.4:port", "needs a host and a port"), ("tcp://1.2.3.4:9559/x", "needs a host and a port"),
     ("tcp://1.2.3.4:0", "(1-65535)"), ("tcp://1.2.3.4:65536", "(1-65535)")],
)
def test_invalid_specs_say_what_to_write(spec, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        check_robot_spec(spec)
    assert not documented(spec)


def test_the_pattern_names_every_simulated_robot():
    for name, profile in PROFILES.items():
        assert documented(profile.spec) and accepted(profile.spec), name
    assert documented("sim:nao") and not documented("sim:nao2") and not documented("xsim")


@settings(derandomize=True, database=None, max_examples=300, deadline=None)
@given(st.from_regex(robot_spec_pattern(), fullmatch=True))
def test_whatever_the_pattern_matches_is_taken(spec):
    assert accepted(spec), spec


@settings(derandomize=True, database=None, max_examples=300, deadline=None)
@given(st.one_of(st.text(max_size=40), st.from_regex(r"\A(sim|tcps?)[:/][ -~]{0,30}\Z"),
                 st.from_regex(robot_spec_pattern(), fullmatch=True).map(lambda s: s + "\n")))
def test_the_check_takes_exactly_what_the_pattern_matches(spec):
    """The check and the document agree on any string: near misses of both kinds included."""
    assert accepted(spec) == documented(spec), spec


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
