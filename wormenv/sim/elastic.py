"""Stretching and bending of the discrete worm centreline (supplement sec. 2.2.1).

Each kernel adds minus the gradient of one discrete elastic energy into ``forces`` and returns
that energy, so that forces and energies stay consistent to round-off (tested against finite
differences in ``tests/sim/test_elastic.py``).

Conventions (docs/sim_api.md): ``x`` is ``(N, n, 3)`` float64, edge ``k`` of worm ``w`` joins
vertices ``k`` and ``k + 1``, every edge has the same rest length ``l0``. Energies in nJ
(uN mm) when lengths are in mm and stiffnesses in uN (EA) or uN mm^2 (E_b I).
"""
from __future__ import annotations

import math

from numba import njit

# Below this length (mm) an edge has no direction: its force is set to zero instead of NaN.
_TINY = 1e-300


@njit(cache=True, inline="always")
def edge_pair(x, w, i):
    """The two edges meeting at interior vertex i of worm w: a = x_i - x_{i-1}, b = x_{i+1} - x_i,
    and their lengths, as plain floats (a0, a1, a2, b0, b1, b2, |a|, |b|) for the kernels."""
    a0 = x[w, i, 0] - x[w, i - 1, 0]
    a1 = x[w, i, 1] - x[w, i - 1, 1]
    a2 = x[w, i, 2] - x[w, i - 1, 2]
    b0 = x[w, i + 1, 0] - x[w, i, 0]
    b1 = x[w, i + 1, 1] - x[w, i, 1]
    b2 = x[w, i + 1, 2] - x[w, i, 2]
    return (a0, a1, a2, b0, b1, b2, math.sqrt(a0 * a0 + a1 * a1 + a2 * a2),
            math.sqrt(b0 * b0 + b1 * b1 + b2 * b2))


@njit(cache=True)
def stretching_forces(x, rest_length, stiffness, forces):
    """Stretching energy E_s = (1/2) EA sum_k l0 (|e_k| / l0 - 1)^2 (sec. 2.2.1, E_s).

    The discrete form of (1/2) EA int ds (|x'| - 1)^2 with x' = e_k / l0 on each edge.
    ``stiffness`` is EA (uN); adds -dE_s/dx into ``forces``; returns E_s.
    """
    n_worms, n_vertices = x.shape[0], x.shape[1]
    inv_l0 = 1.0 / rest_length
    energy = 0.0
    for w in range(n_worms):
        for k in range(n_vertices - 1):
            e0 = x[w, k + 1, 0] - x[w, k, 0]
            e1 = x[w, k + 1, 1] - x[w, k, 1]
            e2 = x[w, k + 1, 2] - x[w, k, 2]
            length = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
            strain = length * inv_l0 - 1.0
            energy += 0.5 * stiffness * rest_length * strain * strain
            if length > _TINY:
                # dE/d|e| = EA strain; the pull acts along the edge.
                scale = stiffness * strain / length
                f0 = scale * e0
                f1 = scale * e1
                f2 = scale * e2
                forces[w, k, 0] += f0
                forces[w, k, 1] += f1
                forces[w, k, 2] += f2
                forces[w, k + 1, 0] -= f0
                forces[w, k + 1, 1] -= f1
                forces[w, k + 1, 2] -= f2
    return energy


@njit(cache=True)
def stretching_forces_per_edge(x, rest_lengths, stiffness, forces):
    """E_s = (1/2) EA sum_k l0_k (|e_k| / l0_k - 1)^2 with each edge's own rest length.

    ``rest_lengths`` (N, n - 1), mm: the authors take them from the initial condition, so that
    a start is free of stretching stress. Otherwise as :func:`stretching_forces` (which this
    equals, bit for bit, when every l0_k is the same l0).
    """
    n_worms, n_vertices = x.shape[0], x.shape[1]
    energy = 0.0
    for w in range(n_worms):
        for k in range(n_vertices - 1):
            l0 = rest_lengths[w, k]
            inv_l0 = 1.0 / l0
            e0 = x[w, k + 1, 0] - x[w, k, 0]
            e1 = x[w, k + 1, 1] - x[w, k, 1]
            e2 = x[w, k + 1, 2] - x[w, k, 2]
            length = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
            strain = length * inv_l0 - 1.0
            energy += 0.5 * stiffness * l0 * strain * strain
            if length > _TINY:
                scale = stiffness * strain / length
                f0 = scale * e0
                f1 = scale * e1
                f2 = scale * e2
                forces[w, k, 0] += f0
                forces[w, k, 1] += f1
                forces[w, k, 2] += f2
                forces[w, k + 1, 0] -= f0
                forces[w, k + 1, 1] -= f1
                forces[w, k + 1, 2] -= f2
    return energy


