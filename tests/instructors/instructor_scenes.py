"""Scenes for the instructor tests: the default one and a changed one."""

from dataclasses import replace

from services.common.scene import Scene, default_scene
from services.screen.display import Display
from services.screen.schemas import SceneLayout

DEFAULT = default_scene()
STORED = {0, 1, 9, 11, 13}


def rotated_scene(shift: int) -> Scene:
    """The default scene with every cell moved ``shift`` places on (its stored cells too)."""
    n = DEFAULT.n_cells
    source = [(i - shift) % n for i in range(n)]
    cells = [replace(DEFAULT.cells[old], id=new) for new, old in enumerate(source)]
    return Scene(DEFAULT.rows, DEFAULT.cols, cells, dict(DEFAULT.memory), [DEFAULT.images[old] for old in source])


def layout_of(scene: Scene) -> SceneLayout:
    return Display.of(scene).layout
