"""The screen service's settings (environment prefix ``TRUSTLAB_SCREEN_``)."""

from __future__ import annotations

from pathlib import Path

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict


class ScreenSettings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="TRUSTLAB_SCREEN_", extra="ignore")

    scene: Path | None = Field(
        default=None,
        description="scene folder (memory/, cells/, layout.json) to show; the built-in scene when unset",
    )
    max_body_bytes: int = Field(
        default=4096, ge=64, description="largest request body accepted (voice commands are short)"
    )
