"""Which tubes touch: segment-segment distance, a two-level bounding-box broadphase, eq. 2.

cLk(g_i, g_j; r) = |Lk(g_i, g_j)| if min_{s,t} |g_i(s) - g_j(t)| < 2r, else 0 (supplement
eq. 2). The minimum is over the continuous polylines, so it is the smallest distance between
two straight segments, one from each curve (not the vertex-vertex distance).

The broadphase avoids all-pairs work in two levels: a sort-and-sweep over per-curve bounding
boxes proposes curve pairs; within a pair, boxes over chunks of ``_CHUNK`` consecutive segments
prune whole stretches of both curves before any segment pair is tested. A curve pair is done as
soon as one segment pair is closer than the cutoff, so the cost of a pair that touches is small.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from wormenv._validate import check_positive
from wormenv.topology.curves import pack_curves
from wormenv.topology.linking import _link_pairs

_CHUNK = 8          # segments per chunk box: about sqrt(41), so both levels cost alike


@njit(cache=True)
def segment_distance_sq(p0, p1, q0, q1):
    """Squared minimum distance between the segments p0-p1 and q0-q1 (each a length-3 array).

    Minimises |p0 + s d1 - q0 - t d2|^2 over the unit square: the unconstrained optimum in s
    clamped to [0, 1], t from it, then s again if t had to be clamped. Parallel and zero-length
    segments take the branches where a denominator vanishes.
    """
    d1x = p1[0] - p0[0]
    d1y = p1[1] - p0[1]
    d1z = p1[2] - p0[2]
    d2x = q1[0] - q0[0]
    d2y = q1[1] - q0[1]
    d2z = q1[2] - q0[2]
    rx = p0[0] - q0[0]
    ry = p0[1] - q0[1]
    rz = p0[2] - q0[2]
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    c = d1x * rx + d1y * ry + d1z * rz
    b = d1x * d2x + d1y * d2y + d1z * d2z
    tiny = 1e-300
    if a <= tiny and e <= tiny:
        s = 0.0
        t = 0.0
    elif a <= tiny:
        s = 0.0
        t = min(max(f / e, 0.0), 1.0)
    elif e <= tiny:
        t = 0.0
        s = min(max(-c / a, 0.0), 1.0)
    else:
        denom = a * e - b * b
        # parallel segments (denom ~ 0): any s works; take s = 0 and let t follow
        s = min(max((b * f - c * e) / denom, 0.0), 1.0) if denom > 1e-14 * a * e else 0.0
        t = (b * s + f) / e
        if t < 0.0:
            t = 0.0
            s = min(max(-c / a, 0.0), 1.0)
        elif t > 1.0:
            t = 1.0
            s = min(max((b - c) / a, 0.0), 1.0)
    dx = rx + s * d1x - t * d2x
    dy = ry + s * d1y - t * d2y
    dz = rz + s * d1z - t * d2z
    return dx * dx + dy * dy + dz * dz


@njit(cache=True)
def _boxes(flat, offsets):
    """Per-curve boxes (N, 6) and per-chunk boxes, with each curve's first chunk index."""
    n = offsets.shape[0] - 1
    curve_box = np.empty((n, 6))
    chunk_start = np.empty(n + 1, dtype=np.int64)
    chunk_start[0] = 0
    for k in range(n):
        n_seg = offsets[k + 1] - offsets[k] - 1
        chunk_start[k + 1] = chunk_start[k] + (n_seg + _CHUNK - 1) // _CHUNK
    chunk_box = np.empty((chunk_start[n], 6))
    for k in range(n):
        v0 = offsets[k]
        n_seg = offsets[k + 1] - v0 - 1
        for c in range(chunk_start[k + 1] - chunk_start[k]):
            lo = v0 + c * _CHUNK
            hi = min(lo + _CHUNK, v0 + n_seg)       # last vertex of the chunk's segments
            box = chunk_box[chunk_start[k] + c]
            for d in range(3):
                box[d] = flat[lo, d]
                box[d + 3] = flat[lo, d]
            for v in range(lo + 1, hi + 1):
                for d in range(3):
                    box[d] = min(box[d], flat[v, d])
                    box[d + 3] = max(box[d + 3], flat[v, d])
        for d in range(3):
            curve_box[k, d] = np.inf
            curve_box[k, d + 3] = -np.inf
        for c in range(chunk_start[k], chunk_start[k + 1]):
            for d in range(3):
                curve_box[k, d] = min(curve_box[k, d], chunk_box[c, d])
                curve_box[k, d + 3] = max(curve_box[k, d + 3], chunk_box[c, d + 3])
    return curve_box, chunk_box, chunk_start


@njit(cache=True)
def _box_gap_sq(p, q):
    """Squared distance between two axis-aligned boxes (lo xyz, hi xyz); 0 when they overlap."""
    g = 0.0
    for d in range(3):
        gap = max(p[d] - q[d + 3], q[d] - p[d + 3], 0.0)
        g += gap * gap
    return g


