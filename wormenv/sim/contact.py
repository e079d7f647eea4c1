"""Contact between links and between vertices (supplement sec. 2.2.1).

The law is a function of the overlap p = 1 - d / (2 h_eff) of two pieces of worm at distance d:

    V(p) = (K/2) p^2 + K p0 (p^4/4 + p^6/6 + p^8/8)   for p > 0,   0 otherwise,
    dV/dp = K (p + p0 (p^3 + p^5 + p^7)),

with K the bulk modulus (Pa) and p0 = 100 the stiffening. The continuum force
f(s) = -int dsigma x'(s) . x'(sigma) dV/dp r_hat, integrated over the two links, puts the force
w dV/dp along the line between them, with a weight w (mm^2) that is the product of the links'
arc-length elements. Each pair of the ``(M, 4)`` pair list (``wormenv.broadphase``) contributes
the energy 2 h_eff w V(p) (nJ), whose derivative in d is -w dV/dp. The kernels add the forces
into ``forces`` and return the summed energy.

Three models:

* :func:`paper_link_contact`, as the authors coded it: d is the distance of the link midpoints,
  w = |e_i . e_j| from the raw edge vectors, the force acts along the midpoint line, half on each
  end vertex. Two links crossing at right angles have w = 0 and do not repel: worms can pass
  through one another. The force is the gradient of the energy at fixed w only.
* :func:`segment_link_contact`: d is the distance of the closest points of the two segments,
  w = l0^2 (pass ``rest_length``; recommended) or |e_i| |e_j|, the force is split over the end
  vertices by the closest-point parameters (and includes the gradient of w when w depends on
  x), so it is the exact gradient of the energy and repels at any angle.
* :func:`vertex_contact`: d is the vertex distance, w = l0^2 or |c_a| |c_b| with c the vertex's
  chord (the mean of its two edges, the one edge at a worm end); exact gradient as well. The
  authors weight by |c_a . c_b| (``dot_weight``, the ``paper`` fidelity's
  ``vertex_weight="dot"``), force at fixed w; an angle-free weight keeps the energy exact and
  the repulsion independent of how the worms cross.

h_eff is 1.25 h for links and 0.75 h for vertices (``WormParams.link_contact_radius``,
``vertex_contact_radius``).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from wormenv.geometry import closest_parameters, segment_distance_sq  # noqa: F401
from wormenv.periodic import open_box, wrap

# Pieces of worm closer than this (mm) have no defined direction between them.
_TINY = 1e-300
# End rules of `paper_link_contact` (``Fidelity.end_force``).
END_SPLIT, END_WHOLE, END_CONCATENATED = 0, 1, 2
END_RULES = {"split": END_SPLIT, "whole": END_WHOLE, "concatenated": END_CONCATENATED}


@njit(cache=True)
def contact_energy_density(p, K, p0):
    """V(p) of sec. 2.2.1 (Pa): (K/2) p^2 + K p0 (p^4/4 + p^6/6 + p^8/8) for p > 0, else 0."""
    if p <= 0.0:
        return 0.0
    p2 = p * p
    return K * p2 * (0.5 + p0 * p2 * (0.25 + p2 * (1.0 / 6.0 + p2 * 0.125)))


@njit(cache=True)
def contact_force_magnitude(p, K, p0):
    """dV/dp = K (p + p0 (p^3 + p^5 + p^7)) for p > 0, else 0 (sec. 2.2.1)."""
    if p <= 0.0:
        return 0.0
    p2 = p * p
    return K * p * (1.0 + p0 * p2 * (1.0 + p2 * (1.0 + p2)))


@njit(cache=True)
def vertex_gap(x, wa, a, wb, b, box):
    """x_a - x_b for vertex (wa, a) and the nearest image of vertex (wb, b), through ``wrap``:
    the distance vector of vertex contact and of vertex friction."""
    return (wrap(x[wa, a, 0] - x[wb, b, 0], box[0]), wrap(x[wa, a, 1] - x[wb, b, 1], box[1]),
            wrap(x[wa, a, 2] - x[wb, b, 2], box[2]))


@njit(cache=True)
def link_midpoint_gap(x, wa, i, wb, j, box):
    """m_i - m_j, link (wa, i)'s midpoint less link (wb, j)'s, through ``wrap`` (the nearest
    image): the distance vector of the authors' midpoint contact and of friction."""
    r0 = wrap(0.5 * (x[wa, i, 0] + x[wa, i + 1, 0] - x[wb, j, 0] - x[wb, j + 1, 0]), box[0])
    r1 = wrap(0.5 * (x[wa, i, 1] + x[wa, i + 1, 1] - x[wb, j, 1] - x[wb, j + 1, 1]), box[1])
    r2 = wrap(0.5 * (x[wa, i, 2] + x[wa, i + 1, 2] - x[wb, j, 2] - x[wb, j + 1, 2]), box[2])
    return r0, r1, r2


