"""How an experiment's sessions reach the services (declared here, apart, for the CLI to read
before it imports the experiment's modules)."""

from __future__ import annotations

#: over HTTP (loopback or remote), in this process through the apps (ASGI, no sockets), or in
#: this process through their core modules (no ASGI either)
TRANSPORTS = ("http", "inprocess", "core")
#: the transports whose systems live in this process, so that worker processes can share the runs
LOCAL_TRANSPORTS = ("inprocess", "core")
