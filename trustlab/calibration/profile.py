"""A calibrated profile file: the simulated camera's fields and the memory's settings.

``trustlab calibrate`` writes one; ``trustlab experiment --camera FILE`` loads one (a plain
JSON object of camera fields loads too). The file shipped beside this module is the
calibration the defaults were set from (``CameraModel``'s fields and the ``study``
perception's U); a test keeps the two the same.

    {"camera": {CameraModel fields}, "memory": {"perception": "study", "energy_window": U},
     "calibration": {"seed": .., "trials": .., "objective": .., "statistics": {..}, "targets": {..}}}
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from domain.errors import Invalid

#: the profile the defaults were calibrated to (``trustlab calibrate --seed 0``)
SHIPPED = Path(__file__).with_name("study-profile.json")
#: the memory settings a profile may set (others are the service's own business)
MEMORY_KEYS = ("perception", "energy_window")


class ProfileError(Invalid, ValueError):
    """A profile file that cannot be read or holds what no camera or memory takes."""


@dataclass(frozen=True)
class Profile:
    camera: dict[str, Any]
    memory: dict[str, Any] = field(default_factory=dict)
    calibration: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        from clients.pepper.profiles import camera_model

        try:
            camera_model(self.camera)
        except ValueError as exc:
            raise ProfileError(str(exc)) from None
        unknown = set(self.memory) - set(MEMORY_KEYS)
        if unknown:
            raise ProfileError(f"unknown memory setting(s) {sorted(unknown)}; a profile sets {list(MEMORY_KEYS)}")

    def memory_env(self) -> dict[str, str]:
        """The memory service's environment for this profile (TRUSTLAB_MEMORY_*)."""
        return {f"TRUSTLAB_MEMORY_{k.upper()}": str(v) for k, v in self.memory.items()}

    def to_dict(self) -> dict[str, Any]:
        return {"camera": self.camera, "memory": self.memory, "calibration": self.calibration}

    def save(self, path: Path) -> None:
        path.write_text(json.dumps(self.to_dict(), indent=2) + "\n")

    @classmethod
    def load(cls, path: Path) -> Profile:
        try:
            data = json.loads(Path(path).read_text())
        except (OSError, ValueError) as exc:
            raise ProfileError(f"{path}: cannot read a profile: {exc}") from None
        if not isinstance(data, dict):
            raise ProfileError(f"{path}: a profile is a JSON object")
        if "camera" not in data:  # a plain object of camera fields
            data = {"camera": data}
        extra = set(data) - {"camera", "memory", "calibration"}
        if extra:
            raise ProfileError(f"{path}: unknown key(s) {sorted(extra)}; a profile has camera, memory, calibration")
        try:
            return cls(dict(data["camera"]), dict(data.get("memory") or {}), dict(data.get("calibration") or {}))
        except ProfileError as exc:
            raise ProfileError(f"{path}: {exc}") from None
        except (TypeError, ValueError) as exc:
            raise ProfileError(f"{path}: {exc}") from None
