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

from urllib.parse import urlsplit

from domain.errors import Unavailable

NAOQI_SCHEMES = ("tcp", "tcps")


class RobotError(Unavailable):
    """The robot could not do what was asked; the message says what and where."""


class RobotUnavailable(RobotError):
    """No robot answers at the address (not started, wrong address, or gone for good)."""


def check_robot_spec(spec: str) -> str:
    """``spec`` normalised (``"sim"``, ``"sim:nao"``, ``"sim:pepper"`` or ``"tcp[s]://HOST:PORT"``),
    or ValueError saying why not.

    Lets an API validate a request's ``robot`` field before anything connects.
    """
    from clients.pepper.profiles import is_simulated, profile

    if not isinstance(spec, str) or not spec.strip():
        raise ValueError("robot must be 'sim' or a NAOqi URL such as tcp://192.168.1.10:9559 "
                         "(simulated robots: sim, sim:nao, sim:pepper)")
    spec = spec.strip()
    if is_simulated(spec):
        profile(spec)  # a known profile, else ValueError naming them
        return spec
    parts = urlsplit(spec)
    if parts.scheme not in NAOQI_SCHEMES:
        raise ValueError(
            f"unknown robot {spec!r}: use 'sim' (sim:nao, sim:pepper) or tcp://HOST:PORT "
            "(tcps://HOST:PORT with a user and password for NAOqi 2.9)"
        )
    try:
        port = parts.port
    except ValueError:
        port = None
    if not parts.hostname or port is None or (parts.path not in ("", "/")):
        raise ValueError(f"robot URL {spec!r} needs a host and a port, e.g. {parts.scheme}://10.0.0.5:9559")
    host = f"[{parts.hostname}]" if ":" in parts.hostname else parts.hostname
    return f"{parts.scheme}://{host}:{port}"
