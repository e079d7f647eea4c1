"""Which tubes touch: segment-segment distance over the shared broadphase, eq. 2.

cLk(g_i, g_j; r) = |Lk(g_i, g_j)| if min_{s,t} |g_i(s) - g_j(t)| < 2r, else 0 (supplement
eq. 2). The minimum is over the continuous polylines, so it is the smallest distance between
two straight segments, one from each curve (not the vertex-vertex distance).

``distance`` picks the contact test (all three through the same broadphase): "segment" (the
default, eq. 2 as written: the continuous polylines), "vertex" (the smallest vertex-vertex
distance, which the authors' T_c of Fig. S9C matches: 4.8 against 5.8 with segments) or
"midpoint" (the smallest distance between link midpoints, the points the authors' link-link
contact force acts between). Vertex and midpoint distances are never below the segment one, so
they give fewer touching pairs at the same r.

No all-pairs work (:func:`close_curve_pairs`): a sort-and-sweep over per-curve bounding boxes
keeps the curves whose box comes near another's; their segments (or points) go into the cell
list of `wormenv.broadphase`, the one the simulator builds its contact lists with, each segment
a midpoint with its half length as reach; the closest points of `wormenv.geometry` decide the
listed pairs. (Boxes over chunks of consecutive segments, also in `wormenv.broadphase`, serve
the unbounded nearest-point searches: ``minimum_distance`` and the tangle spacing.)
"""
from __future__ import annotations

import numpy as np
from numba import njit

from wormenv import broadphase as bp
from wormenv import geometry
from wormenv._validate import as_real_array, check_choice, check_positive
from wormenv.periodic import open_box
from wormenv.topology.curves import as_curve, pack_curves
from wormenv.topology.linking import _link_pairs

#: The contact tests of ``distance=`` (kernel codes 0, 1, 2).
DISTANCES = ("segment", "vertex", "midpoint")
_SEGMENT, _VERTEX, _MIDPOINT = 0, 1, 2


def check_distance(distance) -> int:
    """The kernel code of ``distance`` ("segment", "vertex" or "midpoint"); else ValueError."""
    return DISTANCES.index(check_choice("distance", distance, DISTANCES))


def segment_distance_sq(p0, p1, q0, q1) -> float:
    """Squared minimum distance between the segments p0-p1 and q0-q1 (length-3 arrays)."""
    p0, p1, q0, q1 = (as_real_array(name, v, shape=(3,), what="a point (x, y, z)")
                      for name, v in (("p0", p0), ("p1", p1), ("q0", q0), ("q1", q1)))
    return float(geometry.segment_distance_sq(p0[0], p0[1], p0[2], p1[0], p1[1], p1[2],
                                              q0[0], q0[1], q0[2], q1[0], q1[1], q1[2]))


@njit(cache=True)
def close_curve_pairs(flat, offsets, cutoff, first_hit, mode):
    """Curve pairs (i < j, ascending) closer than ``cutoff`` and their distances (with
    ``first_hit``, some distance below the cutoff: enough to decide contact). ``mode`` is the
    contact test's code (``_SEGMENT``, ``_VERTEX``, ``_MIDPOINT``); the two point tests put
    points (vertices or link midpoints, reach 0) where the segment test puts segments.

    Curve boxes swept along x keep the curves near another; their segments go into the cell
    list of `wormenv.broadphase` keyed by midpoint, each with its half length as reach, so that
    the list holds every segment pair of two curves closer than the cutoff (and, with the
    points, exactly the point pairs closer than it). The listed pairs are grouped by curve pair
    (two counting sorts, linear in the list) and each curve pair whose boxes come within the
    cutoff is decided by the closest points of `wormenv.geometry`, stopping at the first pair
    below the cutoff with ``first_hit``.
    """
    n = offsets.shape[0] - 1
    box = bp.curve_boxes(flat, offsets)
    near = bp.curves_near_others(box, cutoff)
    cutoff_sq = cutoff * cutoff
    # the segments (or points) of the curves near another: group g is curve ids[g]
    per_curve = 0 if mode == _VERTEX else 1         # a curve has one segment fewer than vertices
    n_near = 0
    n_pts = 0
    for k in range(n):
        if near[k]:
            n_near += 1
            n_pts += offsets[k + 1] - offsets[k] - per_curve
    if n_near == 0:
        return np.empty((0, 2), dtype=np.int64), np.empty(0)
    ids = np.empty(n_near, dtype=np.int64)
    groups = np.empty(n_near + 1, dtype=np.int64)
    pts = np.empty((n_pts, 3))
    reach = np.empty(n_pts if mode == _SEGMENT else 0)
    g = 0
    m = 0
    groups[0] = 0
    for k in range(n):
        if not near[k]:
            continue
        ids[g] = k
        for v in range(offsets[k], offsets[k + 1] - per_curve):
            if mode == _VERTEX:
                for d in range(3):
                    pts[m, d] = flat[v, d]
            else:
                length_sq = 0.0
                for d in range(3):
                    pts[m, d] = 0.5 * (flat[v, d] + flat[v + 1, d])
                    length_sq += (flat[v + 1, d] - flat[v, d]) ** 2
                if mode == _SEGMENT:
                    reach[m] = 0.5 * np.sqrt(length_sq)
            m += 1
        g += 1
        groups[g] = m
    # exclude = n_pts: no pair within one curve
    rows = bp.close_pairs(pts, groups, cutoff, 0.0, np.int64(n_pts), open_box(), reach)
    n_rows = rows.shape[0]
    # group the rows by curve pair: a stable counting sort by the second curve, then the first
    by_b = _counting_order(rows, 2, np.arange(n_rows), n_near)
    order = _counting_order(rows, 0, by_b, n_near)
    pairs = np.empty((n_rows, 2), dtype=np.int64)
    dist = np.empty(n_rows)
    count = 0
    p = 0
    while p < n_rows:
        ga = rows[order[p], 0]
        gb = rows[order[p], 2]
        q = p + 1
        while q < n_rows and rows[order[q], 0] == ga and rows[order[q], 2] == gb:
            q += 1
        i = ids[ga]
        j = ids[gb]
        if bp.box_gap_sq(box, i, box, j) < cutoff_sq:
            best = cutoff_sq
            for t in range(p, q):
                r = order[t]
                if mode == _SEGMENT:
                    d2 = geometry.segment_distance_sq_at(flat, offsets[i] + rows[r, 1],
                                                         offsets[j] + rows[r, 3])
                else:                               # the points' distance, as listed
                    a = groups[ga] + rows[r, 1]
                    b = groups[gb] + rows[r, 3]
                    d2 = 0.0
                    for d in range(3):
                        gap = pts[a, d] - pts[b, d]
                        d2 += gap * gap
                if d2 < best:
                    best = d2
                    if first_hit:
                        break                       # contact decided
            if best < cutoff_sq:
                pairs[count, 0] = i
                pairs[count, 1] = j
                dist[count] = np.sqrt(best)
                count += 1
        p = q
    return pairs[:count].copy(), dist[:count].copy()


