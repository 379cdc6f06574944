"""The services' HTTP client on the full protocol over loopback HTTP, variant against variant
in one run.

A variant is a tree, and with it the client its services and the command use: a git
revision (checked out into a temporary git worktree; `.` is this tree), optionally with a
transport under every ServiceClient made for the network, which then goes through an
`httpx.AsyncClient` on it: `+aiohttp` httpx-aiohttp's, `+httpcore` httpx's own (set by a
sitecustomize module put on the variant's path). The defaults: this tree (aiohttp's own API over
its pool); this tree with httpx's API over the same pool (httpx-aiohttp, the clients before
25 December); and this tree on httpx's own pool (httpcore).

Rounds run the variants in turn (A B C, A B C, ...), each a `trustlab experiment --transport
http` in a fresh process with its services started by its launcher, as
bench/bench_protocol.py runs them. Printed for each variant: the median protocol time (first
session created to last step written), its spread over the rounds, the whole command's
median, and its speed against the first variant's (above 1: faster): the ratio of the medians,
and the median of the rounds' own ratios (the runs of a round are minutes apart, so on a busy
machine these ratios are the steadier figure).

    .venv/bin/python bench/bench_client.py [--rounds 3] [--runs 5] [--iterations 500]
        [--variant LABEL=REV[+aiohttp|+httpcore] ...]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import tempfile
from pathlib import Path

from bench_protocol import REPO, run  # bench/ is on the path when run as a script

VARIANTS = ["aiohttp=.", "httpx+aiohttp=.+aiohttp", "httpx=.+httpcore"]

#: a variant's network transport: (module, class)
TRANSPORTS = {"aiohttp": ("httpx_aiohttp", "AiohttpTransport"), "httpcore": ("httpx", "AsyncHTTPTransport")}

#: a variant's sitecustomize: every ServiceClient made with neither a transport nor a shared
#: client (one for the network) gets the variant's transport
SITECUSTOMIZE = '''
from {module} import {cls}

from services.common.client import ServiceClient

_init = ServiceClient.__init__


def _over_transport(self, base_url, *, transport=None, http=None, **kwargs):
    if transport is None and http is None:
        transport = {cls}()
    _init(self, base_url, transport=transport, http=http, **kwargs)


ServiceClient.__init__ = _over_transport
'''


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--iterations", type=int, default=500)
    ap.add_argument("--variant", action="append", metavar="LABEL=REV[+TRANSPORT]",
                    help=f"repeatable; default {' '.join(VARIANTS)}")
    args = ap.parse_args()
    variants = [v.split("=", 1) for v in args.variant or VARIANTS]
    steps = 3 * args.runs * args.iterations
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        trees: dict[str, Path] = {".": REPO}
        setups: dict[str, tuple[Path, tuple[str, ...]]] = {}
        try:
            for label, spec in variants:
                rev, _, extra = spec.partition("+")
                if rev not in trees:
                    trees[rev] = tmp / f"tree-{rev}"
                    subprocess.run(["git", "worktree", "add", "--detach", str(trees[rev]), rev], cwd=REPO,
                                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                if extra and extra not in TRANSPORTS:
                    raise SystemExit(f"variant {label}: unknown transport +{extra} ({', '.join(TRANSPORTS)})")
                site = tmp / f"site-{extra}"
                if extra and not site.exists():
                    module, cls = TRANSPORTS[extra]
                    site.mkdir()
                    (site / "sitecustomize.py").write_text(SITECUSTOMIZE.format(module=module, cls=cls))
                setups[label] = trees[rev], (str(site),) if extra else ()
            print(f"protocol over HTTP: 3 instructors x {args.runs} runs x {args.iterations} steps = {steps} steps; "
                  f"{args.rounds} rounds of {', '.join(f'{label} ({spec})' for label, spec in variants)}", flush=True)
            times: dict[str, list[tuple[float, float]]] = {label: [] for label in setups}
            for k in range(args.rounds):
                for label, (tree, path) in setups.items():
                    times[label].append(run(tree, "http", args, tmp / f"{label}-{k}", path=path))
                print(f"round {k + 1}: " + ", ".join(f"{label} {times[label][-1][0]:.1f} s" for label in setups),
                      flush=True)
        finally:
            for rev, tree in trees.items():
                if rev != ".":
                    subprocess.run(["git", "worktree", "remove", "--force", str(tree)], cwd=REPO, check=False)
    first = next(iter(times.values()))
    for label, rows in times.items():
        protocol = [r[0] for r in rows]
        median = statistics.median(protocol)
        # each round's variants ran minutes apart: their ratio is less exposed to the machine's load
        paired = statistics.median(f[0] / r[0] for f, r in zip(first, rows))
        print(f"{label:>14}: protocol median {median:6.1f} s (spread {min(protocol):.1f}-{max(protocol):.1f} s, "
              f"{steps / median:4.0f} steps/s), whole command {statistics.median(r[1] for r in rows):6.1f} s; "
              f"speed vs the first variant: {statistics.median(f[0] for f in first) / median:.2f}x of the medians, "
              f"{paired:.2f}x the median of the rounds' ratios")


if __name__ == "__main__":
    main()
