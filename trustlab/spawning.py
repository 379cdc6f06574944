"""Child processes started by spawning, without the command's script run again in each.

A spawned child imports the parent's ``__main__`` before it runs its target: for a module run
with ``python -m`` multiprocessing skips a package's ``__main__`` module, but for the console
script (``.venv/bin/trustlab``, which has no ``__spec__``) it runs the script again in every
child, and with it the whole CLI (~0.3 s of imports, docs/performance.md). The targets handed to
children here live in TrustLab's own modules and need nothing of ``__main__``.
"""

from __future__ import annotations

import contextlib
import importlib.machinery
import sys
from collections.abc import Iterator

#: what ``__main__`` is taken to be while children start: a package's ``__main__``, which a
#: spawned child does not import again
AS_MAIN = "trustlab.__main__"


@contextlib.contextmanager
def spawning() -> Iterator[None]:
    """Start the children inside this block: the console script is not run again in them."""
    main = sys.modules.get("__main__")
    if main is None or getattr(main, "__spec__", None) is not None:
        yield  # run as a module (``python -m``) or embedded: multiprocessing's own rule holds
        return
    main.__spec__ = importlib.machinery.ModuleSpec(AS_MAIN, None)
    try:
        yield
    finally:
        main.__spec__ = None
