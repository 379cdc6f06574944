"""What the server that TrustLab's children are forked from imports once (trustlab/spawning.py):
the experiment's worker and the core with their modules, the memory's compiled kernels loaded,
the built-in scene drawn; each child forked from it has them from its first instruction."""

from __future__ import annotations

import atexit
import logging
import sys

import cv2

import trustlab.core  # noqa: F401 - imported for the children
import trustlab.workers  # noqa: F401
from trustlab.spawning import end_at_once

cv2.setNumThreads(1)  # a child, a core (and no pool of threads in the server, which a fork would not carry)


def _warm_up() -> None:
    from services.common.scene import default_scene
    from services.memory.bank import MemoryBank
    from services.memory.settings import MemorySettings

    MemoryBank.from_settings(default_scene(), MemorySettings()).warm_up()


def _in_the_server() -> bool:
    """Whether this process is the server (which imports this module to preload it; a test or a
    tool importing it is not, and must exit with its own status)."""
    return any("from multiprocessing.forkserver import main" in arg for arg in sys.orig_argv)


if _in_the_server():
    # its end, once its starter has gone, without the teardown of all it imported, which would hold
    # the starter's output open half a second longer (for a pipe's or a terminal's reader that waits
    # for its end); its children end at once anyway (``os._exit``)
    atexit.register(end_at_once)
try:
    _warm_up()
except Exception:  # noqa: BLE001 - a child that needs it meets the same problem, and reports it
    logging.getLogger("trustlab.warm").debug("warming up failed", exc_info=True)