@njit(cache=True)
def bending_forces(x, rest_length, stiffness, forces):
    """Bending energy E_b = sum_i E_b I |kb_i|^2 / (2 l0) over interior vertices (sec. 2.2.1, E_b).

    kb_i = 2 e_{i-1} x e_i / (|e_{i-1}| |e_i| + e_{i-1} . e_i) is the discrete curvature binormal,
    |kb_i| = 2 tan(phi_i / 2) for the turning angle phi_i, so for small angles this is the turning
    angle squared over the Voronoi length l0, the discrete (1/2) E_b I int ds kappa^2 (the
    discretisation of Bergou et al. 2008 that the authors' simulator follows). A straight worm
    has kb = 0 and feels no force. ``stiffness`` is E_b I (uN mm^2); returns E_b.
    """
    n_worms, n_vertices = x.shape[0], x.shape[1]
    k_bend = stiffness / (2.0 * rest_length)
    energy = 0.0
    for w in range(n_worms):
        for i in range(1, n_vertices - 1):
            a0, a1, a2, b0, b1, b2, la, lb = edge_pair(x, w, i)
            if la <= _TINY or lb <= _TINY:
                continue
            # c = a x b; D = |a||b| + a.b = |a||b| (1 + cos phi) vanishes only for a fold-back,
            # where the energy is kept finite (huge) rather than infinite.
            c0 = a1 * b2 - a2 * b1
            c1 = a2 * b0 - a0 * b2
            c2 = a0 * b1 - a1 * b0
            d = la * lb + a0 * b0 + a1 * b1 + a2 * b2
            d_min = 1e-12 * la * lb
            if d < d_min:
                d = d_min
            cc = c0 * c0 + c1 * c1 + c2 * c2
            inv_d2 = 1.0 / (d * d)
            energy += 4.0 * k_bend * cc * inv_d2
            # E = 4k |c|^2 / D^2; grad_a |c|^2 = 2 b x c, grad_b |c|^2 = 2 c x a,
            # grad_a D = |b| a/|a| + b, grad_b D = |a| b/|b| + a.
            s1 = 8.0 * k_bend * inv_d2
            s2 = 8.0 * k_bend * cc * inv_d2 / d
            bxc0 = b1 * c2 - b2 * c1
            bxc1 = b2 * c0 - b0 * c2
            bxc2 = b0 * c1 - b1 * c0
            cxa0 = c1 * a2 - c2 * a1
            cxa1 = c2 * a0 - c0 * a2
            cxa2 = c0 * a1 - c1 * a0
            rb = lb / la
            ra = la / lb
            ga0 = s1 * bxc0 - s2 * (rb * a0 + b0)
            ga1 = s1 * bxc1 - s2 * (rb * a1 + b1)
            ga2 = s1 * bxc2 - s2 * (rb * a2 + b2)
            gb0 = s1 * cxa0 - s2 * (ra * b0 + a0)
            gb1 = s1 * cxa1 - s2 * (ra * b1 + a1)
            gb2 = s1 * cxa2 - s2 * (ra * b2 + a2)
            # a = x_i - x_{i-1}, b = x_{i+1} - x_i; force = -grad_x E.
            forces[w, i - 1, 0] += ga0
            forces[w, i - 1, 1] += ga1
            forces[w, i - 1, 2] += ga2
            forces[w, i, 0] += gb0 - ga0
            forces[w, i, 1] += gb1 - ga1
            forces[w, i, 2] += gb2 - ga2
            forces[w, i + 1, 0] -= gb0
            forces[w, i + 1, 1] -= gb1
            forces[w, i + 1, 2] -= gb2
    return energy