@njit(cache=True)
def _counting_order(rows, column, order, n_groups):
    """``order`` stably re-sorted by ``rows[:, column]`` (values 0 .. n_groups - 1)."""
    start = np.zeros(n_groups + 1, dtype=np.int64)
    for p in range(order.shape[0]):
        start[rows[order[p], column] + 1] += 1
    for g in range(n_groups):
        start[g + 1] += start[g]
    out = np.empty_like(order)
    for p in range(order.shape[0]):
        g = rows[order[p], column]
        out[start[g]] = order[p]
        start[g] += 1
    return out


@njit(cache=True)
def _pair_distance_sq(flat, offsets, chunk_box, chunk_start, i, j, cutoff_sq):
    """min over segment pairs of curves i, j of the squared distance, searched below cutoff_sq
    (returned when nothing is closer); the best distance so far tightens the pruning of the
    chunk boxes (`wormenv.broadphase.chunk_boxes`)."""
    best = cutoff_sq
    for ci in range(chunk_start[i], chunk_start[i + 1]):
        for cj in range(chunk_start[j], chunk_start[j + 1]):
            if bp.box_gap_sq(chunk_box, ci, chunk_box, cj) >= best:
                continue
            si0 = offsets[i] + (ci - chunk_start[i]) * bp.CHUNK
            si1 = min(si0 + bp.CHUNK, offsets[i + 1] - 1)
            sj0 = offsets[j] + (cj - chunk_start[j]) * bp.CHUNK
            sj1 = min(sj0 + bp.CHUNK, offsets[j + 1] - 1)
            for s in range(si0, si1):
                for t in range(sj0, sj1):
                    best = min(best, geometry.segment_distance_sq_at(flat, s, t))
    return best


def touching_pairs(flat, offsets, radius, distance="segment"):
    """Index pairs (i < j) of packed curves whose tubes of radius ``radius`` touch (< 2r)."""
    pairs, _ = close_curve_pairs(flat, offsets, 2.0 * float(radius), True,
                                 check_distance(distance))
    return pairs


def pair_distances(curves, cutoff, distance="segment"):
    """Pairs (i < j) of curves closer than ``cutoff`` and their minimum distances (of the kind
    ``distance``: "segment", "vertex" or "midpoint").

    One broadphase then gives C(r) for every r <= cutoff / 2, as ``wormenv tangle-radius`` uses.
    """
    mode = check_distance(distance)
    cutoff = check_positive("cutoff", cutoff)
    flat, offsets = pack_curves("curves", curves)
    return close_curve_pairs(flat, offsets, float(cutoff), False, mode)


def minimum_distance(a, b) -> float:
    """Smallest distance between two polylines (the tube-contact test of eq. 2 is < 2r)."""
    flat, offsets = pack_curves("curves", [as_curve("a", a), as_curve("b", b)])
    chunk_box, chunk_start = bp.chunk_boxes(flat, offsets)
    return float(np.sqrt(_pair_distance_sq(flat, offsets, chunk_box, chunk_start, 0, 1, np.inf)))


def contact_link_from_pairs(n, pairs, links) -> np.ndarray:
    """The N x N contact link matrix C from the touching pairs and their Lk (zero diagonal)."""
    c = np.zeros((n, n))
    if len(pairs):
        c[pairs[:, 0], pairs[:, 1]] = np.abs(links)
        c[pairs[:, 1], pairs[:, 0]] = np.abs(links)
    return c


def contact_link_matrix(curves, r, distance="segment") -> np.ndarray:
    """C_ij = |Lk_ij| where the tubes of radius r around curves i and j touch, else 0 (eq. 2).

    ``distance`` is the contact test ("segment", "vertex" or "midpoint"; module docstring).
    Lk is computed only for the touching pairs.
    """
    mode = check_distance(distance)
    r = check_positive("r", r)
    flat, offsets = pack_curves("curves", curves)
    pairs = touching_pairs(flat, offsets, r, DISTANCES[mode])
    links = np.empty(len(pairs))
    _link_pairs(flat, offsets, pairs, links)
    return contact_link_from_pairs(len(offsets) - 1, pairs, links)