@njit(cache=True)
def _paper_link_contact(x, pairs, K, h_eff, p0, forces, box, end_rule):
    """The body of :func:`paper_link_contact`; ``box`` as in ``wormenv.periodic``."""
    two_h = 2.0 * h_eff
    last = x.shape[1] - 1
    last_worm = x.shape[0] - 1
    energy = 0.0
    for q in range(pairs.shape[0]):
        wa, i, wb, j = pairs[q, 0], pairs[q, 1], pairs[q, 2], pairs[q, 3]
        r0, r1, r2 = link_midpoint_gap(x, wa, i, wb, j, box)
        d = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
        p = 1.0 - d / two_h
        if p <= 0.0:
            continue
        w = abs((x[wa, i + 1, 0] - x[wa, i, 0]) * (x[wb, j + 1, 0] - x[wb, j, 0])
                + (x[wa, i + 1, 1] - x[wa, i, 1]) * (x[wb, j + 1, 1] - x[wb, j, 1])
                + (x[wa, i + 1, 2] - x[wa, i, 2]) * (x[wb, j + 1, 2] - x[wb, j, 2]))
        energy += two_h * w * contact_energy_density(p, K, p0)
        if d <= _TINY:
            continue
        scale = 0.5 * w * contact_force_magnitude(p, K, p0) / d
        f0 = scale * r0
        f1 = scale * r1
        f2 = scale * r2
        forces[wa, i, 0] += f0
        forces[wa, i, 1] += f1
        forces[wa, i, 2] += f2
        forces[wa, i + 1, 0] += f0
        forces[wa, i + 1, 1] += f1
        forces[wa, i + 1, 2] += f2
        forces[wb, j, 0] -= f0
        forces[wb, j, 1] -= f1
        forces[wb, j, 2] -= f2
        forces[wb, j + 1, 0] -= f0
        forces[wb, j + 1, 1] -= f1
        forces[wb, j + 1, 2] -= f2
        if end_rule != END_SPLIT:
            # a vertex's force is the mean of its links' forces: an end vertex with one link
            # gets the other half too (END_WHOLE: every worm end; END_CONCATENATED: only the
            # first and last vertex of all worms joined end to end, see paper_link_contact)
            for ww, k, sgn in ((wa, i, 1.0), (wa, i + 1, 1.0), (wb, j, -1.0), (wb, j + 1, -1.0)):
                if end_rule == END_WHOLE:
                    lone = k == 0 or k == last
                else:
                    lone = (ww == 0 and k == 0) or (ww == last_worm and k == last)
                if lone:
                    forces[ww, k, 0] += sgn * f0
                    forces[ww, k, 1] += sgn * f1
                    forces[ww, k, 2] += sgn * f2
    return energy


@njit(cache=True)
def paper_link_contact(x, pairs, K, h_eff, p0, forces, end_rule=0, box=None):
    """Link-link contact as the authors coded it (sec. 2.2.1; the reference README).

    Energy 2 h_eff |e_i . e_j| V(p) per pair with p from the midpoint distance; force
    |e_i . e_j| dV/dp along the midpoint line, shared by the end vertices of either link.
    The authors give a vertex the mean of the forces of the links it belongs to, which is half
    a link's force on each of its two vertices except where a vertex has only one link.
    ``end_rule`` says which vertices those are (the pair's forces then no longer cancel):

    - ``END_SPLIT`` (0): none, every vertex gets half of each link's force;
    - ``END_WHOLE`` (1): the two end vertices of every worm get the whole force of their end
      link;
    - ``END_CONCATENATED`` (2): as the authors' code runs, on one array of all worms joined end
      to end, in which the link joining worm w's head to worm w + 1's tail never touches
      anything: only the very first vertex (worm 0's tail) and the very last (worm N - 1's
      head) get the whole force; every other worm end gets half, as with ``END_SPLIT``.
    """
    return _paper_link_contact(x, pairs, K, h_eff, p0, forces,
                               open_box() if box is None else box, end_rule)


