"""Inter-worm friction of eq. 7a (and the twist friction torque of eq. 7b), supplement sec. 2.2.1.

Eq. 7a couples the velocities of two pieces of worm that are in contact,

    f_fric(s) = -zeta A int_{|sigma - s| > 2h} dsigma Theta[p(s, sigma)] (v(s) - v(sigma)) / |r|^c,

with c = 2. Discretised over vertex Voronoi lengths l_a, l_b (l0 each, also at the worm ends,
as in the authors' code) it is a pair term on vertices a, b:

    f_a = -zeta A c_ab (v_a - v_b),   f_b = -f_a,   c_ab = l_a l_b / |x_a - x_b|^2,

a weighted graph Laplacian in the velocities: symmetric, positive semi-definite, and free of any
net force, so it can be taken implicitly (the authors' scheme) or explicitly.

Which vertices are coupled, as the authors' code decides it: for every link pair (i, j) in
contact -- Theta[p] with p = 1 - |m_i - m_j| / (2 h) from the link midpoints -- the vertex pairs
(i, j) and (i + 1, j + 1). Pass ``h`` = the link contact radius h_eff (1.25 h) so that friction
acts exactly between links that press on each other, and a link pair list built with a cutoff of
at least 2 h (``broadphase.link_pairs``); neighbouring links along a worm are already absent
from it, which realises |sigma - s| > 2h.

The simulator passes ``h`` = h_eff x ``Fidelity.friction_range`` (`Consts.h_friction`). At 1
(the authors') friction grips only where midpoints come within 2 h_eff, which the soft ``paper``
contact reaches by letting worms overlap; closest-point contact holds touching links at a
closest distance of ~2 h_eff, their midpoints further apart still, so it needs a range above 1
to grip at all (docs/speed_accuracy.md, "Closest-point contact: the friction range").
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit
from scipy import sparse

from wormenv.periodic import open_box
from wormenv.sim.contact import link_midpoint_gap, vertex_gap

# |x_a - x_b| is floored at this fraction of 2h so that c_ab stays bounded for vertices that
# (unphysically) coincide; in contact they are ~2h apart.
_MIN_DISTANCE_FRACTION = 0.05


@njit(cache=True)
def _midpoint_gap2(x, wa, i, wb, j, box):
    r0, r1, r2 = link_midpoint_gap(x, wa, i, wb, j, box)
    return r0 * r0 + r1 * r1 + r2 * r2


@njit(cache=True)
def _friction_pairs(x, pairs, h, l0, box):
    """The body of :func:`friction_pairs`; ``box`` as in ``wormenv.periodic``."""
    n_vertices = x.shape[1]
    n_edges = n_vertices - 1
    contact2 = 4.0 * h * h
    floor2 = (_MIN_DISTANCE_FRACTION * 2.0 * h) ** 2
    m = pairs.shape[0]
    flat_a = np.empty(2 * m, dtype=np.int64)
    flat_b = np.empty(2 * m, dtype=np.int64)
    coefficient = np.empty(2 * m)
    count = 0
    for q in range(m):
        wa, i, wb, j = pairs[q, 0], pairs[q, 1], pairs[q, 2], pairs[q, 3]
        if _midpoint_gap2(x, wa, i, wb, j, box) >= contact2:
            continue
        for shift in range(2):
            ka = i + shift
            kb = j + shift
            # (i + 1, j + 1) is also the first pair of link pair (i + 1, j + 1): emit it here
            # only if that link pair is not in contact itself (or does not exist).
            if shift == 1 and ka < n_edges and kb < n_edges \
                    and _midpoint_gap2(x, wa, ka, wb, kb, box) < contact2:
                continue
            r0, r1, r2 = vertex_gap(x, wa, ka, wb, kb, box)
            r2sum = max(r0 * r0 + r1 * r1 + r2 * r2, floor2)
            flat_a[count] = wa * n_vertices + ka
            flat_b[count] = wb * n_vertices + kb
            coefficient[count] = l0 * l0 / r2sum
            count += 1
    return flat_a[:count], flat_b[:count], coefficient[:count]


@njit(cache=True)
def friction_pairs(x, pairs, h, l0, box=None):
    """Coupled vertex pairs of eq. 7a (c = 2) from the link pair list ``pairs``.

    Returns ``(flat_a, flat_b, coefficient)``: int64 flat vertex indices (w * n + k) with
    flat_a < flat_b, each pair once, and c_ab = l0^2 / |x_a - x_b|^2 (dimensionless). The caller
    applies -zeta A c_ab (v_a - v_b) on vertex a and the opposite on b.
    """
    return _friction_pairs(x, pairs, h, l0, open_box() if box is None else box)


@njit(cache=True)
def add_friction_forces(v, flat_a, flat_b, coefficient, zeta_area, forces):
    """forces += -zeta A c_ab (v_a - v_b) on a and the opposite on b (eq. 7a, explicit use).

    ``zeta_area`` is zeta A (g/s). Returns the dissipated power sum zeta A c (v_a - v_b)^2 >= 0.
    """
    n_vertices = v.shape[1]
    power = 0.0
    for q in range(flat_a.shape[0]):
        wa, ka = flat_a[q] // n_vertices, flat_a[q] % n_vertices
        wb, kb = flat_b[q] // n_vertices, flat_b[q] % n_vertices
        g = zeta_area * coefficient[q]
        for c in range(3):
            dv = v[wa, ka, c] - v[wb, kb, c]
            forces[wa, ka, c] -= g * dv
            forces[wb, kb, c] += g * dv
            power += g * dv * dv
    return power


def friction_laplacian(flat_a, flat_b, coefficient, n_total):
    """The (n_total, n_total) sparse matrix L with f = -zeta A (L (x) I_3) v from eq. 7a.

    L = sum_ab c_ab (e_a - e_b)(e_a - e_b)^T: symmetric, positive semi-definite, rows summing to
    zero (momentum is conserved). For assembling the implicit velocity solve.
    """
    flat_a = np.asarray(flat_a, dtype=np.int64)
    flat_b = np.asarray(flat_b, dtype=np.int64)
    c = np.asarray(coefficient, dtype=np.float64)
    rows = np.concatenate([flat_a, flat_b, flat_a, flat_b])
    cols = np.concatenate([flat_a, flat_b, flat_b, flat_a])
    vals = np.concatenate([c, c, -c, -c])
    return sparse.csr_matrix((vals, (rows, cols)), shape=(n_total, n_total))


@njit(cache=True)
def _twist_friction_torques(x, v, pairs, h, zeta_tw_j, torques, box):
    """The body of :func:`twist_friction_torques`; ``box`` as in ``wormenv.periodic``."""
    contact2 = 4.0 * h * h
    floor4 = ((_MIN_DISTANCE_FRACTION * 2.0 * h) ** 2) ** 2
    for q in range(pairs.shape[0]):
        wa, i, wb, j = pairs[q, 0], pairs[q, 1], pairs[q, 2], pairs[q, 3]
        gap2 = _midpoint_gap2(x, wa, i, wb, j, box)
        if gap2 >= contact2:
            continue
        r0, r1, r2 = link_midpoint_gap(x, wa, i, wb, j, box)
        u0 = 0.5 * (v[wa, i, 0] + v[wa, i + 1, 0] - v[wb, j, 0] - v[wb, j + 1, 0])
        u1 = 0.5 * (v[wa, i, 1] + v[wa, i + 1, 1] - v[wb, j, 1] - v[wb, j + 1, 1])
        u2 = 0.5 * (v[wa, i, 2] + v[wa, i + 1, 2] - v[wb, j, 2] - v[wb, j + 1, 2])
        ti0 = x[wa, i + 1, 0] - x[wa, i, 0]
        ti1 = x[wa, i + 1, 1] - x[wa, i, 1]
        ti2 = x[wa, i + 1, 2] - x[wa, i, 2]
        tj0 = x[wb, j + 1, 0] - x[wb, j, 0]
        tj1 = x[wb, j + 1, 1] - x[wb, j, 1]
        tj2 = x[wb, j + 1, 2] - x[wb, j, 2]
        li = math.sqrt(ti0 * ti0 + ti1 * ti1 + ti2 * ti2)
        lj = math.sqrt(tj0 * tj0 + tj1 * tj1 + tj2 * tj2)
        if li == 0.0 or lj == 0.0:
            continue
        rxu0 = r1 * u2 - r2 * u1
        rxu1 = r2 * u0 - r0 * u2
        rxu2 = r0 * u1 - r1 * u0
        # |e_i| |e_j| (r x u) . t / |r|^4 with t = e / |e|
        g = zeta_tw_j / max(gap2 * gap2, floor4)
        torques[wa, i] += g * lj * (rxu0 * ti0 + rxu1 * ti1 + rxu2 * ti2)
        torques[wb, j] += g * li * (rxu0 * tj0 + rxu1 * tj1 + rxu2 * tj2)


@njit(cache=True)
def twist_friction_torques(x, v, pairs, h, zeta_tw_j, torques, box=None):
    """Friction torque about each link's axis, eq. 7b with c_tw = 4, as the authors coded it.

    For every link pair (i, j) in contact (midpoint distance < 2h): with r = m_i - m_j and
    u = vm_i - vm_j the differences of link midpoints and midpoint velocities,
    tau_i += zeta_tw J |e_i| |e_j| (r x u) . t_i / |r|^4 and likewise for j with t_j (the
    authors project on each link's own tangent; the supplement prints d3(sigma)). Adds into
    ``torques`` (N, n_edges) in uN mm; ``zeta_tw_j`` is zeta_tw J.
    """
    return _twist_friction_torques(x, v, pairs, h, zeta_tw_j, torques,
                                   open_box() if box is None else box)
