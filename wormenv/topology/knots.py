"""Knots in open worms: closures, the Alexander polynomial, the knotted arc and its kymograph.

A knot is defined only for a closed curve, so an open worm is closed many times and the knot
types of the closures are counted (supplement sec. 4.1, Fig. S15; the statistical picture of
Millett et al. 2005). Two closures are offered:

- ``"random"`` (default): both ends are joined to one point chosen uniformly on a sphere far
  away. In the limit of a large sphere the closing path runs from the head out to infinity along
  a direction u and back from infinity to the tail, so viewed from u the closed curve is the
  projection of the worm plus one straight chord from head to tail that passes *over* every
  strand it crosses. That diagram is exact (no finite radius to choose) and costs one projection.
- ``"mi"`` (minimally interfering; Tubiana, Orlandini and Micheletti 2011): if the ends are
  closer to each other than the sum of their distances to the convex hull they are joined by a
  segment; otherwise each end is extended outward along the normal of its nearest hull face and
  the two rays are joined far outside the hull. One deterministic closure.

Each closed curve is projected; its crossings, found by a compiled O(n^2) sweep over segment
pairs, give a Gauss code, which Reidemeister I and II moves shorten (each only where the code
proves it valid, so the knot type is kept) before the Alexander matrix is built from the
Wirtinger relations: for each crossing, 1 - t in the column of the over arc and t, -1 in the
columns of the incoming and outgoing under arcs (swapped for a negative crossing). With one row
and column deleted its determinant is Delta(t) up to a unit +-t^k. Delta(-1) (the knot
determinant) is computed for every closure; where it is not 1, the whole polynomial is recovered
from determinants at the M-th roots of unity (M = number of crossings, which bounds the degree)
by an inverse discrete Fourier transform, rounded to integers and checked. That separates the
trefoil 3_1 (t^2 - t + 1) from the figure-eight 4_1 (t^2 - 3t + 1) and 4_1 from 5_1 (both have
determinant 5). A determinant of 1 is read as the unknot (a few knots of 10 or more crossings,
such as 10_124, share it; the simple knots of worms do not).

Nothing here imports the simulator: ``knot_kymograph`` takes a Trajectory (any object with
``positions`` and optionally ``times``) or a plain positions array.
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numba import njit

from wormenv._validate import as_real_array, check_choice, check_int, check_range
from wormenv.geometry import segment_distance_sq
from wormenv.topology.curves import as_curve

CLOSURES = ("random", "mi")
_MAX_COEF = 24          # longest Alexander polynomial stored (degree 23; 7-crossing knots: 7)
_MAX_FULL = 80          # crossings beyond which only Delta(-1) is computed (never seen for worms)
_UNRESOLVED = -1

# Alexander polynomials (Rolfsen's table, normalised: lowest power first, first coefficient > 0)
# of the prime knots up to 7 crossings and the small composites. Where two knots share a
# polynomial the simpler one is named.
ALEXANDER_TABLE = {
    (1,): "0_1",
    (1, -1, 1): "3_1",
    (1, -3, 1): "4_1",
    (1, -1, 1, -1, 1): "5_1",
    (2, -3, 2): "5_2",
    (2, -5, 2): "6_1",
    (1, -3, 3, -3, 1): "6_2",
    (1, -3, 5, -3, 1): "6_3",
    (1, -1, 1, -1, 1, -1, 1): "7_1",
    (3, -5, 3): "7_2",
    (2, -3, 3, -3, 2): "7_3",
    (4, -7, 4): "7_4",
    (2, -4, 5, -4, 2): "7_5",
    (1, -5, 7, -5, 1): "7_6",
    (1, -5, 9, -5, 1): "7_7",
    (1, -2, 3, -2, 1): "3_1#3_1",
    (1, -4, 5, -4, 1): "3_1#4_1",
    (1, -6, 11, -6, 1): "4_1#4_1",
}
UNKNOT = "0_1"


# --- compiled kernels: one closure's diagram, its reduction and its Alexander polynomial -------
@njit(cache=True)
def _orient(ax, ay, bx, by, cx, cy):
    """Twice the signed area of the triangle a, b, c in the projection plane."""
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)


@njit(cache=True)
def _crossings(points, px, py, h, top_from, tol, seg_a, seg_b, par_a, par_b, a_over, sign):
    """The crossings of the closed projected polygon (px, py), heights h along the view.

    Segment k joins vertex k to vertex k + 1 (the last one back to vertex 0); vertex k of the
    picture is ``points[k]`` in 3D. Segments from ``top_from`` on lie above everything (the
    closing path at infinity). The picture's coordinates are integers below 2^23 (see
    ``_project``), so every orientation below is exact and so are the crossings' fractions along
    their segments, up to the rounding of one division: the crossings found, and their order
    along the curve, are exactly those of one planar polygon, a consistent diagram however close
    to degenerate the curve is. A vertex exactly on another segment's line (orientation 0)
    counts as lying on its positive side, and the view is reported degenerate so that the caller
    can turn it slightly and try again. Two strands that meet in 3D (segments closer than
    ``tol``, as in a self-crossing planar curve) are a tie, given to the later segment: a diagram
    in which every crossing is first met from below is the unknot, so a tie never invents a
    knot. Returns the number of crossings and whether the view was degenerate.
    """
    m = px.shape[0]
    count = 0
    degenerate = False
    for i in range(m - 2):
        i1 = i + 1
        ax, ay, bx, by = px[i], py[i], px[i1], py[i1]
        lo_x = min(ax, bx)
        hi_x = max(ax, bx)
        lo_y = min(ay, by)
        hi_y = max(ay, by)
        last = m if i > 0 else m - 1             # segment m - 1 touches segment 0 at vertex 0
        for j in range(i + 2, last):
            j1 = j + 1 if j + 1 < m else 0
            cx, cy, dx, dy = px[j], py[j], px[j1], py[j1]
            if max(cx, dx) < lo_x or min(cx, dx) > hi_x or max(cy, dy) < lo_y \
                    or min(cy, dy) > hi_y:
                continue
            o_c = _orient(ax, ay, bx, by, cx, cy)       # c, d against the line a-b
            o_d = _orient(ax, ay, bx, by, dx, dy)
            o_a = _orient(cx, cy, dx, dy, ax, ay)       # a, b against the line c-d
            o_b = _orient(cx, cy, dx, dy, bx, by)
            if o_c == 0.0 or o_d == 0.0 or o_a == 0.0 or o_b == 0.0:
                degenerate = True
            if (o_c >= 0.0) == (o_d >= 0.0) or (o_a >= 0.0) == (o_b >= 0.0):
                continue
            s = o_a / (o_a - o_b)                 # along segment i
            t = o_c / (o_c - o_d)                 # along segment j
            if j >= top_from:
                i_over = False          # (the two top segments are neighbours: never tested)
            elif segment_distance_sq(points[i, 0], points[i, 1], points[i, 2],
                                     points[i1, 0], points[i1, 1], points[i1, 2],
                                     points[j, 0], points[j, 1], points[j, 2],
                                     points[j1, 0], points[j1, 1], points[j1, 2]) <= tol * tol:
                i_over = False                    # they meet in 3D: a tie, to the later one
            else:
                i_over = h[i] + s * (h[i1] - h[i]) > h[j] + t * (h[j1] - h[j])
            cross = (bx - ax) * (dy - cy) - (by - ay) * (dx - cx)    # d_i x d_j
            seg_a[count] = i
            seg_b[count] = j
            par_a[count] = s
            par_b[count] = t
            a_over[count] = i_over
            # the crossing's sign: (over direction x under direction) in the view's frame
            sign[count] = 1 if (cross > 0.0) == i_over else -1
            count += 1
    return count, degenerate


@njit(cache=True)
def _gauss_code(n_cross, seg_a, seg_b, par_a, par_b, a_over, cid, over):
    """Passages of the crossings in order along the curve: crossing id and over/under flag."""
    pos = np.empty(2 * n_cross)
    for c in range(n_cross):
        pos[2 * c] = seg_a[c] + par_a[c]
        pos[2 * c + 1] = seg_b[c] + par_b[c]
    order = np.argsort(pos, kind="mergesort")
    for q in range(2 * n_cross):
        k = order[q]
        c = k // 2
        cid[q] = c
        over[q] = a_over[c] if k % 2 == 0 else not a_over[c]


@njit(cache=True)
def _compact(length, cid, over, drop):
    """Remove the passages whose crossing is marked in ``drop``; returns the new length."""
    w = 0
    for q in range(length):
        if not drop[cid[q]]:
            cid[w] = cid[q]
            over[w] = over[q]
            w += 1
    return w


@njit(cache=True)
def _partners(length, cid, partner, first):
    """partner[q]: the position of the other passage of crossing cid[q]."""
    for q in range(length):
        first[cid[q]] = -1
    for q in range(length):
        c = cid[q]
        if first[c] < 0:
            first[c] = q
        else:
            partner[q] = first[c]
            partner[first[c]] = q


@njit(cache=True)
def _between(a, b, q, length):
    """Whether position q lies strictly after a and before b going forward around the cycle."""
    return 0 < (q - a) % length < (b - a) % length


@njit(cache=True)
def _reduce(length, cid, over, sign, n_ids):
    """Reidemeister I and II moves on a Gauss code, only where the code proves them valid.

    R I: the two passages of one crossing are consecutive (a curl): always removable on the
    sphere. R II: one strand passes over crossings c1, c2 in a row and the other strand passes
    under both in a row. If the under strand meets them in the same order the two arcs bound a
    face of the diagram (a bigon), and the move is valid. If it meets them in reverse order the
    arcs may instead separate two parts of the diagram (then one crossing would be left); that
    is excluded when some crossing has passages on both stretches between them, which proves
    the bigon empty. Returns the new length.
    """
    drop = np.zeros(n_ids, dtype=np.bool_)
    partner = np.empty(max(length, 1), dtype=np.int64)
    first = np.empty(n_ids, dtype=np.int64)
    changed = True
    while changed and length > 0:
        changed = False
        # all curls at once: removing one curl keeps every other curl a curl
        for q in range(length):
            nxt = q + 1 if q + 1 < length else 0
            c = cid[q]
            if c == cid[nxt] and not drop[c]:
                drop[c] = True
                changed = True
        if changed:
            length = _compact(length, cid, over, drop)
            continue
        if length < 4:
            break
        _partners(length, cid, partner, first)
        for q in range(length):
            q1 = q + 1 if q + 1 < length else 0
            if over[q] != over[q1]:
                continue
            c1 = cid[q]
            c2 = cid[q1]
            if sign[c1] == sign[c2]:
                continue                            # a bigon's two crossings have opposite signs
            p1 = partner[q]
            p2 = partner[q1]
            if p2 == (p1 + 1) % length:
                ok = True                           # same order: a face
            elif p1 == (p2 + 1) % length:
                # reverse order: q, q1, X, p2, p1, Y; valid if X and Y share a crossing
                ok = False
                r = (q1 + 1) % length
                while r != p2:
                    if _between(p1, q, partner[r], length):
                        ok = True
                        break
                    r = (r + 1) % length
            else:
                ok = False
            if ok:
                drop[c1] = True
                drop[c2] = True
                length = _compact(length, cid, over, drop)
                changed = True
                break
    return length


@njit(cache=True)
def _alexander_matrix(length, cid, over, sign, ids, t, mat):
    """The Wirtinger Alexander matrix at t of a reduced Gauss code into mat[:n, :n]."""
    n = length // 2
    for q in range(length):
        ids[cid[q]] = -1
    # renumber crossings 0..n-1 in order of appearance
    k = 0
    for q in range(length):
        if ids[cid[q]] < 0:
            ids[cid[q]] = k
            k += 1
    over_arc = np.empty(n, dtype=np.int64)
    in_arc = np.empty(n, dtype=np.int64)
    out_arc = np.empty(n, dtype=np.int64)
    csign = np.empty(n, dtype=np.int64)
    cur = n - 1                 # the arc after the last underpass wraps round to the start
    arc = 0
    for q in range(length):
        c = ids[cid[q]]
        csign[c] = sign[cid[q]]
        if over[q]:
            over_arc[c] = cur
        else:
            in_arc[c] = cur
            out_arc[c] = arc
            cur = arc
            arc += 1
    for r in range(n):
        for s in range(n):
            mat[r, s] = 0.0
    for c in range(n):
        mat[c, over_arc[c]] += 1.0 - t
        if csign[c] > 0:
            mat[c, in_arc[c]] += t
            mat[c, out_arc[c]] += -1.0
        else:
            mat[c, in_arc[c]] += -1.0
            mat[c, out_arc[c]] += t
    return n


@njit(cache=True)
def _determinant_at(length, cid, over, sign, ids, t):
    """det of the Alexander matrix at t with its last row and column deleted."""
    n = length // 2
    if n <= 1:
        return 1.0 + 0.0j
    mat = np.empty((n, n), dtype=np.complex128)
    _alexander_matrix(length, cid, over, sign, ids, t, mat)
    return np.linalg.det(np.ascontiguousarray(mat[: n - 1, : n - 1]))


@njit(cache=True)
def _polynomial(length, cid, over, sign, ids, coef):
    """The whole Alexander polynomial into coef (normalised); returns its length or -1.

    The determinant is a polynomial in t of degree below n (one power of t per row at most),
    so its values at the n-th roots of unity give its coefficients by an inverse DFT. Rounding
    to integers is checked; a polynomial longer than coef, or one that does not round cleanly,
    returns -1 (the caller then keeps only Delta(-1)).
    """
    n = length // 2
    if n <= 1:
        coef[0] = 1
        return 1
    if n > _MAX_FULL:
        return _UNRESOLVED
    values = np.empty(n, dtype=np.complex128)
    for m in range(n):
        values[m] = _determinant_at(length, cid, over, sign, ids,
                                    np.exp(2j * np.pi * m / n))
    raw = np.zeros(n, dtype=np.int64)
    for k in range(n):
        acc = 0.0 + 0.0j
        for m in range(n):
            acc += values[m] * np.exp(-2j * np.pi * m * k / n)
        acc /= n
        r = np.round(acc.real)
        if abs(acc.real - r) > 0.2 or abs(acc.imag) > 0.2:
            return _UNRESOLVED
        raw[k] = np.int64(r)
    lo = 0
    while lo < n and raw[lo] == 0:
        lo += 1
    if lo == n:
        return _UNRESOLVED                            # Delta = 0 is impossible for a knot
    hi = n - 1
    while raw[hi] == 0:
        hi -= 1
    size = hi - lo + 1
    if size > coef.shape[0]:
        return _UNRESOLVED
    flip = -1 if raw[lo] < 0 else 1
    for k in range(size):
        coef[k] = flip * raw[lo + k]
    return size


# generic small turns of a degenerate view (fixed, so that results stay reproducible)
_JITTER = np.array([[0.6, -0.3, 0.74], [-0.52, 0.81, 0.27], [0.33, 0.45, -0.83],
                    [-0.77, -0.58, 0.26]])


@njit(cache=True)
def _perturbed(points, amplitude):
    """``points`` moved by up to ``amplitude`` in a fixed pseudo-random pattern (a hash of the
    index), so that a degenerate curve resolves the same way every time."""
    out = np.empty_like(points)
    for i in range(points.shape[0]):
        for d in range(3):
            v = math.sin(12.9898 * (i + 1) + 78.233 * (d + 1)) * 43758.5453
            out[i, d] = points[i, d] + amplitude * (2.0 * (v - math.floor(v)) - 1.0)
    return out


@njit(cache=True)
def _project(points, ux, uy, uz, top_last, px, py, h):
    """Project ``points`` along the unit view u onto integer coordinates (px, py) below 2^23 and
    heights h along u; with ``top_last`` add the closing path's turning point (see
    ``_closure_invariants``).

    Snapping the picture to a grid of 2^-23 of its extent makes every orientation test of
    ``_crossings`` exact in float64 (products of differences below 2^25 stay below 2^53), so
    the crossings found always form the diagram of one planar polygon, however close to
    degenerate the curve is (straight tails, lattice walks, planar curves).
    """
    m0 = points.shape[0]
    # an orthonormal frame (e1, e2, u), right-handed
    if abs(ux) < 0.9:
        ax, ay, az = 1.0, 0.0, 0.0
    else:
        ax, ay, az = 0.0, 1.0, 0.0
    e1x = ay * uz - az * uy
    e1y = az * ux - ax * uz
    e1z = ax * uy - ay * ux
    inv = 1.0 / math.sqrt(e1x * e1x + e1y * e1y + e1z * e1z)
    e1x *= inv
    e1y *= inv
    e1z *= inv
    e2x = uy * e1z - uz * e1y
    e2y = uz * e1x - ux * e1z
    e2z = ux * e1y - uy * e1x
    for i in range(m0):
        x, y, z = points[i, 0], points[i, 1], points[i, 2]
        px[i] = e1x * x + e1y * y + e1z * z
        py[i] = e2x * x + e2y * y + e2z * z
        h[i] = ux * x + uy * y + uz * z
    lo_x = px[:m0].min()
    hi_x = px[:m0].max()
    lo_y = py[:m0].min()
    hi_y = py[:m0].max()
    span = max(hi_x - lo_x, hi_y - lo_y)
    scale = 2.0 ** 22 / span if span > 0.0 else 1.0
    mid_x = 0.5 * (lo_x + hi_x)
    mid_y = 0.5 * (lo_y + hi_y)
    for i in range(m0):
        px[i] = np.round((px[i] - mid_x) * scale)
        py[i] = np.round((py[i] - mid_y) * scale)
    if top_last:
        gx = px[0] - px[m0 - 1]
        gy = py[0] - py[m0 - 1]
        px[m0] = np.round(0.5 * (px[0] + px[m0 - 1]) - 0.25 * gy)
        py[m0] = np.round(0.5 * (py[0] + py[m0 - 1]) + 0.25 * gx)


@njit(cache=True)
def _closure_invariants(points, views, top_last, simplify, full, dets, lengths, coefs,
                        n_cross_out):
    """Delta(-1) and (with ``full``, where it is not 1) the whole Alexander polynomial of the
    closed polygon ``points`` seen along each row of ``views``.

    With ``top_last`` the curve is closed at infinity along the view: the closing path, seen
    from there, passes over every strand, so it may take any route in the picture between the
    projected head and tail. It goes through one point beside their midpoint (offset by 0.25 of
    their distance, at right angles), so that it is never collinear with straight tails that
    continue the head-to-tail line. Writes dets[k] (|Delta(-1)|), lengths[k] (the polynomial's
    length, or -1 when not computed) and coefs[k], and the crossings of the reduced diagram
    (``simplify``: Reidemeister moves on, the default everywhere but in tests).
    """
    m0 = points.shape[0]
    m = m0 + 1 if top_last else m0
    top_from = m0 - 1 if top_last else m + 1
    max_cross = max(m * (m - 3) // 2, 1)
    seg_a = np.empty(max_cross, dtype=np.int64)
    seg_b = np.empty(max_cross, dtype=np.int64)
    par_a = np.empty(max_cross)
    par_b = np.empty(max_cross)
    a_over = np.empty(max_cross, dtype=np.bool_)
    sign = np.empty(max_cross, dtype=np.int64)
    cid = np.empty(2 * max_cross, dtype=np.int64)
    over = np.empty(2 * max_cross, dtype=np.bool_)
    ids = np.empty(max_cross, dtype=np.int64)
    px = np.empty(m)
    py = np.empty(m)
    h = np.zeros(m)
    extent = 0.0
    for d in range(3):
        lo = points[0, d]
        hi = points[0, d]
        for i in range(m0):
            lo = min(lo, points[i, d])
            hi = max(hi, points[i, d])
        extent = max(extent, hi - lo)
    tol_h = 1e-10 * max(extent, 1e-300)          # strands this close in 3D meet
    for k in range(views.shape[0]):
        ux, uy, uz = views[k, 0], views[k, 1], views[k, 2]
        source = points
        tol = tol_h
        for attempt in range(3 * (_JITTER.shape[0] + 1)):
            turn = attempt % (_JITTER.shape[0] + 1)
            if attempt > 0 and turn == 0:
                # still degenerate in every turned view: the curve meets itself (a repeated
                # point, a segment run back over): resolve it by moving its vertices by
                # 1e-6 (then 1e-5) of its size in a fixed pseudo-random pattern; strands that
                # then pass within 20 times that distance of each other still count as meeting
                amplitude = extent * 10.0 ** (attempt // (_JITTER.shape[0] + 1) - 7)
                source = _perturbed(points, amplitude)
                tol = max(tol_h, 20.0 * amplitude)
            if turn > 0:                     # turn the view by ~1e-6 rad off the degeneracy
                jx = ux + 1e-6 * _JITTER[turn - 1, 0]
                jy = uy + 1e-6 * _JITTER[turn - 1, 1]
                jz = uz + 1e-6 * _JITTER[turn - 1, 2]
                inv = 1.0 / math.sqrt(jx * jx + jy * jy + jz * jz)
                _project(source, jx * inv, jy * inv, jz * inv, top_last, px, py, h)
            else:
                _project(source, ux, uy, uz, top_last, px, py, h)
            nc, degenerate = _crossings(source, px, py, h, top_from, tol, seg_a, seg_b,
                                        par_a, par_b, a_over, sign)
            if not degenerate:
                break
        _gauss_code(nc, seg_a, seg_b, par_a, par_b, a_over, cid, over)
        length = 2 * nc
        if simplify:
            length = _reduce(length, cid, over, sign, max(nc, 1))
        n_cross_out[k] = length // 2
        det = abs(_determinant_at(length, cid, over, sign, ids, -1.0 + 0.0j).real)
        dets[k] = np.int64(np.round(det))
        if dets[k] == 1 or not full:
            lengths[k] = 1 if dets[k] == 1 else _UNRESOLVED
            coefs[k, 0] = 1
        else:
            lengths[k] = _polynomial(length, cid, over, sign, ids, coefs[k])


# --- closures ----------------------------------------------------------------------------------
def _rng(seed) -> np.random.Generator:
    """The closures' generator: a Generator as given, an int seeds one, None means seed 0 (so
    that a curve always gets the same answer unless another seed is asked for)."""
    if isinstance(seed, np.random.Generator):
        return seed
    if seed is None:
        return np.random.default_rng(0)
    return np.random.default_rng(check_int("seed", seed, lo=0))


def _directions(rng: np.random.Generator, k: int) -> np.ndarray:
    """k directions uniform on the unit sphere."""
    v = rng.normal(size=(k, 3))
    norm = np.linalg.norm(v, axis=1)
    while np.any(norm < 1e-12):          # probability zero, but never divide by zero
        bad = norm < 1e-12
        v[bad] = rng.normal(size=(int(bad.sum()), 3))
        norm = np.linalg.norm(v, axis=1)
    return np.ascontiguousarray(v / norm[:, None])


def _dedupe(curve: np.ndarray) -> np.ndarray:
    """The curve without consecutive repeated vertices (zero-length segments carry nothing)."""
    keep = np.ones(len(curve), dtype=bool)
    keep[1:] = np.any(curve[1:] != curve[:-1], axis=1)
    return np.ascontiguousarray(curve[keep])


def minimally_interfering_closure(curve: np.ndarray) -> np.ndarray:
    """The closed polygon of the minimally interfering closure (Tubiana et al. 2011).

    Ends closer to each other than the sum of their distances to the convex hull are joined by
    a straight segment (the returned polygon is the curve itself, its last vertex joining the
    first). Otherwise each end goes out along the outward normal of its nearest hull face to 10
    hull radii, and the two far points are joined along a great circle of that sphere in steps
    of at most 20 degrees, which stays outside the hull. Degenerate hulls (straight or planar
    curves) are joined directly.
    """
    from scipy.spatial import ConvexHull, QhullError

    curve = np.ascontiguousarray(curve, dtype=np.float64)
    tail, head = curve[0], curve[-1]
    try:
        hull = ConvexHull(curve)
    except (QhullError, ValueError):
        return curve
    normals, offsets = hull.equations[:, :3], hull.equations[:, 3]
    depth_tail = -(normals @ tail + offsets)          # >= 0 inside
    depth_head = -(normals @ head + offsets)
    ft, fh = int(np.argmin(depth_tail)), int(np.argmin(depth_head))
    if np.linalg.norm(head - tail) <= max(depth_tail[ft], 0.0) + max(depth_head[fh], 0.0):
        return curve
    centre = curve[hull.vertices].mean(axis=0)
    radius = float(np.max(np.linalg.norm(curve[hull.vertices] - centre, axis=1)))
    far = 10.0 * max(radius, 1e-300)
    p_head = head + far * normals[fh]
    p_tail = tail + far * normals[ft]
    a, b = p_head - centre, p_tail - centre
    ra, rb = np.linalg.norm(a), np.linalg.norm(b)
    ua, ub = a / ra, b / rb
    angle = math.acos(float(np.clip(ua @ ub, -1.0, 1.0)))
    steps = max(1, int(math.ceil(angle / math.radians(20.0))))
    axis = np.cross(ua, ub)
    if np.linalg.norm(axis) < 1e-9:                   # antiparallel (or equal): any great circle
        helper = np.eye(3)[int(np.argmin(np.abs(ua)))]
        axis = np.cross(ua, helper)
    axis /= np.linalg.norm(axis)
    perp = np.cross(axis, ua)
    arc = [centre + (ra + (rb - ra) * k / steps)
           * (math.cos(angle * k / steps) * ua + math.sin(angle * k / steps) * perp)
           for k in range(steps + 1)]
    return np.ascontiguousarray(np.vstack([curve, np.array(arc)]))


# --- test curves ----------------------------------------------------------------------------------
# (parametrisation of the closed knot, the parameter where it is cut open: a point of largest
# distance from the z axis, so that straight tails along the tangent there stay outside it)
_KNOT_CURVES = {
    "3_1": (lambda t: np.c_[np.sin(t) + 2 * np.sin(2 * t), np.cos(t) - 2 * np.cos(2 * t),
                            -np.sin(3 * t)], np.pi / 3),
    "4_1": (lambda t: np.c_[(2 + np.cos(2 * t)) * np.cos(3 * t),
                            (2 + np.cos(2 * t)) * np.sin(3 * t), np.sin(4 * t)], 0.0),
    "5_1": (lambda t: np.c_[(2 + np.cos(5 * t)) * np.cos(2 * t),
                            (2 + np.cos(5 * t)) * np.sin(2 * t), -np.sin(5 * t)], 0.0),
}


def tied_knot(kind: str = "3_1", n_knot: int = 60, n_tail: int = 10, *,
              mirror: bool = False) -> np.ndarray:
    """An open curve with a knot tied in it: ``n_tail`` straight tail vertices, ``n_knot`` on
    the knot (vertices n_tail .. n_tail + n_knot - 1), ``n_tail`` more tail vertices.

    ``kind`` is "3_1" (trefoil), "4_1" (figure eight) or "5_1" (cinquefoil); the knot is about
    6 units across, cut open where it is furthest from its axis, and the tails run straight out
    along the tangent there, in the knot's own vertex spacing. ``mirror`` reflects z.
    """
    kind = check_choice("kind", kind, tuple(_KNOT_CURVES))
    n_knot = check_int("n_knot", n_knot, lo=8)
    n_tail = check_int("n_tail", n_tail, lo=0)
    shape, cut = _KNOT_CURVES[kind]
    gap = 0.03                                  # the cut's two ends stay apart
    knot = shape(np.linspace(cut + gap, cut + 2.0 * np.pi - gap, n_knot))
    if mirror:
        knot[:, 2] *= -1.0
    step = float(np.mean(np.linalg.norm(np.diff(knot, axis=0), axis=1)))
    direction = knot[-1] - knot[0]
    direction[2] = 0.0
    direction /= np.linalg.norm(direction)
    k = np.arange(1, n_tail + 1)[:, None] * step
    tail = knot[0] - direction * k[::-1]
    head = knot[-1] + direction * k
    return np.ascontiguousarray(np.vstack([tail, knot, head]))


# --- results -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class KnotType:
    """The knot type of an open curve over its closures.

    ``knot_type`` is the dominant type ("0_1" the unknot, "3_1" the trefoil, "4_1" the figure
    eight, ...; an Alexander polynomial outside the table is named ``"alexander(1,-2,...)"`` and
    one that could not be resolved ``"det=D"``), ``probability`` the fraction of closures giving
    it, ``counts`` every type seen, ``alexander`` the dominant type's polynomial (coefficients,
    lowest power first; empty where only the determinant is known) and ``determinant``
    |Delta(-1)|.
    """

    knot_type: str
    probability: float
    closures: int
    counts: dict = field(default_factory=dict)
    alexander: tuple = ()
    determinant: int = 1
    closure: str = "random"

    @property
    def knotted(self) -> bool:
        return self.knot_type != UNKNOT


@dataclass(frozen=True)
class KnottedArc:
    """The shortest sub-arc ``curve[start : stop + 1]`` carrying the knot (vertex indices)."""

    start: int
    stop: int
    knot_type: str
    probability: float

    @property
    def n_vertices(self) -> int:
        return self.stop - self.start + 1


def _name(length: int, coef: np.ndarray, det: int) -> tuple[str, tuple]:
    if length == _UNRESOLVED:
        return (UNKNOT, (1,)) if det == 1 else (f"det={det}", ())
    poly = tuple(int(c) for c in coef[:length])
    name = ALEXANDER_TABLE.get(poly)
    if name is None:
        name = "alexander(" + ",".join(str(c) for c in poly) + ")"
    return name, poly


def _classify(points: np.ndarray, views: np.ndarray, top_last: bool, simplify: bool = True):
    k = views.shape[0]
    dets = np.empty(k, dtype=np.int64)
    lengths = np.empty(k, dtype=np.int64)
    coefs = np.zeros((k, _MAX_COEF), dtype=np.int64)
    n_cross = np.empty(k, dtype=np.int64)
    _closure_invariants(points, views, top_last, simplify, True, dets, lengths, coefs, n_cross)
    names, polys, det_of = [], {}, {}
    for i in range(k):
        name, poly = _name(int(lengths[i]), coefs[i], int(dets[i]))
        names.append(name)
        polys.setdefault(name, poly)
        det_of.setdefault(name, int(dets[i]))
    return names, polys, det_of


def _result(names, polys, det_of, closure) -> KnotType:
    counts: dict[str, int] = {}
    for name in names:
        counts[name] = counts.get(name, 0) + 1
    # the most frequent type; ties go to the unknot, then to the simpler name
    best = max(counts, key=lambda s: (counts[s], s == UNKNOT, -len(s), s))
    return KnotType(knot_type=best, probability=counts[best] / len(names), closures=len(names),
                    counts=dict(sorted(counts.items(), key=lambda kv: -kv[1])),
                    alexander=polys[best], determinant=det_of[best], closure=closure)


def _knot_type_checked(curve: np.ndarray, closures: int, rng, closure: str) -> KnotType:
    curve = _dedupe(curve)
    if len(curve) < 4:                           # at most 2 segments and a closure: no crossings
        n = closures if closure == "random" else 1
        return KnotType(UNKNOT, 1.0, n, {UNKNOT: n}, (1,), 1, closure)
    if np.max(np.abs(curve[0] - curve[-1])) <= 1e-9 * np.ptp(curve, axis=0).max():
        # a closed curve given with its first point repeated: one knot type, whatever the view
        names, polys, dets = _classify(curve[:-1], _directions(rng, 1), False)
        return _result(names, polys, dets, "closed")
    if closure == "random":
        names, polys, dets = _classify(curve, _directions(rng, closures), True)
    else:
        polygon = minimally_interfering_closure(curve)
        names, polys, dets = _classify(polygon, _directions(rng, 1), False)
    return _result(names, polys, dets, closure)


def knot_type(curve, closures: int = 100, seed=None, *, closure: str = "random") -> KnotType:
    """The knot type of an open curve: the dominant type over its closures and its probability.

    ``curve`` is an (n, 3) polyline. ``closure="random"`` closes it ``closures`` times through
    points uniform on a sphere at infinity (directions drawn from ``seed``: an int, a
    ``numpy.random.Generator``, or None for seed 0); ``closure="mi"`` uses the one minimally
    interfering closure. Each closure's Alexander polynomial names its type (``ALEXANDER_TABLE``).

    >>> t = np.linspace(0.0, 2.0 * np.pi, 61)
    >>> ring = np.c_[np.sin(t) + 2 * np.sin(2 * t), np.cos(t) - 2 * np.cos(2 * t), -np.sin(3 * t)]
    >>> knot_type(ring).knot_type
    '3_1'
    >>> knot_type(np.c_[t, 0 * t, 0 * t]).knot_type
    '0_1'
    """
    curve = as_curve("curve", curve)
    closures = check_int("closures", closures, lo=1, hi=1_000_000)
    closure = check_choice("closure", closure, CLOSURES)
    return _knot_type_checked(curve, closures, _rng(seed), closure)


def knotted_arc(curve, closures: int = 100, seed=None, *, closure: str = "random",
                threshold: float = 0.5, knot: KnotType | None = None) -> KnottedArc | None:
    """The shortest sub-arc of ``curve`` whose own knot type is the whole curve's, or None.

    A sub-arc is open too, so it is typed like the curve (``closures``, ``closure``; the same
    closure directions for every sub-arc, drawn once from ``seed``); it carries the knot when
    that type has probability >= ``threshold`` (for ``closure="mi"``: its one closure). The
    search keeps a window [start, stop] and moves stop forward until the window is knotted, then
    start forward while it stays knotted (at most 2 n windows): exact when every arc that
    contains a knotted arc is knotted too, which holds for the knots of worms but not for a
    slipknot, whose knotted core sits inside an unknotted arc. Returns None for an unknot.
    """
    curve = as_curve("curve", curve)
    closures = check_int("closures", closures, lo=1, hi=1_000_000)
    closure = check_choice("closure", closure, CLOSURES)
    threshold = check_range("threshold", threshold, 0.0, 1.0, lo_open=True)
    rng = _rng(seed)
    state = rng.bit_generator.state
    whole = knot if knot is not None else _knot_type_checked(curve, closures, rng, closure)
    if not whole.knotted:
        return None
    n = len(curve)
    views = None
    if closure == "random":
        rng.bit_generator.state = state          # the same directions as the whole curve
        views = _directions(rng, closures)
    else:
        views = _directions(rng, 1)

    def typed(i: int, j: int) -> float:
        arc = _dedupe(curve[i:j + 1])
        if len(arc) < 4:
            return 0.0
        if closure == "random":
            names, _, _ = _classify(arc, views, True)
        else:
            names, _, _ = _classify(minimally_interfering_closure(arc), views, False)
        return names.count(whole.knot_type) / len(names)

    best = None
    start = 0
    for stop in range(3, n):
        while stop - start >= 3:
            p = typed(start, stop)
            if p < threshold:
                break
            if best is None or stop - start < best.stop - best.start:
                best = KnottedArc(start, stop, whole.knot_type, p)
            start += 1
    return best


# --- over time -----------------------------------------------------------------------------------
@dataclass(frozen=True)
class KnotKymograph:
    """Where one worm is knotted, frame by frame (Fig. S15B, C).

    ``knotted`` is (frames, n_vertices) bool (vertex k of frame f lies on the knotted arc),
    ``types`` the knot type of each frame ("0_1" where unknotted), ``arcs`` (frames, 2) the
    knotted arc's first and last vertex (-1, -1 where none), ``probability`` the knot type's
    probability, ``times`` the frame times (s) or frame indices, ``frames`` the frame indices.
    """

    worm: int
    times: np.ndarray
    frames: np.ndarray
    knotted: np.ndarray
    types: tuple
    arcs: np.ndarray
    probability: np.ndarray
    time_unit: str = "s"

    @property
    def knotted_fraction(self) -> float:
        """Fraction of frames in which the worm is knotted."""
        return float(np.mean(self.arcs[:, 0] >= 0)) if len(self.arcs) else 0.0

    def episodes(self) -> list[tuple[int, int, str]]:
        """Runs of consecutive knotted frames of one type: (first frame, last frame, type)."""
        runs = []
        for k, kind in enumerate(self.types):
            if kind == UNKNOT:
                continue
            if runs and runs[-1][2] == kind and self.types[k - 1] == kind:
                runs[-1][1] = int(self.frames[k])
            else:
                runs.append([int(self.frames[k]), int(self.frames[k]), kind])
        return [tuple(r) for r in runs]

    def plot(self, path: str | Path, title: str | None = None) -> Path:
        """Draw the space-time diagram: time across, arc position (tail to head) up; yellow
        where the worm is knotted, blue where not."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        from matplotlib.colors import ListedColormap

        path = Path(path)
        fig, ax = plt.subplots(figsize=(7.0, 3.2))
        t = np.asarray(self.times, dtype=float)
        if len(t) > 1:
            step = np.diff(t)
            edges = np.concatenate([[t[0] - step[0] / 2], t[:-1] + step / 2,
                                    [t[-1] + step[-1] / 2]])
        else:
            edges = np.array([t[0] - 0.5, t[0] + 0.5]) if len(t) else np.array([0.0, 1.0])
        n_v = self.knotted.shape[1]
        s = np.linspace(0.0, 1.0, n_v + 1)
        ax.pcolormesh(edges, s, self.knotted.T.astype(float),
                      cmap=ListedColormap(["#2c5fa8", "#f5d000"]), vmin=0.0, vmax=1.0,
                      shading="flat")
        ax.set_xlabel(f"time ({self.time_unit})" if self.time_unit else "frame")
        ax.set_ylabel("arc position s / L (tail 0, head 1)")
        ax.set_title(title or f"worm {self.worm}: knotted (yellow) / unknotted (blue)")
        fig.tight_layout()
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=120)
        plt.close(fig)
        return path


