"""The command's entry: the workers' server started from the command line, before the CLI's imports,
for an experiment over workers (and only for one)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from trustlab.launch import command_forks_workers
from trustlab.transports import forks_workers

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("args, forks", [
    (["experiment", "--transport", "core"], True),
    (["experiment", "--transport=inprocess", "--runs", "2"], True),
    (["experiment", "--runs", "2", "--transport", "core", "--workers", "3"], True),
    (["experiment", "--transport", "core", "--workers=2"], True),
    (["experiment"], False),  # over http: the services are processes of their own
    (["experiment", "--transport", "http"], False),
    (["experiment", "--transport", "core", "--workers", "1"], False),
    (["experiment", "--transport", "core", "--workers=1"], False),
    (["experiment", "--transport", "core", "--detach"], False),
    (["experiment", "--transport", "core", "--help"], False),
    (["experiment", "--transport", "core", "--workers", "many"], False),  # Typer refuses it: no server
    (["experiment", "--transport"], False),
    (["analyze", "results/x", "--transport", "core"], False),
    (["--help"], False),
    ([], False),
])
def test_the_command_line_is_read_as_the_experiment_reads_its_options(args, forks):
    assert command_forks_workers(args) is forks


def test_the_rule_is_the_experiments():
    assert forks_workers("core", None, False) and forks_workers("inprocess", 4, False)
    assert not forks_workers("core", 1, False) and not forks_workers("core", None, True)
    assert not forks_workers("http", None, False)


#: the entry's first step, then what this process has imported and which of its children is the server
ENTRY = """\
import json, os, sys
from pathlib import Path
from trustlab.launch import head_start

started = head_start(sys.argv[1:])
children = []
for task in Path(f"/proc/{os.getpid()}/task").iterdir():
    for pid in (task / "children").read_text().split():
        children.append(Path(f"/proc/{pid}/cmdline").read_bytes().decode().replace("\\0", " "))
print(json.dumps({"started": started, "children": children,
                  "cli": "trustlab.cli" in sys.modules, "typer": "typer" in sys.modules}))
"""


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="reads the children from /proc")
@pytest.mark.parametrize("transport, started", [("core", True), ("http", False)])
def test_the_server_starts_before_the_clis_imports(transport, started):
    if started and "forkserver" not in __import__("multiprocessing").get_all_start_methods():
        pytest.skip("no forkserver on this platform: the workers are spawned")
    env = os.environ | {"PYTHONPATH": str(REPO)}
    done = subprocess.run([sys.executable, "-c", ENTRY, "experiment", "--transport", transport],
                          env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    seen = json.loads(done.stdout)
    assert seen["started"] is started
    servers = [c for c in seen["children"] if "multiprocessing.forkserver" in c and "trustlab.warm" in c]
    assert len(servers) == (1 if started else 0), seen["children"]
    assert not seen["cli"] and not seen["typer"]  # before the CLI: its imports run beside the server's
