"""Tangle spacing l_0 (supplement eq. 17) and its head/tail-symmetric variant l'_0.

l_0 = (1/N) sum_i min_{s, j != i} |x_i(L_i) - x_j(s)|: the mean distance from each worm's head
(the last vertex) to the nearest point of any other worm, over the continuous polylines.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from wormenv.topology.contact import _CHUNK, _box_gap_sq, _chunk_boxes
from wormenv.topology.curves import pack_curves


@njit(cache=True)
def _point_segment_distance_sq(px, py, pz, flat, s):
    """Squared distance from the point p to the segment flat[s]-flat[s+1]."""
    dx = flat[s + 1, 0] - flat[s, 0]
    dy = flat[s + 1, 1] - flat[s, 1]
    dz = flat[s + 1, 2] - flat[s, 2]
    rx = px - flat[s, 0]
    ry = py - flat[s, 1]
    rz = pz - flat[s, 2]
    e = dx * dx + dy * dy + dz * dz
    t = (rx * dx + ry * dy + rz * dz) / e if e > 0.0 else 0.0
    t = min(max(t, 0.0), 1.0)
    ex = rx - t * dx
    ey = ry - t * dy
    ez = rz - t * dz
    return ex * ex + ey * ey + ez * ez


@njit(cache=True)
def _nearest_other(flat, offsets, vertex_of_curve):
    """For each curve i, the distance from flat[vertex_of_curve[i]] to the nearest other curve.

    Chunk boxes whose distance from the point already exceeds the best found are skipped.
    """
    chunk_box, chunk_start = _chunk_boxes(flat, offsets)
    n = offsets.shape[0] - 1
    out = np.empty(n)
    point_box = np.empty((1, 6))
    for i in range(n):
        v = vertex_of_curve[i]
        for d in range(3):
            point_box[0, d] = flat[v, d]
            point_box[0, d + 3] = flat[v, d]
        best = np.inf
        for j in range(n):
            if j == i:
                continue
            for c in range(chunk_start[j], chunk_start[j + 1]):
                if _box_gap_sq(point_box, 0, chunk_box, c) >= best:
                    continue
                s0 = offsets[j] + (c - chunk_start[j]) * _CHUNK
                s1 = min(s0 + _CHUNK, offsets[j + 1] - 1)
                for s in range(s0, s1):
                    best = min(best, _point_segment_distance_sq(flat[v, 0], flat[v, 1],
                                                                flat[v, 2], flat, s))
        out[i] = np.sqrt(best)
    return out


def head_distances(curves, *, tails: bool = False) -> np.ndarray:
    """Per curve, the distance from its head (last vertex; first with ``tails``) to the nearest
    point of any other curve."""
    flat, offsets = pack_curves("curves", curves, min_curves=2)
    ends = offsets[:-1] if tails else offsets[1:] - 1
    return _nearest_other(flat, offsets, np.ascontiguousarray(ends, dtype=np.int64))


def tangle_spacing(curves, symmetric: bool = False) -> float:
    """l_0 of eq. 17 (heads are the last vertices); with ``symmetric`` the head/tail average
    l'_0, for data where heads and tails cannot be told apart (the ultrasound tangles).

    >>> import numpy as np
    >>> worms = np.zeros((2, 5, 3)); worms[:, :, 0] = np.arange(5); worms[1, :, 1] = 2.0
    >>> tangle_spacing(worms)
    2.0
    """
    if not isinstance(symmetric, (bool, np.bool_)):
        raise ValueError(f"symmetric must be a bool, got {symmetric!r}")
    heads = head_distances(curves).mean()
    if not symmetric:
        return float(heads)
    return float(0.5 * (heads + head_distances(curves, tails=True).mean()))