def _positions_of(trajectory) -> tuple[np.ndarray, np.ndarray | None]:
    """(frames, N, n, 3) positions and the times (or None) of a Trajectory-like object or an
    array; imported lazily so that topology never imports the simulator."""
    if hasattr(trajectory, "positions"):
        positions = trajectory.positions
        times = getattr(trajectory, "times", None)
    else:
        positions, times = trajectory, None
    # numbers only (not complex, not ragged), as C-contiguous float64
    positions = as_real_array("trajectory", positions, finite=False,
                              what="numeric positions (frames, N, n, 3)")
    if positions.ndim == 3:                     # (frames, n, 3): one worm
        positions = positions[:, None]
    if positions.ndim != 4 or positions.shape[-1] != 3 or positions.shape[2] < 2 \
            or positions.shape[0] < 1:
        raise ValueError(f"trajectory positions must have shape (frames, N, n, 3) or "
                         f"(frames, n, 3), got {positions.shape}")
    if times is not None:
        times = np.asarray(times, dtype=np.float64).reshape(-1)
        if times.shape[0] != positions.shape[0]:
            times = None
    return positions, times


def knot_kymograph(trajectory, worm: int, closures: int = 100, seed=None, *,
                   closure: str = "random", threshold: float = 0.5, every: int = 1,
                   progress: bool | None = None) -> KnotKymograph:
    """The knotted portion of worm ``worm`` in every ``every``-th frame of a trajectory.

    ``trajectory`` is a ``wormenv.sim.Trajectory``, ``wormenv.io`` Centrelines, or an array of
    shape (frames, N, n, 3) (or (frames, n, 3) for one worm) in any length unit. Each frame's
    worm is typed by ``knot_type`` (its own closures, drawn from one generator seeded by
    ``seed``, so the whole kymograph is reproducible); a frame whose dominant type is knotted
    with probability >= ``threshold`` gets its ``knotted_arc``. A tqdm bar shows for long runs
    (``progress=None``: more than 50 frames).
    """
    positions, times = _positions_of(trajectory)
    worm = check_int("worm", worm, lo=-positions.shape[1], hi=positions.shape[1] - 1)
    worm %= positions.shape[1]
    closures = check_int("closures", closures, lo=1, hi=1_000_000)
    closure = check_choice("closure", closure, CLOSURES)
    threshold = check_range("threshold", threshold, 0.0, 1.0, lo_open=True)
    every = check_int("every", every, lo=1)
    rng = _rng(seed)
    frames = np.arange(0, positions.shape[0], every)
    n_v = positions.shape[2]
    knotted = np.zeros((len(frames), n_v), dtype=bool)
    arcs = np.full((len(frames), 2), -1, dtype=np.int64)
    prob = np.zeros(len(frames))
    types = []
    from tqdm import tqdm

    show = len(frames) > 50 if progress is None else bool(progress)
    for row, f in enumerate(tqdm(frames, disable=not show, file=sys.stderr, desc="knots")):
        curve = as_curve(f"trajectory frame {f}, worm {worm}", positions[f, worm])
        state = rng.bit_generator.state
        kt = _knot_type_checked(curve, closures, rng, closure)
        prob[row] = kt.probability
        kind = UNKNOT
        if kt.knotted and kt.probability >= threshold:
            after = rng.bit_generator.state
            rng.bit_generator.state = state      # the arcs see the frame's own directions
            arc = knotted_arc(curve, closures, rng, closure=closure, threshold=threshold,
                              knot=kt)
            rng.bit_generator.state = after
            if arc is not None:
                knotted[row, arc.start:arc.stop + 1] = True
                arcs[row] = (arc.start, arc.stop)
                kind = kt.knot_type
        types.append(kind)
    unit = "s"
    if times is None:
        times_out, unit = frames.astype(float), ""
    else:
        times_out = times[frames]
    return KnotKymograph(worm=worm, times=times_out, frames=frames, knotted=knotted,
                         types=tuple(types), arcs=arcs, probability=prob, time_unit=unit)