@njit(cache=True)
def _add_length_gradient(forces, w, lo, hi, scale, c0, c1, c2, length):
    """forces -= scale * grad |c| for the vector c = x[w, hi] - x[w, lo] (times any factor)."""
    g = scale / length
    forces[w, hi, 0] -= g * c0
    forces[w, hi, 1] -= g * c1
    forces[w, hi, 2] -= g * c2
    forces[w, lo, 0] += g * c0
    forces[w, lo, 1] += g * c1
    forces[w, lo, 2] += g * c2


@njit(cache=True)
def _arc_gap(x, w, i, j):
    """Length along worm w between the near ends of links i < j (stops once past any contact range)."""
    gap = 0.0
    for k in range(i + 1, j):
        e0 = x[w, k + 1, 0] - x[w, k, 0]
        e1 = x[w, k + 1, 1] - x[w, k, 1]
        e2 = x[w, k + 1, 2] - x[w, k, 2]
        gap += math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
        if gap > 1e3:
            break
    return gap


@njit(cache=True)
def link_pair_frame(x, wa, i, wb, j, box):
    """The geometry of link (wa, i) against the image of link (wb, j) nearest it by midpoints.

    Returns the edge vectors e_i, e_j (3 + 3), their squared lengths |e_i|^2, |e_j|^2, the
    vector q = x_i - x_j to link i's first vertex from link j's image and m, the midpoint of
    link i less that of link j's image: 14 floats. ``box`` as in ``wormenv.periodic`` (all
    periodic wrapping of a link pair happens here, through ``wrap``). Shared by the segment
    contact kernel, its stiffness and the step control's stiffest-contact check.
    """
    d10 = x[wa, i + 1, 0] - x[wa, i, 0]
    d11 = x[wa, i + 1, 1] - x[wa, i, 1]
    d12 = x[wa, i + 1, 2] - x[wa, i, 2]
    d20 = x[wb, j + 1, 0] - x[wb, j, 0]
    d21 = x[wb, j + 1, 1] - x[wb, j, 1]
    d22 = x[wb, j + 1, 2] - x[wb, j, 2]
    li2 = d10 * d10 + d11 * d11 + d12 * d12
    lj2 = d20 * d20 + d21 * d21 + d22 * d22
    q0 = x[wa, i, 0] - x[wb, j, 0]
    q1 = x[wa, i, 1] - x[wb, j, 1]
    q2 = x[wa, i, 2] - x[wb, j, 2]
    m0 = q0 + 0.5 * (d10 - d20)
    m1 = q1 + 0.5 * (d11 - d21)
    m2 = q2 + 0.5 * (d12 - d22)
    w0 = wrap(m0, box[0])
    w1 = wrap(m1, box[1])
    w2 = wrap(m2, box[2])
    q0 += w0 - m0
    q1 += w1 - m1
    q2 += w2 - m2
    return d10, d11, d12, d20, d21, d22, li2, lj2, q0, q1, q2, w0, w1, w2


@njit(cache=True)
def segment_pair_gap(x, wa, i, wb, j, box, two_h):
    """Closest points of link (wa, i) and the nearest image of link (wb, j) when they can touch.

    Returns (d, s, t, r0, r1, r2, li2, lj2): d = |r| the closest distance, r = x_i(s) -
    x_j(t), the links' squared lengths; d = -1 when the pair is out of reach (the bounding
    spheres about the midpoints miss, or links of one worm within 2 h of arc). Shared by the
    segment contact stiffness and the step control's deepest-contact check.
    """
    (d10, d11, d12, d20, d21, d22, li2, lj2, q0, q1, q2,
     w0, w1, w2) = link_pair_frame(x, wa, i, wb, j, box)
    if w0 * w0 + w1 * w1 + w2 * w2 >= 2.0 * two_h * two_h + li2 + lj2:
        return -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, li2, lj2
    if wa == wb and _arc_gap(x, wa, i, j) <= two_h:
        return -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, li2, lj2
    s, t = closest_parameters(q0, q1, q2, d10, d11, d12, d20, d21, d22)
    r0 = q0 + s * d10 - t * d20
    r1 = q1 + s * d11 - t * d21
    r2 = q2 + s * d12 - t * d22
    return math.sqrt(r0 * r0 + r1 * r1 + r2 * r2), s, t, r0, r1, r2, li2, lj2


