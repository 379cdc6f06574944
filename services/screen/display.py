"""The scene as the screen service serves it: its layout and every picture, encoded once.

``GET /frame.png`` is on the robot's hot path (every learning step films the monitor),
so the PNG of each cell and of the grid is made at start-up and then only handed out.
"""

from __future__ import annotations

from dataclasses import dataclass

from domain.imaging import encode_png
from services.common.scene import Scene
from services.screen.render import render_grid
from services.screen.schemas import SceneLayout


@dataclass(frozen=True)
class Display:
    scene: Scene
    layout: SceneLayout
    layout_json: bytes
    grid_png: bytes
    cell_pngs: tuple[bytes, ...]

    @classmethod
    def of(cls, scene: Scene) -> Display:
        layout = SceneLayout.model_validate(
            {**scene.layout(), "fingerprint": scene.fingerprint, "stored_cells": scene.stored_cells()}
        )
        return cls(
            scene=scene,
            layout=layout,
            layout_json=layout.model_dump_json().encode(),
            grid_png=encode_png(render_grid(scene.images, scene.rows, scene.cols)),
            cell_pngs=tuple(encode_png(img) for img in scene.images),
        )

    @property
    def fingerprint(self) -> str:
        return self.layout.fingerprint

    def png(self, cell: int | None) -> bytes:
        """The picture of ``cell`` full-screen, or of the grid for None."""
        return self.grid_png if cell is None else self.cell_pngs[self.scene.cell(cell).id]
