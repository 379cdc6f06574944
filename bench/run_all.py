"""Run every benchmark in turn (`make bench`); each prints its own figures and ratios."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

BENCHES = ["bench_hopfield.py", "bench_recall_http.py", "bench_step.py", "bench_sessions.py",
           "bench_load.py"]

if __name__ == "__main__":
    here = Path(__file__).parent
    for name in BENCHES + sys.argv[1:]:
        print(f"\n== {name}", flush=True)
        subprocess.run([sys.executable, str(here / name)], check=True)
