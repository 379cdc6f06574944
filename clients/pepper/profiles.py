"""Named simulated robots: ``sim:pepper`` (plain ``sim``) and ``sim:nao``, each with its top camera.

The successor study's robots (``../shared/tcds2022/README.md``): Pepper's top camera at
640x480 (kVGA), 10 fps; Nao's at 320x240 (kQVGA), 5 fps. Both are OV5640 modules
(Pepper; NAO V5 and V6) with the same optics, 56.3 x 43.7 degrees field of view, so the
two films differ in resolution and rate: at a quarter of the pixels Nao's film of the
monitor is coarser, its recalls cost other energies than Pepper's; its exposure, focus and
noise are fitted to the Nao's own recordings (:data:`NAO_FITTED`). The frame rate bounds
how often a real robot's camera can deliver a frame; a simulated film is drawn on demand,
so it is carried for the record (and a NAOqi subscription's rate).
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass

from pydantic import TypeAdapter, ValidationError

from clients.pepper.camera import HFOV_DEG, VFOV_DEG, CameraModel
from domain.params import InvalidParams, explain
from domain.perception import perception_camera
from domain.step import draw_rng
from domain.values import whole_number

SIM = "sim"
#: the Nao's camera as ``trustlab calibrate --robot sim:nao`` fitted it to the successor study's
#: ``base`` runs (docs/calibration.md, "The Nao"): at the same distance as Pepper, a softer focus
#: at its coarser pixels, a lower exposure
NAO_FITTED = {"screen_fraction": 0.4595, "exposure": 1.004, "blur_sigma": (1.482, 1.482), "noise_sigma": 1.7,
              "run_shift_px": 1.972 / 2}  # where it stands: Pepper's fitted shift, in its half-size pixels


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


PROFILES = {
    "pepper": RobotProfile("pepper", "Pepper's top camera: 640x480 (kVGA) at 10 fps",
                           CameraModel(width=640, height=480, hfov_deg=HFOV_DEG, vfov_deg=VFOV_DEG), fps=10.0),
    "nao": RobotProfile("nao", "Nao's top camera: 320x240 (kQVGA) at 5 fps",
                        CameraModel(width=320, height=240, hfov_deg=HFOV_DEG, vfov_deg=VFOV_DEG, **NAO_FITTED),
                        fps=5.0),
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


def camera_model(fields: dict, robot: str = "sim", perception: str | None = None) -> CameraModel:
    """The simulated camera of a session, its fields checked against the model's own types
    (JSON lists become its (low, high) ranges), as the OpenAPI document declares them; the
    fields not given are those of the robot's profile (``sim:nao``'s camera, ...), with those
    of the memory's perception profile over them (:func:`domain.perception.perception_camera`:
    the ``clean`` profile's centred screen and strong jitter, none for ``study``)."""
    unknown = set(fields) - {f.name for f in dataclasses.fields(CameraModel)}
    if unknown:
        raise InvalidParams(f"unknown camera setting(s) {sorted(unknown)}; CameraModel has "
                            f"{[f.name for f in dataclasses.fields(CameraModel)]}")
    try:  # strict as the request is, and as JSON (lists are the ranges' pairs); 5.0 is an integer there too
        given = _CAMERA.validate_json(json.dumps({k: whole_number(v) for k, v in fields.items()}), strict=True)
    except ValidationError as exc:
        raise InvalidParams(explain(exc, CameraModel, fields)) from exc
    if not is_simulated(robot):
        return given
    base = dataclasses.replace(profile(robot).camera, **perception_camera(perception))
    return dataclasses.replace(base, **{k: getattr(given, k) for k in fields})


_CAMERA = TypeAdapter(CameraModel)


def run_camera(fields: dict, robot: str, perception: str | None, seed: int) -> CameraModel:
    """A simulated robot's camera in one run's room: :func:`camera_model`, its lighting drawn
    once from the seed tree of ``seed`` (:meth:`CameraModel.for_run`)."""
    return camera_model(fields, robot, perception).for_run(draw_rng(seed, 0, "lighting"))