@njit(cache=True)
def _segment_link_contact(x, pairs, K, h_eff, p0, forces, box, rest_length):
    """The body of :func:`segment_link_contact`; ``box`` as in ``wormenv.periodic``."""
    two_h = 2.0 * h_eff
    fixed_weight = rest_length > 0.0
    energy = 0.0
    for q in range(pairs.shape[0]):
        wa, i, wb, j = pairs[q, 0], pairs[q, 1], pairs[q, 2], pairs[q, 3]
        # the image of link j nearest link i (by midpoints) is the one that can touch it
        (d10, d11, d12, d20, d21, d22, li2, lj2, q0, q1, q2,
         m0, m1, m2) = link_pair_frame(x, wa, i, wb, j, box)
        # Bounding spheres about the midpoints stop most listed pairs (the Verlet skin) before
        # any square root: (2h + (|e_i| + |e_j|)/2)^2 <= 2 (2h)^2 + |e_i|^2 + |e_j|^2.
        mm2 = m0 * m0 + m1 * m1 + m2 * m2
        if mm2 >= 2.0 * two_h * two_h + li2 + lj2:
            continue
        # Separating axis along the midpoint line: the segments' shadows on it are at least
        # |m| - (|e_i . m| + |e_j . m|) / (2 |m|) apart, tight for side-by-side links.
        mm = math.sqrt(mm2)
        if mm - 0.5 * (abs(d10 * m0 + d11 * m1 + d12 * m2)
                       + abs(d20 * m0 + d21 * m1 + d22 * m2)) / max(mm, _TINY) >= two_h:
            continue
        li = math.sqrt(li2)
        lj = math.sqrt(lj2)
        if wa == wb and _arc_gap(x, wa, i, j) <= two_h:
            continue
        s, t = closest_parameters(q0, q1, q2, d10, d11, d12, d20, d21, d22)
        r0 = q0 + s * d10 - t * d20
        r1 = q1 + s * d11 - t * d21
        r2 = q2 + s * d12 - t * d22
        d = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
        p = 1.0 - d / two_h
        if p <= 0.0:
            continue
        v = contact_energy_density(p, K, p0)
        w = rest_length * rest_length if fixed_weight else li * lj
        energy += two_h * w * v
        if d > _TINY:
            n0 = r0 / d
            n1 = r1 / d
            n2 = r2 / d
        else:
            # touching segments: push apart along the common normal (if there is one)
            n0 = d11 * d22 - d12 * d21
            n1 = d12 * d20 - d10 * d22
            n2 = d10 * d21 - d11 * d20
            nn = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
            if nn > _TINY:
                n0 /= nn
                n1 /= nn
                n2 /= nn
        fn = w * contact_force_magnitude(p, K, p0)
        fa = (1.0 - s) * fn
        fb = s * fn
        forces[wa, i, 0] += fa * n0
        forces[wa, i, 1] += fa * n1
        forces[wa, i, 2] += fa * n2
        forces[wa, i + 1, 0] += fb * n0
        forces[wa, i + 1, 1] += fb * n1
        forces[wa, i + 1, 2] += fb * n2
        fa = (1.0 - t) * fn
        fb = t * fn
        forces[wb, j, 0] -= fa * n0
        forces[wb, j, 1] -= fa * n1
        forces[wb, j, 2] -= fa * n2
        forces[wb, j + 1, 0] -= fb * n0
        forces[wb, j + 1, 1] -= fb * n1
        forces[wb, j + 1, 2] -= fb * n2
        if fixed_weight:
            continue
        # d/dx of the weight |e_i| |e_j|: overlapping links would gain by shortening
        if li > _TINY:
            _add_length_gradient(forces, wa, i, i + 1, two_h * v * lj, d10, d11, d12, li)
        if lj > _TINY:
            _add_length_gradient(forces, wb, j, j + 1, two_h * v * li, d20, d21, d22, lj)
    return energy


