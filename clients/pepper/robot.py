"""The robot's errors and spec strings; the interface the agent drives is :class:`domain.step.Robot`.

Two implementations: :class:`clients.pepper.sim.SimulatedPepper` (``"sim"``: films the
monitor's frames, handed to it by a callable, through a camera model) and
:class:`clients.pepper.naoqi.NaoqiPepper` (``"tcp://HOST:PORT"`` / ``"tcps://HOST:PORT"``:
a real Pepper, or ``trustlab robot-sim``, over NAOqi with ``qi``);
:func:`clients.pepper.factory.make_robot` makes one from its spec. The robot only speaks
and sees; telling the screen which cell to open is the agent's job (it relays the spoken
command to the screen's ``POST /command`` as a speech recogniser would).
"""

from __future__ import annotations

import functools
import re

from domain.errors import Unavailable

NAOQI_SCHEMES = ("tcp", "tcps")
#: a NAOqi robot's host: a DNS name or IPv4 address, or an IPv6 address in brackets
_HOST = r"[A-Za-z0-9](?:[A-Za-z0-9.-]*[A-Za-z0-9])?|\[[0-9A-Fa-f]{0,4}(?::[0-9A-Fa-f]{0,4}){2,7}\]"
#: a TCP port, 1 to 65535
_PORT = r"6553[0-5]|655[0-2][0-9]|65[0-4][0-9]{2}|6[0-4][0-9]{3}|[1-5][0-9]{4}|[1-9][0-9]{0,3}"


class RobotError(Unavailable):
    """The robot could not do what was asked; the message says what and where."""


class RobotUnavailable(RobotError):
    """No robot answers at the address (not started, wrong address, or gone for good)."""


@functools.cache
def robot_spec_pattern() -> str:
    """Every robot spec :func:`check_robot_spec` takes, as a regular expression that reads the same
    in Python and in JSON Schema (an OpenAPI document's ``pattern``): ``sim``, ``sim:<profile>``
    for each of :data:`clients.pepper.profiles.PROFILES`, or ``<scheme>://HOST:PORT`` (optionally
    a ``/``) for each of :data:`NAOQI_SCHEMES`."""
    from clients.pepper.profiles import PROFILES, SIM  # OpenCV: only when a robot is named

    names = "|".join(map(re.escape, PROFILES))
    schemes = "|".join(map(re.escape, NAOQI_SCHEMES))
    # plain groups: the scheme, host and port (named ones are spelt differently in the two readings)
    return rf"^(?:{SIM}(?::(?:{names}))?|({schemes})://({_HOST}):({_PORT})/?)$"


def check_robot_spec(spec: str) -> str:
    """``spec`` normalised (``"sim"``, ``"sim:nao"``, ``"sim:pepper"`` or ``"tcp[s]://HOST:PORT"``,
    its host in lower case and no ``/`` after the port), or ValueError saying why not.

    The one check of a robot's name: the agent's requests and settings, the CLI's ``--robot`` and
    the robot factory call it, and the OpenAPI document's pattern is :func:`robot_spec_pattern`,
    which takes exactly the specs this takes.
    """
    if not isinstance(spec, str) or not spec:
        raise ValueError("robot must be 'sim' or a NAOqi URL such as tcp://192.168.1.10:9559 "
                         f"(simulated robots: {_simulated()})")
    found = re.fullmatch(robot_spec_pattern(), spec)
    if found is None:
        raise ValueError(_why_not(spec))
    scheme, host, port = found.groups()
    return spec if scheme is None else f"{scheme}://{host.lower()}:{port}"


def _simulated() -> str:
    from clients.pepper.profiles import PROFILES, SIM

    return ", ".join([SIM, *(p.spec for p in PROFILES.values())])


def _why_not(spec: str) -> str:
    """What is wrong with a spec :func:`robot_spec_pattern` does not match."""
    from clients.pepper.profiles import is_simulated

    if spec != spec.strip():
        return f"robot {spec!r} has spaces around it: write {spec.strip()!r}"
    if is_simulated(spec):
        return f"unknown simulated robot {spec!r}: use one of {_simulated()}"
    scheme, sep, _ = spec.partition("://")
    if not sep or scheme not in NAOQI_SCHEMES:
        return (f"unknown robot {spec!r}: use one of {_simulated()}, or tcp://HOST:PORT of a NAOqi robot "
                "(tcps://HOST:PORT with a user and password for NAOqi 2.9)")
    return (f"robot URL {spec!r} needs a host and a port (1-65535), and nothing after them, "
            f"e.g. {scheme}://10.0.0.5:9559")
