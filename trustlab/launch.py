"""The `trustlab` command's entry: the workers' server started before the CLI's own imports.

An experiment over worker processes (``--transport core`` or ``inprocess``) forks its workers
from a server that first imports the core, loads the memory's kernels and draws the built-in
scene (trustlab/spawning.py). Started here, from the command line as given, the server does
that beside the CLI's imports (typer, pydantic, the domain's declarations) instead of after
them, on the core they leave idle. It is a head start only: ``trustlab experiment`` starts the
server itself from the options as Typer read them (``transports.forks_workers``, the one rule), and a
server started for a command line that then fails ends when it finds the command gone (once its
preload is done).

This module imports only what reading the command line takes.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from trustlab.transports import forks_workers


def command_forks_workers(args: Sequence[str]) -> bool:
    """:func:`forks_workers` for a command line (without the program's name), read as Typer would
    read its options; any doubt (``--help``, a value that is not a number) answers no."""
    if not args or args[0] != "experiment":
        return False
    options: dict[str, str] = {}
    rest = iter(args[1:])
    for arg in rest:
        if arg == "--":
            break
        name, given, value = arg.partition("=")
        if name in ("--transport", "--workers"):
            options[name] = value if given else next(rest, "")
        elif arg == "--help":
            return False
    workers = options.get("--workers")
    if workers is not None and not workers.isdigit():
        return False
    return forks_workers(options.get("--transport", "http"), int(workers) if workers else None,
                         "--detach" in args[1:])


def head_start(args: Sequence[str]) -> bool:
    """Start the workers' server now if the command line ``args`` will fork its workers from it."""
    if not command_forks_workers(args):
        return False
    from trustlab.spawning import start_warm_server

    start_warm_server()
    return True


def main() -> None:
    """The `trustlab` command."""
    head_start(sys.argv[1:])
    from trustlab.cli import app

    app()
