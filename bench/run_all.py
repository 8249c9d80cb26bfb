"""Run every benchmark in this folder (``make bench``); each writes bench/results/<name>.json.

Benchmarks measure accuracy against the exact synthetic designs and time each stage; they assert
nothing about timings (those depend on the machine) and are kept out of ``make test``.

``python bench/run_all.py --quick`` is a smoke run: the tiny version (``--quick``, under a minute
each, results in bench/results/quick/ so the full results stay) of the benchmarks listed in
``QUICK``; the others are skipped.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).parent
BENCHES = ("bench_repair.py", "bench_deformation.py", "bench_surface.py", "bench_projection.py",
           "bench_sweeps.py", "bench_methods.py", "bench_speed.py", "bench_sidebyside.py",
           "bench_post.py", "bench_outliers.py", "bench_foreign.py")
#: The benchmarks whose ``--quick`` writes apart from the full results.
QUICK = ("bench_sweeps.py", "bench_methods.py", "bench_speed.py", "bench_sidebyside.py",
         "bench_outliers.py", "bench_foreign.py")


def main(argv=None) -> int:
    quick = "--quick" in (sys.argv[1:] if argv is None else argv)
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", MPLBACKEND="Agg")
    failed = []
    for name in BENCHES:
        if quick and name not in QUICK:
            print(f"\n=== {name}: no --quick version, skipped", flush=True)
            continue
        print(f"\n=== {name}", flush=True)
        if subprocess.call([sys.executable, str(HERE / name), *(["--quick"] if quick else [])],
                           env=env) != 0:
            failed.append(name)
    if failed:
        print(f"\nfailed: {', '.join(failed)}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
