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
multiplying the complex numbers D + iN, so each segment pair costs one atan2; the quadrilateral
of two straight segments never subtends more than a hemisphere (|Omega| < 2 pi), so the
product's argument is the sum itself, not the sum modulo 2 pi.

Sign convention (tested): Lk(a, b) = Lk(b, a); reversing either curve or mirroring space flips
the sign; a right-handed Hopf link (two closed curves, each turning counterclockwise about the
other's direction, as the right-hand rule) has Lk = +1.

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
def _unit_row(px, py, pz, bx, by, bz, ux, uy, uz):
    """One grid row: unit vectors from the point p to every vertex of b (0 where they meet)."""
    for j in range(bx.shape[0]):
        dx = bx[j] - px
        dy = by[j] - py
        dz = bz[j] - pz
        d2 = dx * dx + dy * dy + dz * dz
        inv = 1.0 / np.sqrt(d2) if d2 > 0.0 else 0.0
        ux[j] = dx * inv
        uy[j] = dy * inv
        uz[j] = dz * inv


@njit(cache=True)
def _unit_grid(a, b, ux, uy, uz, bt):
    """u_ij = (b_j - a_i) / |b_j - a_i| into the first (n_a, n_b) block of ux, uy, uz."""
    nb = b.shape[0]
    for j in range(nb):
        bt[0, j] = b[j, 0]
        bt[1, j] = b[j, 1]
        bt[2, j] = b[j, 2]
    for i in range(a.shape[0]):
        _unit_row(a[i, 0], a[i, 1], a[i, 2], bt[0, :nb], bt[1, :nb], bt[2, :nb],
                  ux[i, :nb], uy[i, :nb], uz[i, :nb])


@njit(cache=True)
def _cell_row(r0x, r0y, r0z, r1x, r1y, r1z, acc):
    """Add Omega/2 of the segment pairs (i, j) along one grid row to acc[j].

    Rows r0 = u[i, :] and r1 = u[i+1, :] (length ns + 1 for ns cells). Cell (i, j) has corners u00 = r0[j], u01 = r0[j+1],
    u10 = r1[j], u11 = r1[j+1], split along the diagonal u00-u11 into the triangles
    (u00, u01, u11) and (u00, u11, u10). ``acc`` is per column so that the loop carries no
    serial sum and vectorises without fast-math; the loop starts at 0 so that numba knows the
    index is non-negative and drops its wrap-around test, which would block vectorisation.
    """
    for j in range(acc.shape[0]):
        ax = r0x[j]
        ay = r0y[j]
        az = r0z[j]
        bx = r0x[j + 1]
        by = r0y[j + 1]
        bz = r0z[j + 1]
        cx = r1x[j]
        cy = r1y[j]
        cz = r1z[j]
        dx = r1x[j + 1]
        dy = r1y[j + 1]
        dz = r1z[j + 1]
        # cross product along the shared diagonal, u00 x u11
        kx = ay * dz - az * dy
        ky = az * dx - ax * dz
        kz = ax * dy - ay * dx
        ad = ax * dx + ay * dy + az * dz
        n1 = -(bx * kx + by * ky + bz * kz)     # u00 . (u01 x u11)
        n2 = cx * kx + cy * ky + cz * kz        # u00 . (u11 x u10)
        d1 = 1.0 + (ax * bx + ay * by + az * bz) + ad + (bx * dx + by * dy + bz * dz)
        d2 = 1.0 + ad + (ax * cx + ay * cy + az * cz) + (dx * cx + dy * cy + dz * cz)
        # arg((d1 + i n1)(d2 + i n2)) = Omega_1/2 + Omega_2/2, exact since |Omega| < 2 pi
        acc[j] += _atan2(n1 * d2 + n2 * d1, d1 * d2 - n1 * n2)


@njit(cache=True)
def _grid_half_angles(ux, uy, uz, na, nb, self_pairs, acc):
    """Sum of Omega/2 over the segment pairs of the (na, nb) vertex grid.

    With ``self_pairs`` (writhe) only cells j >= i + 2 count: a segment with itself or with its
    neighbour is coplanar and contributes nothing.
    """
    ns = nb - 1
    for j in range(ns):
        acc[j] = 0.0
    for i in range(na - 1):
        j0 = i + 2 if self_pairs else 0
        if j0 < ns:
            _cell_row(ux[i, j0:nb], uy[i, j0:nb], uz[i, j0:nb], ux[i + 1, j0:nb],
                      uy[i + 1, j0:nb], uz[i + 1, j0:nb], acc[j0:ns])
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
def _link_pair(a, b):
    ux, uy, uz, bt, acc = _workspace(max(a.shape[0], b.shape[0]))
    return _gauss_sum(a, b, False, ux, uy, uz, bt, acc)


@njit(cache=True)
def _writhe_one(a):
    ux, uy, uz, bt, acc = _workspace(a.shape[0])
    return _gauss_sum(a, a, True, ux, uy, uz, bt, acc)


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


def linking_number(a, b) -> float:
    """Gauss linking integral (eq. 1) of two open polylines a (n, 3) and b (m, 3).

    Exact for polylines (a sum of segment-pair solid angles); symmetric in a and b. For closed
    curves pass each with its first point repeated at the end: the result is then an integer.

    >>> import numpy as np
    >>> t = np.linspace(0, 2 * np.pi, 65)
    >>> ring = np.c_[np.cos(t), np.sin(t), 0 * t]
    >>> axis = np.array([[0.0, 0.0, -1e6], [0.0, 0.0, 1e6]])
    >>> round(linking_number(axis, ring), 6)
    1.0
    """
    a = as_curve("a", a)
    b = as_curve("b", b)
    return float(_link_pair(a, b))


def writhe(a) -> float:
    """Open writhe Wr(a) = Lk(a, a) (sec. 4.1): the Gauss integral over distinct segment pairs."""
    return float(_writhe_one(as_curve("a", a)))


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