@njit(cache=True)
def segment_link_contact(x, pairs, K, h_eff, p0, forces, rest_length=0.0, box=None):
    """Link-link contact between the closest points of the two segments (sec. 2.2.1).

    Energy E = 2 h_eff w V(p) per pair with p = 1 - d / (2 h_eff), d the segment distance, and
    the weight w = l0^2 when ``rest_length`` l0 is given (recommended), else w = |e_i| |e_j|.
    Forces are exactly -grad E: the normal part w dV/dp, shared by the end vertices as
    (1 - s, s) and (1 - t, t), plus, for w = |e_i| |e_j|, the gradient of the weight, a pull
    2 h_eff V |e_j| along edge i (and likewise along j). That pull rewards links for shrinking
    under deep overlap (at p = 0.2 it exceeds EA): with nothing else holding a link's length it
    can collapse and slip through, which the rest-length weight rules out.

    Two links of one worm whose near ends are at most 2 h_eff apart along the worm (the summed
    length of the edges between them) are skipped, the supplement's |sigma - s| > 2 h_eff: with
    edges of 2h, links i and i + 2 of a straight worm are only |e_{i+1}| < 2 h_eff apart at their
    near ends and would otherwise push each other along the worm.
    """
    return _segment_link_contact(x, pairs, K, h_eff, p0, forces,
                                 open_box() if box is None else box, np.float64(rest_length))


@njit(cache=True)
def _chord_ends(k, n_vertices):
    """Vertices (lo, hi) and factor of vertex k's chord c_k = factor (x_hi - x_lo)."""
    if k == 0:
        return 0, 1, 1.0
    if k == n_vertices - 1:
        return k - 1, k, 1.0
    return k - 1, k + 1, 0.5


@njit(cache=True)
def _chord(x, w, k):
    """Vertex k of worm w's chord c_k = factor (x_hi - x_lo): (lo, hi, factor, and the three
    components of x_hi - x_lo), the vertex contact's weight and its gradient's support."""
    lo, hi, fac = _chord_ends(k, x.shape[1])
    return (lo, hi, fac, x[w, hi, 0] - x[w, lo, 0], x[w, hi, 1] - x[w, lo, 1],
            x[w, hi, 2] - x[w, lo, 2])


@njit(cache=True)
def _add_pair_force(forces, wa, a, wb, b, scale, r0, r1, r2):
    """+scale r on vertex (wa, a) and -scale r on (wb, b): a central pair force."""
    forces[wa, a, 0] += scale * r0
    forces[wa, a, 1] += scale * r1
    forces[wa, a, 2] += scale * r2
    forces[wb, b, 0] -= scale * r0
    forces[wb, b, 1] -= scale * r1
    forces[wb, b, 2] -= scale * r2


@njit(cache=True)
def _vertex_contact(x, pairs, K, h_eff, p0, forces, box, rest_length, dot_weight):
    """The body of :func:`vertex_contact`; ``box`` as in ``wormenv.periodic``."""
    two_h = 2.0 * h_eff
    fixed_weight = rest_length > 0.0
    energy = 0.0
    for q in range(pairs.shape[0]):
        wa, a, wb, b = pairs[q, 0], pairs[q, 1], pairs[q, 2], pairs[q, 3]
        r0, r1, r2 = vertex_gap(x, wa, a, wb, b, box)
        d = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
        p = 1.0 - d / two_h
        if p <= 0.0:
            continue
        if fixed_weight:
            w = rest_length * rest_length
            energy += two_h * w * contact_energy_density(p, K, p0)
            if d > _TINY:
                _add_pair_force(forces, wa, a, wb, b, w * contact_force_magnitude(p, K, p0) / d,
                                r0, r1, r2)
            continue
        lo_a, hi_a, fac_a, ca0, ca1, ca2 = _chord(x, wa, a)
        lo_b, hi_b, fac_b, cb0, cb1, cb2 = _chord(x, wb, b)
        v = contact_energy_density(p, K, p0)
        if dot_weight:
            # the authors' weight |c_a . c_b|, held fixed in the force (as paper link contact)
            w = fac_a * fac_b * abs(ca0 * cb0 + ca1 * cb1 + ca2 * cb2)
            energy += two_h * w * v
            if d > _TINY:
                _add_pair_force(forces, wa, a, wb, b, w * contact_force_magnitude(p, K, p0) / d,
                                r0, r1, r2)
            continue
        la = fac_a * math.sqrt(ca0 * ca0 + ca1 * ca1 + ca2 * ca2)
        lb = fac_b * math.sqrt(cb0 * cb0 + cb1 * cb1 + cb2 * cb2)
        energy += two_h * la * lb * v
        if d > _TINY:
            _add_pair_force(forces, wa, a, wb, b, la * lb * contact_force_magnitude(p, K, p0) / d,
                            r0, r1, r2)
        # grad |c_a| = fac^2 (x_hi - x_lo) / |c_a| at x_hi; _add_length_gradient divides by
        # its last argument, so pass |c_a| / fac^2.
        if la > _TINY:
            _add_length_gradient(forces, wa, lo_a, hi_a, two_h * v * lb,
                                 ca0, ca1, ca2, la / (fac_a * fac_a))
        if lb > _TINY:
            _add_length_gradient(forces, wb, lo_b, hi_b, two_h * v * la,
                                 cb0, cb1, cb2, lb / (fac_b * fac_b))
    return energy