@njit(cache=True)
def _pair_distance_sq(flat, offsets, chunk_box, chunk_start, i, j, cutoff_sq, first_hit):
    """min over segment pairs of curves i, j of the squared distance, searched below cutoff_sq.

    Returns cutoff_sq when nothing is closer. With ``first_hit`` it stops at the first pair
    closer than the cutoff (enough to decide contact); otherwise it returns the minimum, and
    the best distance so far tightens the pruning.
    """
    best = cutoff_sq
    for ci in range(chunk_start[i], chunk_start[i + 1]):
        for cj in range(chunk_start[j], chunk_start[j + 1]):
            if _box_gap_sq(chunk_box[ci], chunk_box[cj]) >= best:
                continue
            si0 = offsets[i] + (ci - chunk_start[i]) * _CHUNK
            si1 = min(si0 + _CHUNK, offsets[i + 1] - 1)
            sj0 = offsets[j] + (cj - chunk_start[j]) * _CHUNK
            sj1 = min(sj0 + _CHUNK, offsets[j + 1] - 1)
            for s in range(si0, si1):
                for t in range(sj0, sj1):
                    d2 = segment_distance_sq(flat[s], flat[s + 1], flat[t], flat[t + 1])
                    if d2 < best:
                        best = d2
                        if first_hit:
                            return best
    return best


@njit(cache=True)
def _close_pairs(flat, offsets, cutoff, first_hit):
    """Curve pairs (i < j) closer than ``cutoff``, with their distance (or a distance below
    the cutoff when ``first_hit``): sort-and-sweep along x over the inflated curve boxes."""
    curve_box, chunk_box, chunk_start = _boxes(flat, offsets)
    n = offsets.shape[0] - 1
    order = np.argsort(curve_box[:, 0])
    cutoff_sq = cutoff * cutoff
    pairs = np.empty((16, 2), dtype=np.int64)
    dist = np.empty(16)
    count = 0
    for oi in range(n):
        i = order[oi]
        for oj in range(oi + 1, n):
            j = order[oj]
            if curve_box[j, 0] - curve_box[i, 3] >= cutoff:
                break                               # every later box starts further along x
            if _box_gap_sq(curve_box[i], curve_box[j]) >= cutoff_sq:
                continue
            d2 = _pair_distance_sq(flat, offsets, chunk_box, chunk_start, i, j, cutoff_sq,
                                   first_hit)
            if d2 < cutoff_sq:
                if count == pairs.shape[0]:
                    pairs = np.concatenate((pairs, np.empty_like(pairs)))
                    dist = np.concatenate((dist, np.empty_like(dist)))
                pairs[count, 0] = min(i, j)
                pairs[count, 1] = max(i, j)
                dist[count] = np.sqrt(d2)
                count += 1
    return pairs[:count].copy(), dist[:count].copy()


def touching_pairs(flat, offsets, radius):
    """Index pairs (i < j) of packed curves whose tubes of radius ``radius`` touch (< 2r)."""
    pairs, _ = _close_pairs(flat, offsets, 2.0 * radius, True)
    return pairs


def pair_distances(curves, cutoff):
    """Pairs (i < j) of curves closer than ``cutoff`` and their minimum distances.

    One broadphase then gives C(r) for every r <= cutoff / 2, as ``wormenv tangle-radius`` uses.
    """
    cutoff = check_positive("cutoff", cutoff)
    flat, offsets = pack_curves("curves", curves)
    return _close_pairs(flat, offsets, cutoff, False)


def minimum_distance(a, b) -> float:
    """Smallest distance between two polylines (the tube-contact test of eq. 2 is < 2r)."""
    flat, offsets = pack_curves("curves", [a, b])
    _, dist = _close_pairs(flat, offsets, np.inf, False)
    return float(dist[0])


def contact_link_from_pairs(n, pairs, links) -> np.ndarray:
    """The N x N contact link matrix C from the touching pairs and their Lk (zero diagonal)."""
    c = np.zeros((n, n))
    if len(pairs):
        c[pairs[:, 0], pairs[:, 1]] = np.abs(links)
        c[pairs[:, 1], pairs[:, 0]] = np.abs(links)
    return c


def contact_link_matrix(curves, r) -> np.ndarray:
    """C_ij = |Lk_ij| where the tubes of radius r around curves i and j touch, else 0 (eq. 2).

    Lk is computed only for the touching pairs.
    """
    r = check_positive("r", r)
    flat, offsets = pack_curves("curves", curves)
    pairs = touching_pairs(flat, offsets, r)
    links = np.empty(len(pairs))
    _link_pairs(flat, offsets, pairs, links)
    return contact_link_from_pairs(len(offsets) - 1, pairs, links)
