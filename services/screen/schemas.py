"""The screen service's JSON, shared by the service and :class:`~services.screen.client.ScreenClient`."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from pydantic import BaseModel, ConfigDict, Field

#: header of ``GET /frame.png`` carrying the frame number of the picture
FRAME_HEADER = "X-Frame-Number"


class CellInfo(BaseModel):
    """One cell as in layout.json: how the variant was made (``noise``, ``box``...) as extra keys."""

    model_config = ConfigDict(extra="allow")

    id: int
    kind: str = Field(description='"stored", "noisy", "occluded" (others may be added)')
    pattern: str = Field(description="the stored pattern the cell shows or degrades")

    @property
    def params(self) -> dict[str, Any]:
        return dict(self.model_extra or {})


class SceneLayout(BaseModel):
    """``GET /scene``: the scene folder's layout.json, plus what clients need to cache it."""

    rows: int
    cols: int
    cells: list[CellInfo]
    fingerprint: str = Field(description="changes whenever the scene does; also the ETag")
    stored_cells: list[int] = Field(description="ids of the cells holding a clean stored pattern")

    @property
    def n_cells(self) -> int:
        return self.rows * self.cols


class Command(BaseModel):
    """``POST /command``: what the speech recogniser heard."""

    text: str = Field(max_length=200, examples=["Open 13"])


class Frame(BaseModel):
    """What the monitor shows: ``cell`` null means the grid (nothing opened yet)."""

    cell: int | None
    frame: int = Field(description="0 for the grid at start, then +1 with every open")
    at: datetime = Field(description="when this frame was shown (UTC)")


class Health(BaseModel):
    status: str = "ok"
    service: str = "screen"
    fingerprint: str
    cells: int
