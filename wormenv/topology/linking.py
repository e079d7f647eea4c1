"""Gauss linking integral of open polylines: linking number, writhe and the linking matrix.

Supplement eq. 1 defines the (open-curve) linking number as the Gauss double integral

    Lk(g1, g2) = 1/(4 pi) int ds dsigma (g1(s) - g2(sigma)) . (g1' x g2') / |g1 - g2|^3 .

For two straight segments p0->p1 (curve a) and q0->q1 (curve b) the integral is exactly the
signed solid angle of the spherical quadrilateral traced by the unit vectors from the points of
one segment to the points of the other, divided by 4 pi (the area-of-spherical-polygons method
the supplement cites; Klenin and Langowski 2000). We write that quadrilateral as two triangles,
each by the van Oosterom-Strackee formula

    tan(Omega / 2) = u1 . (u2 x u3) / (1 + u1.u2 + u1.u3 + u2.u3)      (|u_k| = 1),

which stays at machine precision for the nearly coplanar segment pairs of worms lying side by
side (the arcsin form loses about sqrt(eps) there). The two half-angles are added by
multiplying the complex numbers D + iN; the quadrilateral of two straight segments never
subtends more than a hemisphere (|Omega| < 2 pi), so the product's argument is the sum itself,
not the sum modulo 2 pi. Four grid rows then share one atan2 (``_cell_rows4``).

Sign convention (tested): eq. 1 as written, right-handed: a curve running along +z through a
loop that turns counterclockwise about +z has Lk = +1. Lk(a, b) = Lk(b, a); reversing either
curve or mirroring space flips the sign.

The unit vectors u_ij = (b_j - a_i) / |b_j - a_i| live on the (n+1) x (m+1) vertex grid and
are shared by the four segment pairs around each vertex pair; the cell loop is branch-free
arithmetic (with a polynomial atan2) that LLVM vectorises. Coincident vertices give u = 0 and
a zero contribution, so touching, intersecting, collinear or zero-length segments give finite
numbers (an intersecting pair has no well-defined Lk; the result is then one of its limits).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from wormenv.topology.curves import as_curve, pack_curves

# atan(s) = s + s z P(z), z = s^2, on |s| <= tan(pi/8): least-squares fit on Chebyshev nodes in
# 50-digit arithmetic; the error is below 6e-17 (half an ulp of pi/4).
_A0 = -0.3333333333333325
_A1 = 0.19999999999901275
_A2 = -0.14285714266539506
_A3 = 0.11111109662900268
_A4 = -0.09090853344129342
_A5 = 0.07691068361407245
_A6 = -0.06649743882366685
_A7 = 0.05737080629289906
_A8 = -0.04485655846626989
_A9 = 0.022780530526983894
_TAN_PI_8 = 0.41421356237309503
_PI = math.pi
_HALF_PI = 0.5 * math.pi
_QUARTER_PI = 0.25 * math.pi
_TWO_PI = 2.0 * math.pi


@njit(cache=True)
def _atan2(y, x):
    """atan2 by octant reduction and a polynomial: selects only, so loops calling it vectorise."""
    ax = abs(x)
    ay = abs(y)
    swap = ay > ax
    big_side = ay if swap else ax
    small_side = ax if swap else ay
    # beyond tan(pi/8) use atan(t) = pi/4 + atan((t - 1) / (t + 1)), t = small / big
    past = small_side > _TAN_PI_8 * big_side
    num = small_side - big_side if past else small_side
    den = small_side + big_side if past else big_side
    den = den if den > 0.0 else 1.0           # x = y = 0 -> 0
    s = num / den
    z = s * s
    p = _A9
    p = p * z + _A8
    p = p * z + _A7
    p = p * z + _A6
    p = p * z + _A5
    p = p * z + _A4
    p = p * z + _A3
    p = p * z + _A2
    p = p * z + _A1
    p = p * z + _A0
    r = s + s * z * p
    r = r + _QUARTER_PI if past else r
    r = _HALF_PI - r if swap else r
    r = _PI - r if x < 0.0 else r
    return -r if y < 0.0 else r


@njit(cache=True)
def _unit_grid(a, b, ux, uy, uz, bt):
    """u_ij = (b_j - a_i) / |b_j - a_i| into the first (n_a, n_b) block of ux, uy, uz.

    Points closer than 1e-150 count as coincident (u = 0, so their cells contribute nothing).
    """
    nb = b.shape[0]
    for j in range(nb):
        bt[0, j] = b[j, 0]
        bt[1, j] = b[j, 1]
        bt[2, j] = b[j, 2]
    for i in range(a.shape[0]):
        px = a[i, 0]
        py = a[i, 1]
        pz = a[i, 2]
        for j in range(nb):
            dx = bt[0, j] - px
            dy = bt[1, j] - py
            dz = bt[2, j] - pz
            d2 = dx * dx + dy * dy + dz * dz
            inv = 1.0 / np.sqrt(d2) if d2 > 1e-300 else 0.0
            ux[i, j] = dx * inv
            uy[i, j] = dy * inv
            uz[i, j] = dz * inv


@njit(cache=True)
def _cell_phase(ax, ay, az, bx, by, bz, cx, cy, cz, dx, dy, dz):
    """(Re, Im) of a complex number whose argument is Omega/2 of one grid cell.

    Corners u00 = a, u01 = b, u10 = c, u11 = d; the quadrilateral is split along the diagonal
    u00-u11 into the triangles (u00, u01, u11) and (u00, u11, u10), whose van Oosterom-Strackee
    terms d_k + i n_k multiply to add their half-angles. Coincident points (a zero vector) give
    a phase of 0 or a zero number, which the callers read as 0.
    """
    # cross product along the shared diagonal, u00 x u11
    kx = ay * dz - az * dy
    ky = az * dx - ax * dz
    kz = ax * dy - ay * dx
    ad = ax * dx + ay * dy + az * dz
    n1 = -(bx * kx + by * ky + bz * kz)     # u00 . (u01 x u11)
    n2 = cx * kx + cy * ky + cz * kz        # u00 . (u11 x u10)
    d1 = 1.0 + (ax * bx + ay * by + az * bz) + ad + (bx * dx + by * dy + bz * dz)
    d2 = 1.0 + ad + (ax * cx + ay * cy + az * cz) + (dx * cx + dy * cy + dz * cz)
    return d1 * d2 - n1 * n2, n1 * d2 + n2 * d1


@njit(cache=True)
def _octant_centre(x, y):
    """The centre of the octant holding arg(x + iy): within pi/8 of the argument itself."""
    r = 3.0 * _QUARTER_PI / 2.0 if abs(y) > abs(x) else _QUARTER_PI / 2.0
    r = _PI - r if x < 0.0 else r
    return -r if y < 0.0 else r


@njit(cache=True)
def _cell_row(ux, uy, uz, i, j0, n, acc):
    """Add Omega/2 of cells (i, j0 .. j0 + n - 1) to acc[j].

    ``acc`` is per column so that the loop carries no serial sum and vectorises without
    fast-math. The grids are indexed in place, with scalars passed down: numba reference-counts
    every array view or array argument, which costs more than a short row of cells.
    """
    # unsigned column indices: numba then drops its negative-index test, which would
    # otherwise keep LLVM from vectorising the loop
    first = np.uint64(j0)
    one = np.uint64(1)
    for k in range(n):
        j = first + np.uint64(k)
        jn = j + one
        x, y = _cell_phase(ux[i, j], uy[i, j], uz[i, j], ux[i, jn], uy[i, jn], uz[i, jn],
                           ux[i + 1, j], uy[i + 1, j], uz[i + 1, j],
                           ux[i + 1, jn], uy[i + 1, jn], uz[i + 1, jn])
        # arg((d1 + i n1)(d2 + i n2)) = Omega_1/2 + Omega_2/2, exact since |Omega| < 2 pi
        acc[j] += _atan2(y, x)


@njit(cache=True)
def _cell_rows4(ux, uy, uz, i, j0, n, self_pairs, acc):
    """Cells (i .. i+3, j) for j0 <= j < j0 + n, with one atan2 for every four cells.

    The four phases are multiplied; the argument of the product is their sum only modulo
    2 pi, so the sum of the four octant centres (each within pi/8 of its cell's phase, so the
    sum within pi/2 of the true total) picks the multiple of 2 pi. With ``self_pairs`` the
    rows start at column j0 = i + 2, and the cells (i + c, j0 + k) with k < c are neighbours:
    they count as 1 + 0i.
    """
    # unsigned column indices: numba then drops its negative-index test, which would
    # otherwise keep LLVM from vectorising the loop
    first = np.uint64(j0)
    one = np.uint64(1)
    for k in range(n):
        j = first + np.uint64(k)
        jn = j + one
        x0, y0 = _cell_phase(ux[i, j], uy[i, j], uz[i, j],
                             ux[i, jn], uy[i, jn], uz[i, jn],
                             ux[i + 1, j], uy[i + 1, j], uz[i + 1, j],
                             ux[i + 1, jn], uy[i + 1, jn], uz[i + 1, jn])
        x1, y1 = _cell_phase(ux[i + 1, j], uy[i + 1, j], uz[i + 1, j],
                             ux[i + 1, jn], uy[i + 1, jn], uz[i + 1, jn],
                             ux[i + 2, j], uy[i + 2, j], uz[i + 2, j],
                             ux[i + 2, jn], uy[i + 2, jn], uz[i + 2, jn])
        x2, y2 = _cell_phase(ux[i + 2, j], uy[i + 2, j], uz[i + 2, j],
                             ux[i + 2, jn], uy[i + 2, jn], uz[i + 2, jn],
                             ux[i + 3, j], uy[i + 3, j], uz[i + 3, j],
                             ux[i + 3, jn], uy[i + 3, jn], uz[i + 3, jn])
        x3, y3 = _cell_phase(ux[i + 3, j], uy[i + 3, j], uz[i + 3, j],
                             ux[i + 3, jn], uy[i + 3, jn], uz[i + 3, jn],
                             ux[i + 4, j], uy[i + 4, j], uz[i + 4, j],
                             ux[i + 4, jn], uy[i + 4, jn], uz[i + 4, jn])
        # a zero phase (coincident points) or a masked neighbour pair counts as 1 + 0i
        skip1 = (x1 == 0.0 and y1 == 0.0) or (self_pairs and k < 1)
        skip2 = (x2 == 0.0 and y2 == 0.0) or (self_pairs and k < 2)
        skip3 = (x3 == 0.0 and y3 == 0.0) or (self_pairs and k < 3)
        x0 = 1.0 if x0 == 0.0 and y0 == 0.0 else x0
        x1 = 1.0 if skip1 else x1
        y1 = 0.0 if skip1 else y1
        x2 = 1.0 if skip2 else x2
        y2 = 0.0 if skip2 else y2
        x3 = 1.0 if skip3 else x3
        y3 = 0.0 if skip3 else y3
        centre = (_octant_centre(x0, y0) + _octant_centre(x1, y1) + _octant_centre(x2, y2)
                  + _octant_centre(x3, y3))
        px = x0 * x1 - y0 * y1
        py = x0 * y1 + y0 * x1
        qx = x2 * x3 - y2 * y3
        qy = x2 * y3 + y2 * x3
        angle = _atan2(px * qy + py * qx, px * qx - py * qy)
        acc[j] += angle + _TWO_PI * np.floor((centre - angle) / _TWO_PI + 0.5)


@njit(cache=True)
def _grid_half_angles(ux, uy, uz, na, nb, self_pairs, acc):
    """Sum of Omega/2 over the segment pairs of the (na, nb) vertex grid.

    With ``self_pairs`` (writhe) only cells j >= i + 2 count: a segment with itself or with its
    neighbour is coplanar and contributes nothing. Rows go four at a time, the rest one by one.
    """
    ns = nb - 1
    for j in range(ns):
        acc[j] = 0.0
    i = 0
    while i + 4 <= na - 1:
        j0 = i + 2 if self_pairs else 0
        if j0 >= ns:
            break
        _cell_rows4(ux, uy, uz, i, j0, ns - j0, self_pairs, acc)
        i += 4
    while i < na - 1:
        j0 = i + 2 if self_pairs else 0
        if j0 < ns:
            _cell_row(ux, uy, uz, i, j0, ns - j0, acc)
        i += 1
    total = 0.0
    for j in range(ns):
        total += acc[j]
    return total


@njit(cache=True)
def _workspace(nmax):
    return (np.empty((nmax, nmax)), np.empty((nmax, nmax)), np.empty((nmax, nmax)),
            np.empty((3, nmax)), np.empty(nmax))


@njit(cache=True)
def _gauss_sum(a, b, self_pairs, ux, uy, uz, bt, acc):
    """Eq. 1 for the polylines a and b (b is a when ``self_pairs``: the writhe)."""
    na = a.shape[0]
    nb = b.shape[0]
    _unit_grid(a, b, ux, uy, uz, bt)
    # the triangles above are oriented opposite to eq. 1's integrand, hence the minus sign;
    # the writhe counts each unordered pair twice, as the double integral does
    total = _grid_half_angles(ux, uy, uz, na, nb, self_pairs, acc)
    return (-2.0 if self_pairs else -1.0) * total / _TWO_PI


@njit(cache=True)
def _link_pairs(flat, offsets, pairs, out):
    """Lk of the packed curves for each row (i, j) of ``pairs`` (the writhe when i == j)."""
    nmax = 2
    for k in range(offsets.shape[0] - 1):
        nmax = max(nmax, offsets[k + 1] - offsets[k])
    ux, uy, uz, bt, acc = _workspace(nmax)
    for p in range(pairs.shape[0]):
        i = pairs[p, 0]
        j = pairs[p, 1]
        out[p] = _gauss_sum(flat[offsets[i]:offsets[i + 1]], flat[offsets[j]:offsets[j + 1]],
                            i == j, ux, uy, uz, bt, acc)


# one compiled entry point serves single pairs too (each numba entry point costs seconds of
# compilation on a cold cache)
_PAIR_01 = np.array([[0, 1]], dtype=np.int64)
_PAIR_00 = np.array([[0, 0]], dtype=np.int64)


def linking_number(a, b) -> float:
    """Gauss linking integral (eq. 1) of two open polylines a (n, 3) and b (m, 3).

    Exact for polylines (a sum of segment-pair solid angles); symmetric in a and b. For closed
    curves pass each with its first point repeated at the end: the result is then an integer.

    Accuracy: rounding errors stay near 1e-16 per segment pair unless a segment of length L
    passes within d << L of a vertex of the other curve, where they grow like 1e-16 (L/d)^2
    (1e-11 at L/d = 1000): the two triangles of such a pair span nearly antipodal directions.

    >>> import numpy as np
    >>> t = np.linspace(0, 2 * np.pi, 41)
    >>> ring = np.c_[np.cos(t), np.sin(t), 0 * t]               # counterclockwise about +z
    >>> axis = np.array([[0.0, 0.0, -3.0], [0.0, 0.0, 3.0]])    # along +z, through the ring
    >>> round(linking_number(axis, ring), 4)    # open curves; for a circle 3 / sqrt(10) = 0.9487
    0.9489
    >>> hopf = np.c_[1 + np.cos(t), 0 * t, np.sin(t)]
    >>> round(linking_number(ring, hopf), 12)
    -1.0
    """
    a = as_curve("a", a)
    b = as_curve("b", b)
    out = np.empty(1)
    _link_pairs(np.concatenate((a, b)), np.array([0, len(a), len(a) + len(b)]), _PAIR_01, out)
    return float(out[0])


def writhe(a) -> float:
    """Open writhe Wr(a) = Lk(a, a) (sec. 4.1): the Gauss integral over distinct segment pairs."""
    a = as_curve("a", a)
    out = np.empty(1)
    _link_pairs(a, np.array([0, len(a)]), _PAIR_00, out)
    return float(out[0])


def linking_matrix(curves) -> np.ndarray:
    """N x N matrix of Lk(curve_i, curve_j) off the diagonal and Wr(curve_i) on it."""
    flat, offsets = pack_curves("curves", curves)
    n = offsets.shape[0] - 1
    iu, ju = np.triu_indices(n)
    pairs = np.ascontiguousarray(np.stack([iu, ju], axis=1), dtype=np.int64)
    values = np.empty(pairs.shape[0])
    _link_pairs(flat, offsets, pairs, values)
    lk = np.zeros((n, n))
    lk[iu, ju] = values
    lk[ju, iu] = values
    return lk