# --- command line ------------------------------------------------------------------------------
def register(subparsers) -> None:
    """``wormenv knots FILE [--worm K --out kymo.png]``."""
    p = subparsers.add_parser(
        "knots", help="knots in the worms of a .mat/.npz run; kymograph of one worm",
        description="Knot type of every worm in every frame (random closures, Alexander "
                    "polynomial; supplement sec. 4.1, Fig. S15). With --worm, the knotted arc "
                    "of that worm over time, drawn with --out (yellow knotted, blue not).")
    p.add_argument("file", help="centrelines: an authors' .mat (W or W0) or a wormenv .npz")
    p.add_argument("--worm", type=int, default=None, help="one worm (default: all, a table)")
    p.add_argument("--out", default=None, help="kymograph figure (.png, .pdf); needs --worm")
    p.add_argument("--closures", type=int, default=100, help="closures per curve (default 100)")
    p.add_argument("--closure", choices=CLOSURES, default="random",
                   help="random (sphere at infinity) or mi (minimally interfering)")
    p.add_argument("--seed", type=int, default=0, help="seed of the closure directions")
    p.add_argument("--every", type=int, default=1, help="every k-th frame (default 1)")
    p.set_defaults(func=_knots_command)


def _knots_command(args) -> int:
    from wormenv.io import read_centrelines

    data = read_centrelines(args.file)
    if args.out is not None and args.worm is None:
        raise ValueError("--out draws one worm's kymograph: give --worm")
    n_worms = data.positions.shape[1]
    worms = range(n_worms) if args.worm is None else [args.worm]
    print(f"{data.source}  {data.n_frames} frames  N = {n_worms}  closures = {args.closures} "
          f"({args.closure})  every {args.every}")
    print(f"{'worm':>5} {'knotted frames':>15} {'longest run':>12} {'types'}")
    for w in worms:
        kymo = knot_kymograph(data, w, args.closures, args.seed, closure=args.closure,
                              every=args.every, progress=data.n_frames > 50)
        runs = kymo.episodes()
        longest = max((b - a) // args.every + 1 for a, b, _ in runs) if runs else 0
        kinds = sorted({t for _, _, t in runs})
        knotted = int(np.sum(kymo.arcs[:, 0] >= 0))
        print(f"{kymo.worm:>5} {knotted:>8} / {len(kymo.frames):<5} {longest:>12} "
              f"{','.join(kinds) or '-'}")
        for a, b, t in runs:
            print(f"      {t}: frames {a}-{b}")
        if args.out is not None:
            print(f"wrote {kymo.plot(args.out)}")
    return 0