@njit(cache=True)
def turning_angle_bending_forces(x, stiffness, forces):
    """Bending energy as the authors' code writes it: sum_i E_b I phi_i^2 / (|e_{i-1}| + |e_i|).

    phi_i is the turning angle at vertex i and |e_{i-1}| + |e_i| twice its *current* Voronoi
    length (sec. 2.2.1, E_b, discretised as in the reference simulator). It agrees with
    :func:`bending_forces` to O(phi^2) and O(strain); unlike it, the energy stays finite at a
    fold-back (phi = pi) instead of stiffening. ``stiffness`` is E_b I; returns the energy.
    """
    n_worms, n_vertices = x.shape[0], x.shape[1]
    energy = 0.0
    for w in range(n_worms):
        for i in range(1, n_vertices - 1):
            a0, a1, a2, b0, b1, b2, la, lb = edge_pair(x, w, i)
            if la <= _TINY or lb <= _TINY:
                continue
            c0 = a1 * b2 - a2 * b1
            c1 = a2 * b0 - a0 * b2
            c2 = a0 * b1 - a1 * b0
            sin_part = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)      # |a||b| sin phi
            cos_part = a0 * b0 + a1 * b1 + a2 * b2                 # |a||b| cos phi
            phi = math.atan2(sin_part, cos_part)
            length = la + lb
            energy += stiffness * phi * phi / length
            # phi grad phi = (phi / S) (C grad S - S grad C) / (|a|^2 |b|^2), with
            # grad_a S = b x c / S, grad_b S = c x a / S, grad_a C = b, grad_b C = a; phi / S
            # tends to 1 / C on a straight worm and is kept finite at a fold-back.
            ab = la * lb
            if sin_part > 1e-8 * ab:
                ratio = phi / sin_part
            elif cos_part > 0.0:
                ratio = 1.0 / cos_part
            else:
                ratio = phi / (1e-8 * ab)
            g = 2.0 * stiffness / length * ratio / (ab * ab)
            bxc0 = b1 * c2 - b2 * c1
            bxc1 = b2 * c0 - b0 * c2
            bxc2 = b0 * c1 - b1 * c0
            cxa0 = c1 * a2 - c2 * a1
            cxa1 = c2 * a0 - c0 * a2
            cxa2 = c0 * a1 - c1 * a0
            s2 = sin_part * sin_part
            # dE/da and dE/db (the second part: the length in the denominator)
            h = stiffness * phi * phi / (length * length)
            ga0 = g * (cos_part * bxc0 - s2 * b0) - h * a0 / la
            ga1 = g * (cos_part * bxc1 - s2 * b1) - h * a1 / la
            ga2 = g * (cos_part * bxc2 - s2 * b2) - h * a2 / la
            gb0 = g * (cos_part * cxa0 - s2 * a0) - h * b0 / lb
            gb1 = g * (cos_part * cxa1 - s2 * a1) - h * b1 / lb
            gb2 = g * (cos_part * cxa2 - s2 * a2) - h * b2 / lb
            # a = x_i - x_{i-1}, b = x_{i+1} - x_i; force = -grad_x E
            forces[w, i - 1, 0] += ga0
            forces[w, i - 1, 1] += ga1
            forces[w, i - 1, 2] += ga2
            forces[w, i, 0] += gb0 - ga0
            forces[w, i, 1] += gb1 - ga1
            forces[w, i, 2] += gb2 - ga2
            forces[w, i + 1, 0] -= gb0
            forces[w, i + 1, 1] -= gb1
            forces[w, i + 1, 2] -= gb2
    return energy


@njit(cache=True)
def stretching_stiffness(x, rest_lengths, stiffness, tangents, springs):
    """The tangential part of the stretching Hessian, for the linearly implicit step.

    E_s = (1/2) EA sum_k l0_k (|e_k| / l0_k - 1)^2 (sec. 2.2.1, E_s; `stretching_forces_per_edge`)
    has, with respect to the edge vector e_k, the Hessian

        d^2 E_s / de_k^2 = (EA / l0_k) [t t^T + (1 - l0_k / |e_k|) (I - t t^T)],  t = e_k / |e_k|.

    The second term is negative for a compressed edge; dropping it leaves
    K_k = (EA / l0_k) t t^T, positive semi-definite, the exact Hessian at rest length and the
    part that makes the chain's top mode stiff (omega^2 = 4 EA / (l0 m)). Writes k_k = EA / l0_k
    into ``springs`` (N, n - 1) and t into ``tangents`` (N, n - 1, 3) (zero for an edge of no
    length); the edge's stiffness acts on x_k - x_{k+1}. ``rest_lengths`` (N, n - 1): each
    edge's l0_k (all l0 for `stretching_forces`).
    """
    for w in range(x.shape[0]):
        for k in range(x.shape[1] - 1):
            e0 = x[w, k + 1, 0] - x[w, k, 0]
            e1 = x[w, k + 1, 1] - x[w, k, 1]
            e2 = x[w, k + 1, 2] - x[w, k, 2]
            length = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
            springs[w, k] = stiffness / rest_lengths[w, k]
            if length > _TINY:
                tangents[w, k, 0] = e0 / length
                tangents[w, k, 1] = e1 / length
                tangents[w, k, 2] = e2 / length
            else:
                tangents[w, k, 0] = 0.0
                tangents[w, k, 1] = 0.0
                tangents[w, k, 2] = 0.0