@njit(cache=True)
def vertex_contact(x, pairs, K, h_eff, p0, forces, rest_length=0.0, box=None, dot_weight=False):
    """Vertex-vertex contact (sec. 2.2.1; h_eff = 0.75 h in the fast runs).

    Energy E = 2 h_eff w V(p) per pair, p = 1 - |x_a - x_b| / (2 h_eff), with w = l0^2 when
    ``rest_length`` l0 is given, else from the chord c of each vertex (mean of its edges; the
    end edge at a worm end): w = |c_a| |c_b| by default, forces -grad E (including the
    weight's pull on the neighbouring vertices; see :func:`segment_link_contact`); with
    ``dot_weight`` the authors' w = |c_a . c_b|, force w dV/dp along x_a - x_b at fixed w (as
    :func:`paper_link_contact`: vertices of worms crossing at right angles barely repel).
    """
    return _vertex_contact(x, pairs, K, h_eff, p0, forces, open_box() if box is None else box,
                           np.float64(rest_length), dot_weight)


@njit(cache=True)
def segment_gaps(x, pairs, two_h):
    """Closest-point distance of each listed link pair (mm); inf for links of one worm that the
    segment model skips (near ends within 2 h_eff along the worm)."""
    out = np.empty(pairs.shape[0])
    for q in range(pairs.shape[0]):
        wa, i, wb, j = pairs[q, 0], pairs[q, 1], pairs[q, 2], pairs[q, 3]
        if wa == wb and _arc_gap(x, wa, i, j) <= two_h:
            out[q] = np.inf
            continue
        out[q] = math.sqrt(segment_distance_sq(
            x[wa, i, 0], x[wa, i, 1], x[wa, i, 2], x[wa, i + 1, 0], x[wa, i + 1, 1],
            x[wa, i + 1, 2], x[wb, j, 0], x[wb, j, 1], x[wb, j, 2], x[wb, j + 1, 0],
            x[wb, j + 1, 1], x[wb, j + 1, 2]))
    return out


# --- the normal stiffness of touching pairs, for the linearly implicit step ------------------------
# Each touching pair is one rank-one stiffness k (g . u)^2 on the displacement u of up to four
# vertices: ``flat`` (M, 4) their indices w * n + k, ``weights`` (M, 4) the coefficients g of
# the distance vector r = sum_l g_l x_l (zero for an unused slot), ``normal`` (M, 3) r / |r| and
# ``stiffness`` (M,) k = d^2 E / dd^2 = w V''(p) / (2 h_eff), the pair energy E = 2 h_eff w V(p)
# differentiated twice in the distance d at fixed weight w and fixed (closest-point) parameters.
# The rest of the Hessian, the bending of the normal (-w V'(p) / d on the directions across r)
# and the weight's own gradient, is left out: the first is negative, and K must stay positive
# semi-definite for the conjugate gradients of `wormenv.sim.integrator`.

@njit(cache=True)
def contact_stiffness_density(p, K, p0):
    """d^2V/dp^2 = K (1 + p0 (3 p^2 + 5 p^4 + 7 p^6)) for p > 0, else 0 (sec. 2.2.1)."""
    if p <= 0.0:
        return 0.0
    p2 = p * p
    return K * (1.0 + p0 * p2 * (3.0 + p2 * (5.0 + 7.0 * p2)))


@njit(cache=True)
def _store_pair(flat, weights, normal, stiffness, m, v0, v1, v2, v3, g0, g1, g2, g3,
                n0, n1, n2, k):
    flat[m, 0], flat[m, 1], flat[m, 2], flat[m, 3] = v0, v1, v2, v3
    weights[m, 0], weights[m, 1], weights[m, 2], weights[m, 3] = g0, g1, g2, g3
    normal[m, 0], normal[m, 1], normal[m, 2] = n0, n1, n2
    stiffness[m] = k


