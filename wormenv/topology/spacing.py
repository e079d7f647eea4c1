"""Tangle spacing l_0 (supplement eq. 17) and its head/tail-symmetric variant l'_0.

l_0 = (1/N) sum_i min_{s, j != i} |x_i(L_i) - x_j(s)|: the mean distance from each worm's head
(the last vertex) to the nearest point of any other worm, over the continuous polylines.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from wormenv.broadphase import CHUNK, box_gap_sq, chunk_boxes
from wormenv.geometry import point_segment_distance_sq
from wormenv.topology.curves import pack_curves


@njit(cache=True)
def _nearest_other(flat, offsets, vertex_of_curve):
    """For each curve i, the distance from flat[vertex_of_curve[i]] to the nearest other curve.

    Chunk boxes whose distance from the point already exceeds the best found are skipped.
    """
    chunk_box, chunk_start = chunk_boxes(flat, offsets)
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
                if box_gap_sq(point_box, 0, chunk_box, c) >= best:
                    continue
                s0 = offsets[j] + (c - chunk_start[j]) * CHUNK
                s1 = min(s0 + CHUNK, offsets[j + 1] - 1)
                for s in range(s0, s1):
                    best = min(best, point_segment_distance_sq(flat[v, 0], flat[v, 1],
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
