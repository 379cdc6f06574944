"""Settings of the memory-energy service (environment prefix ``TRUSTLAB_MEMORY_``).

The perception profile (``TRUSTLAB_MEMORY_PERCEPTION``, one of :data:`domain.perception.PERCEPTIONS`)
sets the parts of perception at once; each part set on its own (crop, resize, threshold, order,
energy, energy_window) overrides it.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

from domain.perception import DEFAULT_PERCEPTION, PERCEPTIONS, Crop, EnergyRule, PerceptionName, Pipeline, Resize

from .hopfield import DEFAULT_WINDOW

#: the study's fixed crop of its 640x480 camera image (its Source/hopfield_helpers.py)
STUDY_ROWS, STUDY_COLS = (232, 452), (238, 464)


def _profiles_text() -> str:
    return " or ".join(f"`{p.name}` ({p.pipeline.describe()})" for p in PERCEPTIONS.values())


class MemorySettings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="TRUSTLAB_MEMORY_")

    perception: PerceptionName = Field(
        DEFAULT_PERCEPTION, description=f"perception profile: {_profiles_text()}; the parts below override it one "
                                        "by one; `--perception` of `up`, `serve memory`, `experiment` and `sweep` "
                                        "sets it")
    # int, not Literal[2, 3]: the environment gives a string, which a Literal of ints refuses
    order: int | None = Field(None, ge=2, le=3, description="order of the Hopfield network (3: the study's "
                                                            "Eq. 1-2, 2: its code); unset: the profile's")
    max_sweeps: int = Field(100, ge=1, description="sweeps allowed before a recall gives up (rule `study`: "
                                                   "max_sweeps * N iterations)")
    threshold: Annotated[int, Field(ge=0, le=255)] | Literal["otsu"] | None = Field(
        None, description="binarisation threshold (above it: light, -1) or `otsu`; unset: the profile's")
    crop: Crop | None = Field(
        None, description="`screen`: find the screen in camera images; `fixed`: the crop rows and columns below; "
                          "unset: the profile's")
    crop_rows: tuple[int, int] = Field(
        STUDY_ROWS, description="rows [start, end] of the fixed crop (default: the study's)")
    crop_cols: tuple[int, int] = Field(
        STUDY_COLS, description="columns [start, end] of the fixed crop (default: the study's)")
    resize: Resize | None = Field(
        None, description="reduction to 32x32: `area` or `linear` (cv2.INTER_LINEAR); unset: the profile's")
    energy: EnergyRule | None = Field(
        None, description="energy rule: `flips` (unit flips to the fixed point) or `study` (iterations away "
                          "from the input); unset: the profile's")
    energy_window: int | None = Field(None, ge=1, description="U of the `study` energy rule: it stops after this "
                                      "many consecutive iterations away from the input; unset: the profile's")
    region: tuple[int, int, int, int] | None = Field(
        None, description="fixed region x,y,w,h of camera images, used when no screen is found")
    locate: bool = Field(True, description="find the bright screen in camera images")
    scene: Path | None = Field(None, description="scene folder whose memory/ holds the stored patterns")
    max_body_bytes: int = Field(16 * 1024 * 1024, ge=1024, description="larger request bodies get 413")

    def resolved(self) -> Pipeline:
        """The profile's pipeline with every part that is set on its own put over it (and U, when
        neither sets it, the memory's default)."""
        parts = {f.name: getattr(self, f.name) for f in dataclasses.fields(Pipeline)}
        pipeline = dataclasses.replace(PERCEPTIONS[self.perception].pipeline,
                                       **{name: value for name, value in parts.items() if value is not None})
        return pipeline if pipeline.energy_window else dataclasses.replace(pipeline, energy_window=DEFAULT_WINDOW)


def memory_settings(perception: str | None = None, **fields) -> MemorySettings:
    """The memory's settings from the environment and ``fields``, with ``perception`` (when
    given: a ``--perception`` flag) as the profile; parts set on their own still override it."""
    return MemorySettings(**fields, **({"perception": perception} if perception else {}))
