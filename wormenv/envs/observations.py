"""Observation pieces shared by the envs: head frames, nearest neighbours, clipping to the box.

Every function takes plain float64 arrays and returns fresh ones; the envs concatenate the
pieces and cast to float32 only at the end (``finish``), which also replaces any non-finite value
so that an observation is never NaN or inf.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit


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


@njit(cache=True)
def worm_observation_kernel(x, v, theta, worm, n_body, n_nearest, length_scale, speed_scale,
                            far, out):
    """The geometric part of a worm's observation, written into ``out`` (head frame).

    out[0:2] head direction (cos, sin); out[2:5] head velocity / speed_scale; then n_body own
    vertices from tail to neck and the n_nearest link midpoints of other worms (nearest first,
    absent ones at (far, 0, 0)), all relative to the head, over length_scale. Returns the
    number of entries written. The neighbour search is one pass over the other worms' links
    with an argsort of their distances: O(N n log(N n)), no distance matrix.
    """
    n_worms, n = x.shape[0], x.shape[1]
    c = math.cos(theta)
    s = math.sin(theta)
    hx, hy, hz = x[worm, n - 1, 0], x[worm, n - 1, 1], x[worm, n - 1, 2]
    out[0] = c
    out[1] = s
    vx, vy, vz = v[worm, n - 1, 0], v[worm, n - 1, 1], v[worm, n - 1, 2]
    out[2] = (c * vx + s * vy) / speed_scale
    out[3] = (-s * vx + c * vy) / speed_scale
    out[4] = vz / speed_scale
    k = 5
    for b in range(n_body):
        idx = int(round(b * (n - 2) / (n_body - 1)))
        dx, dy, dz = x[worm, idx, 0] - hx, x[worm, idx, 1] - hy, x[worm, idx, 2] - hz
        out[k] = (c * dx + s * dy) / length_scale
        out[k + 1] = (-s * dx + c * dy) / length_scale
        out[k + 2] = dz / length_scale
        k += 3
    m = (n_worms - 1) * (n - 1)
    rel = np.empty((max(m, 1), 3))
    d2 = np.empty(max(m, 1))
    j = 0
    for w in range(n_worms):
        if w == worm:
            continue
        for e in range(n - 1):
            dx = 0.5 * (x[w, e, 0] + x[w, e + 1, 0]) - hx
            dy = 0.5 * (x[w, e, 1] + x[w, e + 1, 1]) - hy
            dz = 0.5 * (x[w, e, 2] + x[w, e + 1, 2]) - hz
            rel[j, 0] = dx
            rel[j, 1] = dy
            rel[j, 2] = dz
            d2[j] = dx * dx + dy * dy + dz * dz
            j += 1
    order = np.argsort(d2[:m], kind="mergesort")
    for q in range(n_nearest):
        if q < m:
            dx, dy, dz = rel[order[q], 0], rel[order[q], 1], rel[order[q], 2]
            out[k] = (c * dx + s * dy) / length_scale
            out[k + 1] = (-s * dx + c * dy) / length_scale
            out[k + 2] = dz / length_scale
        else:
            out[k] = far
            out[k + 1] = 0.0
            out[k + 2] = 0.0
        k += 3
    return k
