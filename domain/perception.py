"""The memory's perception profiles: one registry, read wherever a profile is named.

A profile is how the memory perceives a camera image (its :class:`Pipeline`: crop, resize,
threshold, the Hopfield network's order, the energy rule and its U) and the simulated camera
that perception was made with (fields of :class:`clients.pepper.camera.CameraModel` set over
the robot's own camera; none: the model's defaults, the camera ``trustlab calibrate`` fitted).

The memory's settings (``TRUSTLAB_MEMORY_PERCEPTION``, the parts' overrides) and its OpenAPI
document, the CLI's ``--perception``, the agent (each session records the profile its memory
runs) and the simulated robot's camera (:func:`clients.pepper.profiles.camera_model`) all read
:data:`PERCEPTIONS`: adding a profile is one entry there (docs/architecture.md, "Adding a
perception profile"). Plain data: nothing here imports the memory, the robot or OpenCV.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

#: ``screen``: find the bright screen in the camera image; ``fixed``: the memory's fixed crop rows/cols
Crop = Literal["screen", "fixed"]
#: the reduction to the stored patterns' size: area-averaged, or cv2.INTER_LINEAR
Resize = Literal["area", "linear"]
#: ``flips``: unit flips to the fixed point; ``study``: the study's iterations away from the input
EnergyRule = Literal["flips", "study"]
#: a binarisation threshold 0-255 (above it: light), or Otsu's
Threshold = int | Literal["otsu"]


@dataclass(frozen=True)
class Pipeline:
    """The memory's parts of a perception: how a camera image becomes a pattern, and what its
    recall costs. The memory's settings put each part set on its own over a profile's."""

    crop: Crop
    resize: Resize
    threshold: Threshold
    order: int  #: of the Hopfield network: 3 (the study's Eq. 1-2) or 2 (its code)
    energy: EnergyRule
    #: U of the ``study`` energy rule; None: the memory's default (a profile whose rule needs none)
    energy_window: int | None = None

    def describe(self) -> str:
        """The parts in words, e.g. "a fixed crop, linear resize, threshold 125, order 2, energy `study`"."""
        crop = {"screen": "the screen found", "fixed": "a fixed crop"}[self.crop]
        threshold = "Otsu" if self.threshold == "otsu" else f"threshold {self.threshold}"
        return f"{crop}, {self.resize} resize, {threshold}, order {self.order}, energy `{self.energy}`"


@dataclass(frozen=True)
class PerceptionProfile:
    """A named perception: the memory's pipeline and the simulated camera it was made with."""

    name: str
    description: str  #: what it is for, in a few words
    pipeline: Pipeline
    #: CameraModel fields set over the simulated robot's camera (its resolution stays the robot's)
    camera: Mapping[str, Any] = field(default_factory=dict)


#: name -> profile, in the order the CLI and the documents list them
PERCEPTIONS: dict[str, PerceptionProfile] = {p.name: p for p in (
    PerceptionProfile(
        "clean", "the pipeline the memory service started with",
        Pipeline(crop="screen", resize="area", threshold="otsu", order=3, energy="flips"),
        # the camera before the study's calibration: a centred screen, strong pose jitter, fixed
        # room light, and light taken as linear in the levels (no gammas; the panel's levels
        # 28-235 of the camera's 255 at the mean gain)
        camera={"screen_fraction": 0.55, "screen_center": (0.5, 0.5), "pixel_aspect": 1.0, "max_yaw_deg": 4.0,
                "max_pitch_deg": 3.0, "max_roll_deg": 3.0, "max_scale_jitter": 0.08, "run_shift_px": 0.0,
                "run_scale_jitter": 0.0, "display_gamma": 1.0, "camera_gamma": 1.0, "panel_black": 28 / 235,
                "exposure": 235 / 255, "blur_sigma": (0.4, 1.2), "gain": (0.8, 1.1), "max_tint": 0.04,
                "offset": (-12.0, 12.0), "noise_sigma": 4.0}),
    PerceptionProfile(
        "study", "what the study's robot did (its Source/hopfield_helpers.py), with the calibrated camera",
        # U: the calibration's (trustlab/calibration/study-profile.json)
        Pipeline(crop="fixed", resize="linear", threshold=125, order=2, energy="study", energy_window=6858)),
)}
#: a profile's name, as settings, requests and answers take it (a ``Literal`` of the names above)
PerceptionName = Literal[tuple(PERCEPTIONS)]
#: the profile a memory runs when nothing names one (TRUSTLAB_MEMORY_PERCEPTION, --perception)
DEFAULT_PERCEPTION = "study"


def perception_camera(name: str | None) -> Mapping[str, Any]:
    """The camera fields of profile ``name`` (nothing for None, or for a profile this registry does
    not hold: a memory of another version films with the robot's own camera)."""
    known = PERCEPTIONS.get(name) if name is not None else None
    return known.camera if known is not None else {}
