"""Settings of the agent (environment prefix ``TRUSTLAB_AGENT_``; service URLs as in DESIGN)."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import platformdirs
from pydantic import Field, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from services.common.serve import URL_ENV, default_url

from .schemas import RobotSpec


def default_database() -> Path:
    """The agent's database when TRUSTLAB_AGENT_DB is unset: one per user, whatever the current
    folder (``~/.local/share/trustlab/agent.sqlite`` on Linux, or under ``$XDG_DATA_HOME``)."""
    return platformdirs.user_data_path("trustlab") / "agent.sqlite"


def _url(name: str):
    # read from TRUSTLAB_<NAME>_URL only (DESIGN's variable); the field name works in code
    return Field(default_url(name), validation_alias=URL_ENV[name],
                 description=f"the {name} service (env {URL_ENV[name]})")


class AgentSettings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="TRUSTLAB_AGENT_", populate_by_name=True)

    db: Path = Field(None, validate_default=True,  # unset: filled in by _default_db
                     description="SQLite file of sessions and steps; unset: agent.sqlite in the user's data "
                     "folder (~/.local/share/trustlab on Linux; `trustlab up` prints where)")
    memory_url: str = _url("memory")
    instructors_url: str = _url("instructors")
    screen_url: str = _url("screen")
    robot: RobotSpec = Field("sim", description='default robot: "sim" or "tcp://HOST:PORT" of a NAOqi robot')
    max_concurrent: int = Field(16, ge=1, description="sessions stepping at the same time")
    retry_for: float = Field(60.0, gt=0, description="seconds a session waits for a lost service")
    request_timeout: float = Field(10.0, gt=0, description="seconds one call to a service may take")
    image_format: Literal["pnm", "jpeg", "png"] = Field(
        "pnm", description="how camera images travel to the memory service: pnm (raw pixels, "
        "the cheapest to encode), jpeg (quality 95, a third of the bytes: for a slow link) or png")
    resume_on_start: bool = Field(True, description="resume the sessions found running, paused or queued at start")
    max_steps: int = Field(5_000_000, ge=1, description="most steps one request may create in all (sessions x "
                           "iterations); larger requests get 413")
    max_queued: int = Field(1000, ge=0, description="most sessions waiting for a slot; new work that would queue "
                            "more gets 503 until the queue drains")

    @field_validator("db", mode="before")
    @classmethod
    def _default_db(cls, value: object) -> object:
        return default_database() if value is None or value == "" else value
