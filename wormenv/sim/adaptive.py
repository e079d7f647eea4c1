"""The step control at the extremes: when and how a step of the rod model is taken in pieces.

The position update of the scheme (`wormenv.sim.integrator`) is explicit, so a step is stable
only while omega dt < 2 for the stiffest oscillation it meets. Two rules keep it there, and both
say so (``Simulator.substepped``, ``Batch.pieces``, the envs' ``info["substepped"]``, a
RuntimeWarning):

1. Static: a dt above the stability bound (`integrator.stability_bound`) is taken as
   ``pieces = ceil(dt / bound)`` pieces of dt / pieces, every step (a larger dt than the bound
   is a request for output and control at that interval, not for an unstable scheme). Beyond
   ``MAX_PIECES`` pieces the dt is refused (ValueError naming dt).
2. Per step: a step is taken again from the same state as ``Fidelity.substeps`` substeps (of
   each piece) when after it
   - a vertex would move further than ``MAX_STEP_FRACTION`` h (`step.attempt`: the largest
     displacement per step against the worm radius h);
   - the deepest contact overlap, weighted as the contact law weighs it, makes a spring stiff
     enough for omega dt > ``OMEGA_DT_LIMIT`` (`deepest_contact`, below);
   - or a velocity is not finite.
   Only if the substeps fail too (displacement or finiteness; the overlap rule only
   subdivides) is `SimulationUnstable` raised, with the state of the last good step.

The overlap rule. V(p) of sec. 2.2.1 stiffens with the overlap: d^2V/dp^2 = K s(p) with
s(p) = 1 + p0 (3 p^2 + 5 p^4 + 7 p^6), and a pair's force carries its weight w (l0^2 for two
parallel links; the authors' |e_i . e_j| is ~0 for links crossing at right angles, which do not
push), so a pair at overlap p is a spring of k = K w s(p) / (2 h_eff) in its separation
(`deepest_contact`). The stability bound counts K l0^2 / (2 h_eff) per vertex, the stiffness at
the onset of overlap (p = 0). With the stretching springs and the wall a vertex held by the
stiffest pair oscillates at omega^2 = (4 EA / l0 + k_wall + k) / m; a step whose stiffest pair
puts omega dt above ``OMEGA_DT_LIMIT`` (twice velocity Verlet's limit of 2; the side-by-side
contact mode already runs at 2.16 at the authors' dt) is subdivided. At paper-slow that is a
pair 6.6 times the onset stiffness (two parallel links at p = 0.14); ordinary runs stay below
2.1 times (8-worm runs, `paper` and `fast`, 10 000 steps each, and the tight 30-worm block:
docs/sim.md, "Stability at the extremes"), so they are not slowed. At paper-fast, whose dt is a
fifth of its bound, the limit is ~700 times the onset stiffness.
"""
from __future__ import annotations

import math

from numba import njit

from wormenv.sim.contact import _chord_ends, link_midpoint_gap, segment_pair_gap, vertex_gap

# A vertex moving further than this fraction of the worm radius in one step is a failed step:
# at the paper's speeds a head moves about 0.08 h per step.
MAX_STEP_FRACTION = 0.3
# omega dt of a vertex held by the stiffest contact pair beyond which a step is subdivided.
OMEGA_DT_LIMIT = 4.0
# The most pieces a step above the stability bound is taken in; a larger dt is refused.
MAX_PIECES = 64
# With the stiff terms linearly implicit (Fidelity.stiff_terms) dt may be several times the
# explicit bound: a head moves ~0.08 h per paper step times the dt factor, and at 8 times the
# paper's dt the fastest vertex of 8 worms moves more than h in most steps. The guard is then
# a worm's diameter: a vertex cannot cross a worm (a relative move of 2 x 2 h) from outside
# the contact range (2 h_eff = 2.5 h) to beyond it in one step. No contact rule: the solve
# takes each pair's stiffness at the overlap it has.
IMPLICIT_MAX_STEP_FRACTION = 2.0


def step_guards(worm, wall_stiffness: float, dt_piece: float, stiff_implicit: bool):
    """(the largest vertex move per step in radii, the stiffest contact a step takes whole) for
    a step of ``dt_piece``: MAX_STEP_FRACTION and `contact_stiffness_limit`, or with the stiff
    terms linearly implicit IMPLICIT_MAX_STEP_FRACTION and no limit."""
    if stiff_implicit:
        return IMPLICIT_MAX_STEP_FRACTION, math.inf
    return MAX_STEP_FRACTION, contact_stiffness_limit(worm, wall_stiffness, dt_piece)


