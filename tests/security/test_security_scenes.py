"""Hostile scene folders: path tricks, symlinks out of the folder, special files, huge files.

(tests/common/test_scene.py covers the broken and inconsistent ones: missing cells, ids
out of range or repeated, bad JSON, decompression bombs in memory/.) Each is refused with
a SceneError naming the file, and a service given such a folder does not start half-loaded.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

import pytest
from servers import edit_layout, free_port

from services.common.http import status_of
from services.common.scene import SceneError, default_scene, load_scene

JPEG_BOMB = (b"\xff\xd8\xff\xe0\x00\x10JFIF\x00\x01\x01\x00\x00\x01\x00\x01\x00\x00"
             b"\xff\xc0\x00\x11\x08\xea\x60\xea\x60\x03\x01\x22\x00\x02\x11\x01\x03\x11\x01")


@pytest.fixture
def folder(scene_folder):
    return scene_folder


def outside_image(folder):
    """A valid image outside the scene folder (what a symlink could smuggle in)."""
    target = folder.parent / "elsewhere.png"
    shutil.copy(folder / "cells" / "0.png", target)
    return target


def sparse(path, size):
    with open(path, "wb") as f:
        f.truncate(size)


@pytest.mark.parametrize("breakage, words", [
    (lambda f: edit_layout(f, lambda d: d["cells"][3].update(pattern="../memory/wheel")),
     "cell 3 names unknown pattern '../memory/wheel'"),
    (lambda f: edit_layout(f, lambda d: d["cells"][3].update(pattern="/etc/passwd")),
     "cell 3 names unknown pattern '/etc/passwd'"),
    (lambda f: ((f / "cells" / "3.png").unlink(), (f / "cells" / "3.png").symlink_to(outside_image(f))),
     "cells/3.png: points outside the scene folder"),
    (lambda f: ((f / "memory" / "wheel.png").unlink(), (f / "memory" / "wheel.png").symlink_to("/etc/hostname")),
     "memory/wheel.png: points outside the scene folder"),
    (lambda f: (shutil.move(f / "cells", f.parent / "cells-elsewhere"), (f / "cells").symlink_to(f.parent / "cells-elsewhere")),
     "cells/0.png: points outside the scene folder"),
    (lambda f: ((f / "layout.json").rename(f.parent / "layout.json"), (f / "layout.json").symlink_to(f.parent / "layout.json")),
     "layout.json: points outside the scene folder"),
    (lambda f: ((f / "cells" / "3.png").unlink(), os.mkfifo(f / "cells" / "3.png")), "cells/3.png: not a regular file"),
    (lambda f: (f / "cells" / "5.png").write_bytes(JPEG_BOMB), "cells/5.png: image too large: 60000x60000"),
    (lambda f: sparse(f / "cells" / "6.png", 65 * 1024 * 1024), "cells/6.png: file too large"),
    (lambda f: sparse(f / "layout.json", 2 * 1024 * 1024), "layout.json: file too large"),
    (lambda f: edit_layout(f, lambda d: d.update(rows=100_000, cols=100_000)), "grid needs 10000000000 cells"),
    (lambda f: edit_layout(f, lambda d: d["cells"][0].update(id=True)), "cells[0] needs an integer id, got True"),
    (lambda f: edit_layout(f, lambda d: d["cells"][0].update(id=-1)), "cell id -1 out of range"),
    (lambda f: edit_layout(f, lambda d: d.update(cells={"0": {}})), "cells must be a list"),
], ids=lambda v: v if isinstance(v, str) else "")
def test_hostile_folders_are_refused_by_name(folder, breakage, words):
    breakage(folder)
    with pytest.raises(SceneError) as info:
        load_scene(folder)
    assert words in info.value.message and str(folder) in info.value.message, info.value.message
    assert status_of(info.value) == 422


def test_a_symlink_inside_the_folder_is_fine(folder):
    (folder / "cells" / "3.png").unlink()
    (folder / "cells" / "3.png").symlink_to(folder / "cells" / "0.png")
    assert load_scene(folder).images[3].shape == load_scene(folder).images[0].shape


@pytest.mark.parametrize("service", ["screen", "memory"])
def test_a_service_given_a_hostile_folder_does_not_start(folder, service):
    (folder / "cells" / "3.png").unlink()
    (folder / "cells" / "3.png").symlink_to(outside_image(folder))
    run = subprocess.run([sys.executable, "-m", "trustlab", "serve", service, "--port", str(free_port()),
                          "--log-level", "warning"], capture_output=True, text=True, timeout=120,
                         env=os.environ | {f"TRUSTLAB_{service.upper()}_SCENE": str(folder)})
    assert run.returncode != 0
    assert "cells/3.png: points outside the scene folder" in run.stdout + run.stderr


async def test_a_memory_set_with_one_bad_image_leaves_the_stored_set_as_it_was():
    import base64

    from servers import inprocess_client

    from domain.imaging import encode_png
    from services.memory.app import create_app

    good = base64.b64encode(encode_png(default_scene().memory["house"])).decode()
    bomb = base64.b64encode(bytes.fromhex("89504e470d0a1a0a0000000d49484452000100000001000008000000003a7e9b55")).decode()
    async with inprocess_client(create_app()) as http:
        before = (await http.get("/memories")).json()
        r = await http.put("/memories", json={"patterns": [{"name": "house", "image_png_b64": good},
                                                            {"name": "bomb", "image_png_b64": bomb}]})
        assert r.status_code == 413 and "image too large: 65536x65536" in r.json()["detail"]
        assert (await http.get("/memories")).json() == before
