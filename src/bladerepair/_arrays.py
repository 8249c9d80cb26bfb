"""Array helpers shared by the modules: read-only arrays and checked (N, 2) point arrays.

Results (sections, features, registrations, measurements) hand out NumPy arrays that must not
change under their users: they are frozen (``writeable = False``) where they are made.
"""

from __future__ import annotations

import numpy as np

from bladerepair.errors import InputError


def frozen(array: np.ndarray) -> np.ndarray:
    """``array`` itself, made read-only."""
    array.flags.writeable = False
    return array


def frozen_copy(values, dtype=np.float64) -> np.ndarray | None:
    """A read-only copy of ``values`` as ``dtype`` (None stays None)."""
    if values is None:
        return None
    return frozen(np.array(values, dtype=dtype))


def as_points2(points, name: str) -> np.ndarray:
    """``points`` as a finite float64 (N, 2) array; InputError naming ``name`` otherwise."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2:
        raise InputError(f"{name} must have shape (N, 2), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise InputError(f"{name} contains NaN or infinite values")
    return p
