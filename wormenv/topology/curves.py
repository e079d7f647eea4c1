"""Curves in, validated and packed: the one boundary between user input and the kernels.

The kernels take every curve of a scene as one flat (V, 3) float64 array of vertices plus
offsets (curve k is ``flat[offsets[k]:offsets[k + 1]]``), so curves of different lengths and
(N, n, 3) arrays go through the same code. Validation happens here once per call.
"""
from __future__ import annotations

import numpy as np

from wormenv._validate import as_curve_list, as_points


def as_curve(name: str, points) -> np.ndarray:
    """A finite (n, 3) float64 array with n >= 2, or ValueError naming ``name``."""
    return as_points(name, points, dim=3, min_points=2)


def pack_curves(name: str, curves, *, min_curves: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """(flat, offsets) from a list of (n_i, 3) arrays or one (N, n, 3) array.

    The flat array is always a fresh copy, so results computed later from it (the lazy parts
    of TangleStats) cannot change when the caller reuses its buffer.
    """
    if isinstance(curves, np.ndarray) and curves.ndim == 3 and curves.shape[-1] == 3 \
            and curves.dtype.kind in "fiu":
        # fast path for the simulator's (N, n, 3) positions: one check for the whole array
        n_curves, n_points = curves.shape[0], curves.shape[1]
        if n_points < 2:
            raise ValueError(f"{name} needs at least 2 points per curve, got {n_points}")
        flat = np.array(curves, dtype=np.float64, order="C").reshape(-1, 3)
        if not np.isfinite(flat).all():
            bad = int(np.argwhere(~np.isfinite(flat))[0, 0]) // n_points
            raise ValueError(f"{name}[{bad}] contains NaN or inf")
        offsets = np.arange(n_curves + 1, dtype=np.int64) * n_points
    else:
        items = as_curve_list(name, curves, dim=3, min_points=2)
        lengths = np.array([len(c) for c in items], dtype=np.int64)
        offsets = np.zeros(len(items) + 1, dtype=np.int64)
        np.cumsum(lengths, out=offsets[1:])
        flat = np.concatenate(items, axis=0) if items else np.empty((0, 3))
        n_curves = len(items)
    if n_curves < min_curves:
        raise ValueError(f"{name} needs at least {min_curves} curve(s), got {n_curves}")
    return flat, offsets
