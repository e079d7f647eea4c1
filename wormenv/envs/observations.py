"""Observation pieces shared by the envs: head frames, nearest neighbours, clipping to the box.

Every function takes plain float64 arrays and returns fresh ones; the envs concatenate the
pieces and cast to float32 only at the end (``finish``), which also replaces any non-finite value
so that an observation is never NaN or inf.
"""
from __future__ import annotations

import numpy as np


def rotation_to_head_frame(direction_xy) -> np.ndarray:
    """2x2 rotation taking world xy vectors into the head frame (x along the head direction)."""
    c, s = float(direction_xy[0]), float(direction_xy[1])
    norm = np.hypot(c, s)
    if norm == 0.0:
        c, s = 1.0, 0.0
    else:
        c, s = c / norm, s / norm
    return np.array([[c, s], [-s, c]])


def to_head_frame(vectors, direction_xy) -> np.ndarray:
    """Rotate (m, 2) or (m, 3) world vectors into the head frame (z unchanged)."""
    vectors = np.asarray(vectors, dtype=np.float64)
    out = vectors.copy()
    out[..., :2] = vectors[..., :2] @ rotation_to_head_frame(direction_xy).T
    return out


def k_nearest(points, origin, k: int, exclude=None):
    """Indices of the k points nearest ``origin`` (fewer if there are fewer), nearest first.

    ``exclude`` is a boolean mask of points never to return. Uses argpartition: O(m), no
    distance matrix.
    """
    points = np.asarray(points, dtype=np.float64)
    d2 = np.sum((points - origin) ** 2, axis=-1)
    if exclude is not None:
        d2 = np.where(exclude, np.inf, d2)
    valid = np.count_nonzero(np.isfinite(d2))
    k = min(k, valid)
    if k == 0:
        return np.zeros(0, np.int64), d2[:0]
    idx = np.argpartition(d2, k - 1)[:k] if k < d2.size else np.arange(d2.size)
    idx = idx[np.argsort(d2[idx], kind="stable")]
    return idx, np.sqrt(d2[idx])


def finish(parts, low, high) -> np.ndarray:
    """Concatenate observation parts into a fresh float32 vector clipped to [low, high]."""
    obs = np.concatenate([np.ravel(np.asarray(p, dtype=np.float64)) for p in parts])
    obs = np.nan_to_num(obs, nan=0.0, posinf=0.0, neginf=0.0)
    return np.clip(obs, low, high).astype(np.float32)
