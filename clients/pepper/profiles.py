"""Named simulated robots: ``sim:pepper`` (plain ``sim``) and ``sim:nao``, each with its top camera.

The successor study's robots (``../shared/tcds2022/README.md``): Pepper's top camera at
640x480 (kVGA), 10 fps; Nao's at 320x240 (kQVGA), 5 fps. Both are OV5640 modules
(Pepper; NAO V5 and V6) with the same optics, 56.3 x 43.7 degrees field of view, so the
two films differ in resolution and rate: at a quarter of the pixels Nao's film of the
monitor is coarser, its recalls cost other energies than Pepper's. The frame rate bounds
how often a real robot's camera can deliver a frame; a simulated film is drawn on demand,
so it is carried for the record (and a NAOqi subscription's rate).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

from clients.pepper.camera import HFOV_DEG, VFOV_DEG, CameraModel

SIM = "sim"


@dataclass(frozen=True)
class RobotProfile:
    """A simulated robot: its name, its top camera's model and frame rate."""

    name: str
    description: str
    camera: CameraModel
    fps: float

    @property
    def spec(self) -> str:
        return f"{SIM}:{self.name}"

    def camera_with(self, **fields: Any) -> CameraModel:
        """The profile's camera with some fields changed (e.g. a calibrated profile's)."""
        return replace(self.camera, **fields)


PROFILES = {
    "pepper": RobotProfile("pepper", "Pepper's top camera: 640x480 (kVGA) at 10 fps",
                           CameraModel(width=640, height=480, hfov_deg=HFOV_DEG, vfov_deg=VFOV_DEG), fps=10.0),
    "nao": RobotProfile("nao", "Nao's top camera: 320x240 (kQVGA) at 5 fps",
                        CameraModel(width=320, height=240, hfov_deg=HFOV_DEG, vfov_deg=VFOV_DEG), fps=5.0),
}
#: what plain ``sim`` is
DEFAULT_PROFILE = "pepper"


def is_simulated(spec: str) -> bool:
    """``spec`` names a simulated robot (``sim`` or ``sim:<profile>``)."""
    return spec == SIM or spec.startswith(SIM + ":")


def profile(spec: str) -> RobotProfile:
    """The profile of a simulated robot's spec (``sim`` is Pepper); ValueError naming the choices."""
    if spec == SIM:
        return PROFILES[DEFAULT_PROFILE]
    name = spec.partition(":")[2] if spec.startswith(SIM + ":") else ""
    if name not in PROFILES:
        raise ValueError(f"unknown simulated robot {spec!r}: use 'sim' or one of "
                         f"{', '.join(p.spec for p in PROFILES.values())}")
    return PROFILES[name]
