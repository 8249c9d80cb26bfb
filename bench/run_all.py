"""Run every benchmark in this folder (``make bench``); each writes bench/results/<name>.json.

Benchmarks measure accuracy against the exact synthetic designs and time each stage; they assert
nothing about timings (those depend on the machine) and are kept out of ``make test``.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).parent
BENCHES = ("bench_repair.py", "bench_deformation.py", "bench_surface.py", "bench_projection.py")


def main() -> int:
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", MPLBACKEND="Agg")
    failed = []
    for name in BENCHES:
        print(f"\n=== {name}", flush=True)
        if subprocess.call([sys.executable, str(HERE / name)], env=env) != 0:
            failed.append(name)
    if failed:
        print(f"\nfailed: {', '.join(failed)}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
