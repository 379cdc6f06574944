"""The robot named by a spec string: ``"sim"`` (``"sim:nao"``, ``"sim:pepper"``) or a NAOqi URL."""

from __future__ import annotations

import os
from typing import Any

from clients.pepper.profiles import is_simulated, profile
from clients.pepper.robot import check_robot_spec
from clients.pepper.sim import FrameSource
from domain.step import Robot

USER_ENV = "TRUSTLAB_ROBOT_USER"
PASSWORD_ENV = "TRUSTLAB_ROBOT_PASSWORD"


def make_robot(spec: str, *, frames: FrameSource | None = None, **kw: Any) -> Robot:
    """The robot named by ``spec``; nothing connects until its first call.

    ``"sim"``, ``"sim:pepper"``, ``"sim:nao"``: a :class:`~clients.pepper.sim.SimulatedPepper`
    filming the frames ``frames`` hands it (e.g. a screen client's ``frame_png``) with the
    profile's camera (:mod:`clients.pepper.profiles`; ``camera=`` overrides it, ``where=`` may
    be passed).
    ``"tcp://HOST:PORT"`` / ``"tcps://HOST:PORT"``: a :class:`~clients.pepper.naoqi.NaoqiPepper`;
    ``user`` and ``password`` come from ``kw`` or the environment (``TRUSTLAB_ROBOT_USER``,
    ``TRUSTLAB_ROBOT_PASSWORD``); the other NaoqiPepper options pass through ``kw``.
    """
    spec = check_robot_spec(spec)
    if is_simulated(spec):
        from clients.pepper.sim import SimulatedPepper

        if frames is None:
            raise ValueError("a simulated robot needs the monitor's frames: pass frames=")
        kw.setdefault("camera", profile(spec).camera)
        return SimulatedPepper(frames, **kw)
    from clients.pepper.naoqi import NaoqiPepper

    kw.setdefault("user", os.environ.get(USER_ENV) or None)
    kw.setdefault("password", os.environ.get(PASSWORD_ENV) or None)
    return NaoqiPepper(spec, **kw)
