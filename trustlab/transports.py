"""How an experiment's sessions reach the services (declared here, apart, for the CLI to read
before it imports the experiment's modules)."""

from __future__ import annotations

#: over HTTP (loopback or remote), in this process through the apps (ASGI, no sockets), or in
#: this process through their core modules (no ASGI either)
TRANSPORTS = ("http", "inprocess", "core")
#: the transports whose systems live in this process, so that worker processes can share the runs
LOCAL_TRANSPORTS = ("inprocess", "core")


def forks_workers(transport: str, workers: int | None, detach: bool) -> bool:
    """Whether ``trustlab experiment`` with these options runs in worker processes forked from the
    server of trustlab/spawning.py (a local transport, not ``--workers 1``, not ``--detach``): then
    it starts the server (and the command's entry, trustlab/launch.py, before the CLI's imports)."""
    return transport in LOCAL_TRANSPORTS and workers != 1 and not detach