@njit(cache=True)
def _approach(moved, n, v0, v1, v2, v3, g0, g1, g2, g3, n0, n1, n2):
    """How far the pair's distance shrank in the last step: -n . sum_l g_l (moved x_l)."""
    s = 0.0
    for v, g in ((v0, g0), (v1, g1), (v2, g2), (v3, g3)):
        if g != 0.0:
            w, k = v // n, v % n
            s += g * (n0 * moved[w, k, 0] + n1 * moved[w, k, 1] + n2 * moved[w, k, 2])
    return -s


@njit(cache=True)
def paper_link_contact_stiffness(x, pairs, K, h_eff, p0, box, moved, end_rule, flat, weights,
                                 normal, stiffness, m):
    """The normal stiffness of the touching pairs of `paper_link_contact`, from row ``m`` on.

    d = |r|, r the midpoint difference (x_i + x_{i+1} - x_j - x_{j+1}) / 2, so g = (1/2, 1/2,
    -1/2, -1/2), and k = |e_i . e_j| V''(p) / (2 h_eff) (the weight held fixed, as the force
    holds it).

    Two additions that are not the energy's Hessian, for the step: a pair not yet touching
    whose distance shrank in the last step (``moved``: each vertex's displacement in it) by
    more than its gap gets the onset stiffness |e_i . e_j| K / (2 h_eff) (a pair closing in at
    v_rel would otherwise meet one explicit position step, h v_rel deep: 0.3 mm at 4 times
    the paper's dt; with it the solve brakes the approach, a normal dashpot at most a step's
    approach away); and where ``end_rule`` gives a worm end the whole of its link's force
    (`paper_link_contact`), whose extra half is no gradient, the end vertex gets that half's
    diagonal stiffness k / 4 as a one-vertex row. Returns the rows filled in all.
    """
    two_h = 2.0 * h_eff
    n = x.shape[1]
    last = n - 1
    last_worm = x.shape[0] - 1
    for q in range(pairs.shape[0]):
        wa, i, wb, j = pairs[q, 0], pairs[q, 1], pairs[q, 2], pairs[q, 3]
        r0, r1, r2 = link_midpoint_gap(x, wa, i, wb, j, box)
        d = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
        if d <= _TINY:
            continue
        p = 1.0 - d / two_h
        n0, n1, n2 = r0 / d, r1 / d, r2 / d
        v0, v1, v2, v3 = wa * n + i, wa * n + i + 1, wb * n + j, wb * n + j + 1
        if p <= 0.0:
            if _approach(moved, n, v0, v1, v2, v3, 0.5, 0.5, -0.5, -0.5, n0, n1, n2) \
                    <= d - two_h:
                continue
            p = 0.0
        w = abs((x[wa, i + 1, 0] - x[wa, i, 0]) * (x[wb, j + 1, 0] - x[wb, j, 0])
                + (x[wa, i + 1, 1] - x[wa, i, 1]) * (x[wb, j + 1, 1] - x[wb, j, 1])
                + (x[wa, i + 1, 2] - x[wa, i, 2]) * (x[wb, j + 1, 2] - x[wb, j, 2]))
        k = w * (contact_stiffness_density(p, K, p0) if p > 0.0 else K) / two_h
        if k <= 0.0:
            continue
        _store_pair(flat, weights, normal, stiffness, m, v0, v1, v2, v3, 0.5, 0.5, -0.5, -0.5,
                    n0, n1, n2, k)
        m += 1
        if end_rule != END_SPLIT:
            for ww, kk in ((wa, i), (wa, i + 1), (wb, j), (wb, j + 1)):
                if end_rule == END_WHOLE:
                    lone = kk == 0 or kk == last
                else:
                    lone = (ww == 0 and kk == 0) or (ww == last_worm and kk == last)
                if lone:
                    v = ww * n + kk
                    _store_pair(flat, weights, normal, stiffness, m, v, v, v, v, 1.0, 0.0, 0.0,
                                0.0, n0, n1, n2, 0.25 * k)
                    m += 1
    return m


