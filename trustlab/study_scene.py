"""The study's own scene as a scene folder: ``trustlab scene import-study PATH``.

PATH is a clone of the study's repository (or ``../shared/icdl2021``); its ``Assets/``
holds the five stored patterns (``memory_patterns/1..5.png``: cart, globe, wifi, web,
person) and the twenty images the monitor showed (``monitor_patterns/0..19.png``). For
cell ``c`` the study's monitor showed ``monitor_patterns/<ORDER[c]>.png`` alone, full
screen; the cells' kinds are the study's (:data:`~trustlab.analysis.study.STUDY_CELL_KINDS`)
and :data:`CELL_PATTERNS` says which icon each cell shows.

The images are read from PATH and written, as gray, into the scene folder the user names
(by default under ``results/``): the project never ships them. The folder is DESIGN's
(``memory/<name>.png``, ``cells/<id>.png``, ``layout.json``), so ``--scene`` takes it
wherever it takes a scene. Each cell's layout entry also names the study's file it came
from (``image``), and a noisy cell its ``level`` (light, heavy).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from domain.imaging import ImageError, decode_image
from services.common.scene import SCENE_MAX_PIXELS, SCENE_MAX_SIDE, Cell, Scene, SceneError, save_scene
from trustlab.analysis.study import STUDY_CELL_KINDS, STUDY_COLS, STUDY_ROWS

#: where the scene is written when no --out is given (relative to the working directory)
DEFAULT_OUT = Path("results") / "study-scene"
#: the study's stored patterns: memory_patterns/<number>.png -> the name stored here
PATTERN_NAMES = {1: "cart", 2: "globe", 3: "wifi", 4: "web", 5: "person"}
#: the grid's order: cell c (row by row) showed monitor_patterns/<ORDER[c]>.png
ORDER = (0, 1, 12, 17, 15, 10, 16, 6, 7, 4, 14, 3, 11, 2, 8, 19, 18, 5, 13, 9)
#: the icon each cell shows (clean, noisy or occluded)
CELL_PATTERNS = (
    "cart", "globe", "wifi", "wifi", "cart",
    "cart", "globe", "globe", "wifi", "person",
    "person", "web", "globe", "wifi", "web",
    "person", "web", "cart", "web", "person",
)  # fmt: skip
#: the study's scene as it is in this project's terms: a cell's category -> (kind, level)
_KINDS = {"stored": ("stored", None), "light-noise": ("noisy", "light"), "heavy-noise": ("noisy", "heavy"),
          "occluded": ("occluded", None)}
_MAX_FILE_BYTES = 64 * 1024 * 1024


def assets_dir(path: str | Path) -> Path:
    """The ``Assets/`` folder of PATH (PATH itself when it is that folder); SceneError if absent."""
    root = Path(path)
    if not root.is_dir():
        raise SceneError(f"{root}: no such folder (expected a clone of the study's repository, "
                         "or ../shared/icdl2021)")
    if (root / "memory_patterns").is_dir() or (root / "monitor_patterns").is_dir():
        return root
    assets = root / "Assets"
    if not assets.is_dir():
        raise SceneError(f"{root}: missing Assets/ (the study's images: Assets/memory_patterns/1..5.png, "
                         "Assets/monitor_patterns/0..19.png)")
    return assets


def study_files(assets: Path) -> tuple[dict[str, Path], list[Path]]:
    """The stored patterns' files (name -> file, in memory order) and the cells' files (by cell)."""
    memory = {PATTERN_NAMES[k]: assets / "memory_patterns" / f"{k}.png" for k in sorted(PATTERN_NAMES)}
    cells = [assets / "monitor_patterns" / f"{p}.png" for p in ORDER]
    return dict(sorted(memory.items())), cells  # scene folders load memory/ sorted by name


def study_scene(path: str | Path) -> Scene:
    """The study's scene from PATH's ``Assets/``; SceneError naming every file missing there,
    or a file that cannot be read, or a clean cell whose image is not its stored pattern."""
    assets = assets_dir(path)
    memory_files, cell_files = study_files(assets)
    missing = []
    for folder, files in (("memory_patterns", memory_files.values()), ("monitor_patterns", cell_files)):
        if not (assets / folder).is_dir():
            missing.append(f"{(assets / folder).relative_to(assets.parent)}/")
        else:
            missing += [str(f.relative_to(assets.parent)) for f in sorted(set(files), key=_number) if not f.is_file()]
    if missing:
        raise SceneError(f"{assets.parent}: missing {', '.join(missing)} (the study's images: "
                         "Assets/memory_patterns/1..5.png, Assets/monitor_patterns/0..19.png)")
    memory = {name: _read(file) for name, file in memory_files.items()}
    images = [_read(file) for file in cell_files]
    cells = []
    for i, (category, pattern) in enumerate(zip(STUDY_CELL_KINDS, CELL_PATTERNS)):
        kind, level = _KINDS[category]
        params = {"image": f"monitor_patterns/{ORDER[i]}.png"} | ({"level": level} if level else {})
        cells.append(Cell(i, kind, pattern, params))
        if kind == "stored" and not np.array_equal(images[i], memory[pattern]):
            raise SceneError(f"{cell_files[i]}: cell {i} should show the stored {pattern} "
                             f"({memory_files[pattern].relative_to(assets)}) and does not: "
                             "not the study's images")
    return Scene(STUDY_ROWS, STUDY_COLS, cells, memory, images)


def import_study(path: str | Path, out: str | Path = DEFAULT_OUT) -> Scene:
    """Write the study's scene from PATH as a scene folder at ``out`` (new or empty); returns it."""
    scene = study_scene(path)
    save_scene(scene, out)
    return scene


def _number(file: Path) -> int:
    return int(file.stem)


def _read(file: Path) -> np.ndarray:
    """A gray image of the study's (as the study read them: cv2's gray, alpha ignored)."""
    try:
        size = file.stat().st_size
        if size > _MAX_FILE_BYTES:
            raise SceneError(f"{file}: file too large ({size} bytes; limit {_MAX_FILE_BYTES})")
        return decode_image(file.read_bytes(), grayscale=True, max_side=SCENE_MAX_SIDE, max_pixels=SCENE_MAX_PIXELS)
    except OSError as exc:
        raise SceneError(f"{file}: unreadable ({exc.strerror or exc})") from None
    except ImageError as exc:
        raise SceneError(f"{file}: {exc.message}") from None