def contact_stiffness_limit(worm, wall_stiffness: float, dt_piece: float) -> float:
    """The stiffest contact pair (uN/mm) a step of ``dt_piece`` takes whole: the k at which a
    vertex on its stretching springs, the wall and that pair has omega dt = OMEGA_DT_LIMIT."""
    mass = worm.density * worm.area * worm.edge_length
    k_rest = 4.0 * worm.stretching_stiffness / worm.edge_length + wall_stiffness
    return mass * (OMEGA_DT_LIMIT / dt_piece) ** 2 - k_rest


def pieces_for(dt: float, bound: float) -> int:
    """How many pieces a step of ``dt`` is taken in: 1 up to the bound, else ceil(dt / bound)."""
    if dt <= bound:
        return 1
    return int(math.ceil(dt / bound * (1.0 - 1e-12)))


@njit(cache=True)
def stiffening(p, p0):
    """s(p) = V''(p) / K = 1 + p0 (3 p^2 + 5 p^4 + 7 p^6) for p > 0 (sec. 2.2.1), else 0."""
    if p <= 0.0:
        return 0.0
    p2 = p * p
    return 1.0 + p0 * p2 * (3.0 + p2 * (5.0 + 7.0 * p2))


@njit(cache=True)
def deepest_contact(x, link_pairs, vertex_pairs, C):
    """(the stiffest pair's K w s(p) / (2 h_eff) in uN/mm, the deepest overlap p) at ``x``.

    p and w as the contact law of ``C.link_model`` takes them (`wormenv.sim.contact`): link
    midpoints and |e_i . e_j| for ``paper``; closest points of the links and |e_i| |e_j| for
    ``segment``; vertices and |c_a| |c_b| (h_eff = 0.75 h) for vertex contact.
    """
    p0 = C.stiffening
    box = C.box
    worst = 0.0
    deepest = 0.0
    last = x.shape[1] - 1
    if C.link_model == 1:
        two_h = 2.0 * C.h_link
        lim = two_h * two_h
        scale = C.contact / two_h
        for q in range(link_pairs.shape[0]):
            wa, i, wb, j = link_pairs[q, 0], link_pairs[q, 1], link_pairs[q, 2], link_pairs[q, 3]
            r0, r1, r2 = link_midpoint_gap(x, wa, i, wb, j, box)
            d2 = r0 * r0 + r1 * r1 + r2 * r2
            if d2 >= lim:
                continue
            p = 1.0 - math.sqrt(d2) / two_h
            w = abs((x[wa, i + 1, 0] - x[wa, i, 0]) * (x[wb, j + 1, 0] - x[wb, j, 0])
                    + (x[wa, i + 1, 1] - x[wa, i, 1]) * (x[wb, j + 1, 1] - x[wb, j, 1])
                    + (x[wa, i + 1, 2] - x[wa, i, 2]) * (x[wb, j + 1, 2] - x[wb, j, 2]))
            deepest = max(deepest, p)
            worst = max(worst, scale * w * stiffening(p, p0))
    elif C.link_model == 2:
        two_h = 2.0 * C.h_link
        scale = C.contact / two_h
        for q in range(link_pairs.shape[0]):
            wa, i, wb, j = link_pairs[q, 0], link_pairs[q, 1], link_pairs[q, 2], link_pairs[q, 3]
            # the image of link j nearest link i by midpoints, as the contact kernel takes it
            d, _, _, _, _, _, li2, lj2 = segment_pair_gap(x, wa, i, wb, j, box, two_h)
            if d < 0.0:
                continue
            p = 1.0 - d / two_h
            if p <= 0.0:
                continue
            deepest = max(deepest, p)
            worst = max(worst, scale * math.sqrt(li2 * lj2) * stiffening(p, p0))
    if C.vertex_on:
        two_h = 2.0 * C.h_vertex
        lim = two_h * two_h
        scale = C.contact / two_h
        for q in range(vertex_pairs.shape[0]):
            wa, i, wb, j = (vertex_pairs[q, 0], vertex_pairs[q, 1], vertex_pairs[q, 2],
                            vertex_pairs[q, 3])
            r0, r1, r2 = vertex_gap(x, wa, i, wb, j, box)
            d2 = r0 * r0 + r1 * r1 + r2 * r2
            if d2 >= lim:
                continue
            p = 1.0 - math.sqrt(d2) / two_h
            # the chord of a vertex: the mean of its edges (the one edge at a worm end)
            ca = _chord_length(x, wa, i, last)
            cb = _chord_length(x, wb, j, last)
            deepest = max(deepest, p)
            worst = max(worst, scale * ca * cb * stiffening(p, p0))
    return worst, deepest


@njit(cache=True)
def _chord_length(x, w, k, last):
    """|c_k|, vertex k's chord as the vertex contact weighs it (`contact._chord_ends`)."""
    lo, hi, fac = _chord_ends(k, last + 1)
    c0 = x[w, hi, 0] - x[w, lo, 0]
    c1 = x[w, hi, 1] - x[w, lo, 1]
    c2 = x[w, hi, 2] - x[w, lo, 2]
    return fac * math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
