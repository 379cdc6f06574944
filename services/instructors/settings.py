"""The instructor service's settings (environment prefix ``TRUSTLAB_INSTRUCTORS_``).

The screen service is found like every client finds it, through ``TRUSTLAB_SCREEN_URL``
(``TRUSTLAB_INSTRUCTORS_SCREEN_URL`` also works, for this service alone).
"""

from __future__ import annotations

from pathlib import Path

import platformdirs
from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from services.common.serve import URL_ENV, default_url


class InstructorSettings(BaseSettings):
    model_config = SettingsConfigDict(
        env_prefix="TRUSTLAB_INSTRUCTORS_", extra="ignore", populate_by_name=True
    )

    screen_url: str = Field(
        default=default_url("screen"),
        validation_alias=URL_ENV["screen"],
        description="where the screen service answers (env TRUSTLAB_SCREEN_URL)",
    )
    screen_timeout: float = Field(default=5.0, gt=0, description="seconds to wait for the screen service")
    scene_ttl: float = Field(
        default=1.0, ge=0, description="seconds the scene is trusted before it is revalidated (ETag)"
    )
    human_timeout: float = Field(
        default=60.0, gt=0, description="seconds a human suggestion waits for a click in the console"
    )
    memory_url: str = Field(
        default=default_url("memory"),
        validation_alias=URL_ENV["memory"],
        description="where the memory service answers, for the caregivers' recalls (env TRUSTLAB_MEMORY_URL)",
    )
    caregiver_db: Path = Field(
        None, validate_default=True,  # unset: filled in by _default_caregiver_db
        description="SQLite file of the caregivers' sessions and steps (a restart rebuilds them from it); unset: "
        "caregivers.sqlite in the user's data folder (~/.local/share/trustlab on Linux)",
    )
    trust_file: Path | None = Field(
        default=None, description="the trust component the trust and theory-of-mind caregivers start from when "
        "a session gives none: a Q matrix (.npy) or a run record of this system (run_<k>.json)",
    )
    seed: int | None = Field(
        default=None, ge=0, description="seed of the unseeded advice's generator (fresh entropy when unset)"
    )

    @field_validator("caregiver_db", mode="before")
    @classmethod
    def _default_caregiver_db(cls, value: object) -> object:
        return platformdirs.user_data_path("trustlab") / "caregivers.sqlite" if value in (None, "") else value