@njit(cache=True)
def segment_link_contact_stiffness(x, pairs, K, h_eff, p0, box, rest_length, moved, flat,
                                   weights, normal, stiffness, m):
    """The normal stiffness of the touching pairs of `segment_link_contact`, from row ``m`` on.

    d = |r| between the closest points x_i + s e_i and x_j + t e_j, g = (1 - s, s, -(1 - t),
    -t) at fixed (s, t), k = w V''(p) / (2 h_eff) with the kernel's weight (l0^2 with
    ``rest_length`` > 0, else |e_i| |e_j|) held fixed. Pairs the kernel skips are skipped; a
    pair closing in faster than its gap gets the onset stiffness, as in
    `paper_link_contact_stiffness`. Returns the rows filled in all.
    """
    two_h = 2.0 * h_eff
    fixed_weight = rest_length > 0.0
    n = x.shape[1]
    for q in range(pairs.shape[0]):
        wa, i, wb, j = pairs[q, 0], pairs[q, 1], pairs[q, 2], pairs[q, 3]
        d, s, t, r0, r1, r2, li2, lj2 = segment_pair_gap(x, wa, i, wb, j, box, two_h)
        if d <= _TINY:              # out of reach (-1) or no direction
            continue
        p = 1.0 - d / two_h
        n0, n1, n2 = r0 / d, r1 / d, r2 / d
        v0, v1, v2, v3 = wa * n + i, wa * n + i + 1, wb * n + j, wb * n + j + 1
        if p <= 0.0:
            if _approach(moved, n, v0, v1, v2, v3, 1.0 - s, s, t - 1.0, -t, n0, n1, n2) \
                    <= d - two_h:
                continue
            p = 0.0
        w = rest_length * rest_length if fixed_weight else math.sqrt(li2 * lj2)
        k = w * (contact_stiffness_density(p, K, p0) if p > 0.0 else K) / two_h
        _store_pair(flat, weights, normal, stiffness, m, v0, v1, v2, v3, 1.0 - s, s, t - 1.0,
                    -t, n0, n1, n2, k)
        m += 1
    return m


@njit(cache=True)
def vertex_contact_stiffness(x, pairs, K, h_eff, p0, box, rest_length, dot_weight, moved,
                             flat, weights, normal, stiffness, m):
    """The normal stiffness of the touching pairs of `vertex_contact`, from row ``m`` on.

    d = |x_a - x_b|, g = (1, -1), k = w V''(p) / (2 h_eff) with the kernel's weight (l0^2,
    |c_a . c_b| with ``dot_weight``, else |c_a| |c_b|) held fixed; a pair closing in faster
    than its gap gets the onset stiffness, as in `paper_link_contact_stiffness`. Returns the
    rows filled.
    """
    n = x.shape[1]
    two_h = 2.0 * h_eff
    fixed_weight = rest_length > 0.0
    for q in range(pairs.shape[0]):
        wa, a, wb, b = pairs[q, 0], pairs[q, 1], pairs[q, 2], pairs[q, 3]
        r0, r1, r2 = vertex_gap(x, wa, a, wb, b, box)
        d = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
        if d <= _TINY:
            continue
        p = 1.0 - d / two_h
        fa_, fb_ = wa * n + a, wb * n + b
        if p <= 0.0:
            if _approach(moved, n, fa_, fa_, fb_, fb_, 1.0, 0.0, -1.0, 0.0, r0 / d, r1 / d,
                         r2 / d) <= d - two_h:
                continue
            p = 0.0
        if fixed_weight:
            w = rest_length * rest_length
        else:
            _, _, fac_a, ca0, ca1, ca2 = _chord(x, wa, a)
            _, _, fac_b, cb0, cb1, cb2 = _chord(x, wb, b)
            if dot_weight:
                w = fac_a * fac_b * abs(ca0 * cb0 + ca1 * cb1 + ca2 * cb2)
            else:
                w = (fac_a * math.sqrt(ca0 * ca0 + ca1 * ca1 + ca2 * ca2)
                     * fac_b * math.sqrt(cb0 * cb0 + cb1 * cb1 + cb2 * cb2))
        k = w * (contact_stiffness_density(p, K, p0) if p > 0.0 else K) / two_h
        if k <= 0.0:
            continue
        _store_pair(flat, weights, normal, stiffness, m, fa_, fa_, fb_, fb_, 1.0, 0.0, -1.0,
                    0.0, r0 / d, r1 / d, r2 / d, k)
        m += 1
    return m
