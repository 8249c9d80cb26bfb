"""Shared test set-up.

OpenBLAS's own threads fight pytest-xdist's workers for this machine's two cores: a repair that
takes 1.7 s single-threaded took 16.7 s with NumPy imported multi-threaded (measured). The CLI
sets the same variable before NumPy loads; here it must be set before any test module imports it.
"""

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
