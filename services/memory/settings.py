"""Settings of the memory-energy service (environment prefix ``TRUSTLAB_MEMORY_``).

The perception profile (``TRUSTLAB_MEMORY_PERCEPTION``) sets the parts of perception at
once; each part set on its own (crop, resize, threshold, order, energy) overrides it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

from .hopfield import DEFAULT_WINDOW

PERCEPTIONS = ("clean", "study")
#: the profile a memory runs when nothing names one (TRUSTLAB_MEMORY_PERCEPTION, --perception)
DEFAULT_PERCEPTION = "study"
#: the study's fixed crop of its 640x480 camera image (its Source/hopfield_helpers.py)
STUDY_ROWS, STUDY_COLS = (232, 452), (238, 464)


@dataclass(frozen=True)
class Perception:
    """The parts of perception that run: what a profile sets, after the overrides."""

    profile: str
    crop: Literal["screen", "fixed"]  #: the found screen, or the fixed rows/cols
    resize: Literal["area", "linear"]
    threshold: int | Literal["otsu"]
    order: int
    energy: Literal["flips", "study"]
    energy_window: int  #: U of the ``study`` energy rule


#: ``clean`` is the pipeline the service has always run; ``study`` what the study's robot did
PROFILES: dict[str, dict] = {
    "clean": {"crop": "screen", "resize": "area", "threshold": "otsu", "order": 3, "energy": "flips",
              "energy_window": DEFAULT_WINDOW},
    # U: the calibration's (trustlab/calibration/study-profile.json)
    "study": {"crop": "fixed", "resize": "linear", "threshold": 125, "order": 2, "energy": "study",
              "energy_window": 5593},
}


class MemorySettings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="TRUSTLAB_MEMORY_")

    perception: Literal["clean", "study"] = Field(
        DEFAULT_PERCEPTION, description="perception profile: `clean` (the screen found, area resize, Otsu, order 3, "
                             "energy `flips`) or `study` (the study's fixed crop, linear resize, threshold 125, "
                             "order 2, energy `study`); the parts below override it one by one; `--perception` of "
                             "`up`, `serve memory`, `experiment` and `sweep` sets it")
    # int, not Literal[2, 3]: the environment gives a string, which a Literal of ints refuses
    order: int | None = Field(None, ge=2, le=3, description="order of the Hopfield network (3: the study's "
                                                            "Eq. 1-2, 2: its code); unset: the profile's")
    max_sweeps: int = Field(100, ge=1, description="sweeps allowed before a recall gives up (rule `study`: "
                                                   "max_sweeps * N iterations)")
    threshold: Annotated[int, Field(ge=0, le=255)] | Literal["otsu"] | None = Field(
        None, description="binarisation threshold (above it: light, -1) or `otsu`; unset: the profile's")
    crop: Literal["screen", "fixed"] | None = Field(
        None, description="`screen`: find the screen in camera images; `fixed`: the crop rows and columns below; "
                          "unset: the profile's")
    crop_rows: tuple[int, int] = Field(
        STUDY_ROWS, description="rows [start, end] of the fixed crop (default: the study's)")
    crop_cols: tuple[int, int] = Field(
        STUDY_COLS, description="columns [start, end] of the fixed crop (default: the study's)")
    resize: Literal["area", "linear"] | None = Field(
        None, description="reduction to 32x32: `area` or `linear` (cv2.INTER_LINEAR); unset: the profile's")
    energy: Literal["flips", "study"] | None = Field(
        None, description="energy rule: `flips` (unit flips to the fixed point) or `study` (iterations away "
                          "from the input); unset: the profile's")
    energy_window: int | None = Field(None, ge=1, description="U of the `study` energy rule: it stops after this "
                                      "many consecutive iterations away from the input; unset: the profile's")
    region: tuple[int, int, int, int] | None = Field(
        None, description="fixed region x,y,w,h of camera images, used when no screen is found")
    locate: bool = Field(True, description="find the bright screen in camera images")
    scene: Path | None = Field(None, description="scene folder whose memory/ holds the stored patterns")
    max_body_bytes: int = Field(16 * 1024 * 1024, ge=1024, description="larger request bodies get 413")

    def resolved(self) -> Perception:
        """The profile with every part that is set on its own put over it."""
        parts = dict(PROFILES[self.perception])
        for name in ("crop", "resize", "threshold", "order", "energy", "energy_window"):
            if getattr(self, name) is not None:
                parts[name] = getattr(self, name)
        return Perception(profile=self.perception, **parts)


def memory_settings(perception: str | None = None, **fields) -> MemorySettings:
    """The memory's settings from the environment and ``fields``, with ``perception`` (when
    given: a ``--perception`` flag) as the profile; parts set on their own still override it."""
    return MemorySettings(**fields, **({"perception": perception} if perception else {}))
