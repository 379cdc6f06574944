"""Child processes started warm, and without the command's script run again in each.

Where the platform can fork (POSIX), the experiment's workers are forked from a server
(multiprocessing's ``forkserver``) that has imported once what every one of them needs
(:mod:`trustlab.warm`: the modules, the compiled kernels, the built-in scene), so that each child
starts in milliseconds rather than the second and a half of a fresh interpreter's imports; more
workers than cores then cost little (docs/performance.md). The server keeps the environment of
the moment it started, the first time a process of TrustLab started a child: a child takes on
its starter's (:class:`Surroundings`).

Elsewhere children are spawned. A spawned child imports the parent's ``__main__`` before it
runs its target: for a module run with ``python -m`` multiprocessing skips a package's
``__main__`` module, but a script (which has no ``__spec__``) it runs again in every child: a
user's script that runs an experiment, or one that imports the CLI (``from trustlab.cli import
app``, ~0.3 s of imports; the console script imports only its entry, trustlab/launch.py).
:func:`spawning` prevents it. The targets handed to children here live in TrustLab's own
modules and need nothing of ``__main__``.
"""

from __future__ import annotations

import contextlib
import importlib.machinery
import multiprocessing
import multiprocessing.forkserver
import os
import signal
import sys
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from multiprocessing.context import BaseContext

#: what ``__main__`` is taken to be while children start: a package's ``__main__``, which a
#: spawned child does not import again
AS_MAIN = "trustlab.__main__"
#: what the server that children are forked from imports before it forks the first
PRELOAD = ["trustlab.warm"]


def warm_context() -> BaseContext:
    """The context to start children in: forked from the preloaded server where there is one,
    else spawned (each child imports what it needs itself)."""
    if warm_children():
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(PRELOAD)  # (no effect once the server runs: it is this list)
        return context
    return multiprocessing.get_context("spawn")


def start_warm_server() -> None:
    """Start the server now, if there is one to start, and return: its imports go on beside the
    caller's, and its first child waits only for what is left of them."""
    if warm_children():
        warm_context()  # (which sets what the server preloads, before it starts)
        with sigint_ignored():  # (children take on the server's handling, which it takes on from here)
            multiprocessing.forkserver.ensure_running()


def warm_children() -> bool:
    """Whether children start warm here (forked from the preloaded server): cheap to start."""
    return "forkserver" in multiprocessing.get_all_start_methods()


def end_at_once() -> None:
    """End this process now, its output flushed, without the interpreter's teardown (which frees
    every module and object it imported one by one: a few tenths of a second with matplotlib or
    the kernels loaded) while its starter waits for its end. For a child whose work is done; it
    ends with status 0."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(0)


@dataclass(frozen=True)
class Surroundings:
    """The environment of the process that starts a child, for the child to take on: one forked
    from the server has the server's, that of when it started (multiprocessing hands a child its
    starter's working directory, not its variables)."""

    env: dict[str, str]

    @classmethod
    def here(cls) -> Surroundings:
        return cls(dict(os.environ))

    def enter(self) -> None:
        """Take these on, and leave Ctrl-C to the starter (which tells its children to stop)."""
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        if os.environ != self.env:
            os.environ.clear()
            os.environ.update(self.env)


@contextlib.contextmanager
def sigint_ignored() -> Iterator[None]:
    """Ctrl-C ignored in the processes started inside this block (an ignored signal stays ignored
    across a fork and an exec): the starter answers it, and tells its children. Only the main
    thread may set a handler; elsewhere this does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


@contextlib.contextmanager
def spawning() -> Iterator[None]:
    """Start the children inside this block: the console script is not run again in spawned ones."""
    main = sys.modules.get("__main__")
    if main is None or getattr(main, "__spec__", None) is not None:
        yield  # run as a module (``python -m``) or embedded: multiprocessing's own rule holds
        return
    main.__spec__ = importlib.machinery.ModuleSpec(AS_MAIN, None)
    try:
        yield
    finally:
        main.__spec__ = None
