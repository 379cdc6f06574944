"""Settings of the memory-energy service (environment prefix ``TRUSTLAB_MEMORY_``)."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict


class MemorySettings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="TRUSTLAB_MEMORY_")

    order: Literal[2, 3] = Field(3, description="order of the Hopfield network (3: the study's Eq. 1-2)")
    max_sweeps: int = Field(100, ge=1, description="sweeps allowed before a recall gives up")
    threshold: int | None = Field(None, ge=0, le=255, description="binarisation threshold; unset: Otsu")
    region: tuple[int, int, int, int] | None = Field(
        None, description="fixed region x,y,w,h of camera images, used when no screen is found")
    locate: bool = Field(True, description="find the bright screen in camera images")
    scene: Path | None = Field(None, description="scene folder whose memory/ holds the stored patterns")
    max_body_bytes: int = Field(16 * 1024 * 1024, ge=1024, description="larger request bodies get 413")

    def preprocessing(self):
        """The images' preprocessing these settings describe (a ``preprocess.Preprocessing``)."""
        from .preprocess import Preprocessing

        return Preprocessing(threshold=self.threshold, region=self.region, locate=self.locate)
