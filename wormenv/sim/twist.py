"""Dynamic twist: reference frames, reference twist, twist energy and torques (sec. 2.2.1, eq. 6b).

Each edge e of a worm carries a unit reference director u_e perpendicular to its tangent t_e and
a twist angle theta_e: the material director d1 is u_e rotated by theta_e about t_e. The
reference frame is *parallel-transported in time*: whenever the positions change, every u_e is
rotated by the smallest rotation that takes the old tangent to the new one, so the reference
frame never twists on its own (Bergou et al. 2010; the authors' simulator does the same).

The twist of the material frame at interior vertex i, between edges i - 1 and i, is

    m_i = theta_i - theta_{i-1} + m_ref_i,

where the reference twist m_ref_i is the signed angle about t_i from the *space*-parallel
transport of u_{i-1} onto edge i to u_i. The discrete twist energy (sec. 2.2.1, E_tw) is

    E_tw = sum_i mu_b J m_i^2 / (2 l_i)         (twist density m_i / l_i, Voronoi length l_i),

with l_i the rest length l0 or (``Fidelity.twist_length="voronoi"``, the authors') the current
Voronoi length (|e_{i-1}| + |e_i|) / 2.

Its gradient in the twist angles gives the elastic torques tau_e = -dE/dtheta_e of eq. 6b; its
gradient in the positions follows from dm_ref_i / dx (kb_i / (2 |e|) on the three vertices of the
bend, kb the curvature binormal of ``elastic.bending_forces``) and is exact for frames that are
parallel-transported in time (tested against finite differences that transport the frames).

What the simulator keeps per worm, and calls each step (shapes for N worms of n vertices):

    tangent (N, n-1, 3), director (N, n-1, 3) = initial_reference_frame(x)   # once, at reset
    ref_twist = np.zeros((N, n-2)); theta = np.zeros((N, n-1)); omega = np.zeros((N, n-1))
    each step, after the positions x moved:
        advance_reference_frame(x, tangent, director, ref_twist)   # transport + reference twist
        theta += dt * omega                                         # (the integrator's choice)
        energy = twist_forces(x, theta, ref_twist, l0, mu_b J, forces, torques)
        twist_viscous_torques(x, omega, l0, eta J, torques)         # -eta I3 (w3 t)'' . t
    and integrates rho J l0 domega/dt = torques - gamma_d J l0 omega + twist noise.

Only ``theta``, ``omega``, ``director`` and ``ref_twist`` are state (``tangent`` is the unit
tangent at the last update and can be rebuilt from x); checkpoint them to continue bit-identically.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from wormenv.sim.elastic import edge_pair

_TINY = 1e-300


@njit(cache=True)
def _transport(t1x, t1y, t1z, t2x, t2y, t2z, ux, uy, uz):
    """The smallest rotation taking unit t1 to unit t2, applied to u."""
    c = t1x * t2x + t1y * t2y + t1z * t2z
    if c <= -1.0 + 1e-12:
        # antiparallel tangents: any half-turn about an axis normal to t1 will do; the one
        # about u leaves u (normal to t1) unchanged
        return ux, uy, uz
    bx = t1y * t2z - t1z * t2y
    by = t1z * t2x - t1x * t2z
    bz = t1x * t2y - t1y * t2x
    k = (bx * ux + by * uy + bz * uz) / (1.0 + c)
    return (c * ux + (by * uz - bz * uy) + k * bx,
            c * uy + (bz * ux - bx * uz) + k * by,
            c * uz + (bx * uy - by * ux) + k * bz)


@njit(cache=True)
def _unit_edge(x, w, k):
    e0 = x[w, k + 1, 0] - x[w, k, 0]
    e1 = x[w, k + 1, 1] - x[w, k, 1]
    e2 = x[w, k + 1, 2] - x[w, k, 2]
    length = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
    if length <= _TINY:
        return 0.0, 0.0, 0.0, 0.0
    return e0 / length, e1 / length, e2 / length, length


@njit(cache=True)
def _orthonormalize(tx, ty, tz, ux, uy, uz):
    """u made normal to t and of unit length (guards against drift and degenerate input)."""
    d = ux * tx + uy * ty + uz * tz
    ux -= d * tx
    uy -= d * ty
    uz -= d * tz
    norm = math.sqrt(ux * ux + uy * uy + uz * uz)
    if norm <= 1e-8:
        # u was (nearly) along t: take any normal of t
        if abs(tx) < 0.9:
            ux, uy, uz = 0.0, -tz, ty
        else:
            ux, uy, uz = tz, 0.0, -tx
        norm = math.sqrt(ux * ux + uy * uy + uz * uz)
        if norm <= _TINY:
            return 1.0, 0.0, 0.0
    return ux / norm, uy / norm, uz / norm


@njit(cache=True)
def initial_reference_frame(x):
    """Unit tangents and reference directors with zero reference twist along each worm.

    The first director is horizontal-ish ((t x z) x t, as in the authors' code), the others its
    space-parallel transport along the worm. Returns ``(tangent, director)``, both (N, n-1, 3).
    """
    n_worms, n_edges = x.shape[0], x.shape[1] - 1
    tangent = np.zeros((n_worms, n_edges, 3))
    director = np.zeros((n_worms, n_edges, 3))
    for w in range(n_worms):
        for k in range(n_edges):
            tx, ty, tz, _ = _unit_edge(x, w, k)
            if tx == 0.0 and ty == 0.0 and tz == 0.0:
                tx = 1.0 if k == 0 else tangent[w, k - 1, 0]
                if k > 0:
                    ty = tangent[w, k - 1, 1]
                    tz = tangent[w, k - 1, 2]
            tangent[w, k, 0] = tx
            tangent[w, k, 1] = ty
            tangent[w, k, 2] = tz
        tx, ty, tz = tangent[w, 0, 0], tangent[w, 0, 1], tangent[w, 0, 2]
        # (t x z) x t = z - (t . z) t
        ux, uy, uz = _orthonormalize(tx, ty, tz, 0.0, 0.0, 1.0)
        director[w, 0, 0] = ux
        director[w, 0, 1] = uy
        director[w, 0, 2] = uz
        for k in range(1, n_edges):
            ux, uy, uz = _transport(tangent[w, k - 1, 0], tangent[w, k - 1, 1],
                                    tangent[w, k - 1, 2], tangent[w, k, 0], tangent[w, k, 1],
                                    tangent[w, k, 2], ux, uy, uz)
            ux, uy, uz = _orthonormalize(tangent[w, k, 0], tangent[w, k, 1], tangent[w, k, 2],
                                         ux, uy, uz)
            director[w, k, 0] = ux
            director[w, k, 1] = uy
            director[w, k, 2] = uz
    return tangent, director


@njit(cache=True)
def transport_reference_frame(x, tangent, director):
    """Parallel-transport every director in time from the stored tangent to the edge of ``x``.

    Updates ``tangent`` and ``director`` in place. A zero-length edge keeps its old frame.
    """
    n_worms, n_edges = x.shape[0], x.shape[1] - 1
    for w in range(n_worms):
        for k in range(n_edges):
            tx, ty, tz, length = _unit_edge(x, w, k)
            if length <= _TINY:
                continue
            ux, uy, uz = _transport(tangent[w, k, 0], tangent[w, k, 1], tangent[w, k, 2],
                                    tx, ty, tz, director[w, k, 0], director[w, k, 1],
                                    director[w, k, 2])
            ux, uy, uz = _orthonormalize(tx, ty, tz, ux, uy, uz)
            tangent[w, k, 0] = tx
            tangent[w, k, 1] = ty
            tangent[w, k, 2] = tz
            director[w, k, 0] = ux
            director[w, k, 1] = uy
            director[w, k, 2] = uz


@njit(cache=True)
def update_reference_twist(tangent, director, ref_twist):
    """Reference twist m_ref_i at each interior vertex, in place in ``ref_twist`` (N, n-2).

    The signed angle about t_i from the space transport of u_{i-1} to u_i, on the branch
    (+- 2 pi k) nearest the previous value, so that the twist stays continuous beyond +-pi.
    """
    n_worms, n_edges = tangent.shape[0], tangent.shape[1]
    two_pi = 2.0 * math.pi
    for w in range(n_worms):
        for i in range(1, n_edges):
            tx, ty, tz = tangent[w, i, 0], tangent[w, i, 1], tangent[w, i, 2]
            px, py, pz = _transport(tangent[w, i - 1, 0], tangent[w, i - 1, 1],
                                    tangent[w, i - 1, 2], tx, ty, tz, director[w, i - 1, 0],
                                    director[w, i - 1, 1], director[w, i - 1, 2])
            ux, uy, uz = director[w, i, 0], director[w, i, 1], director[w, i, 2]
            sin_part = (py * uz - pz * uy) * tx + (pz * ux - px * uz) * ty + (px * uy - py * ux) * tz
            cos_part = px * ux + py * uy + pz * uz
            angle = math.atan2(sin_part, cos_part)
            prev = ref_twist[w, i - 1]
            ref_twist[w, i - 1] = angle + two_pi * math.floor((prev - angle) / two_pi + 0.5)


@njit(cache=True)
def advance_reference_frame(x, tangent, director, ref_twist):
    """One step's frame bookkeeping: transport in time to ``x``, then the new reference twist."""
    transport_reference_frame(x, tangent, director)
    update_reference_twist(tangent, director, ref_twist)


@njit(cache=True)
def twist_forces(x, theta, ref_twist, rest_length, stiffness, forces, torques, voronoi=False):
    """Twist energy E_tw = sum_i mu_b J m_i^2 / (2 l_i) (sec. 2.2.1, E_tw; torques of eq. 6b).

    m_i = theta_i - theta_{i-1} + ref_twist_i; l_i is the Voronoi length of vertex i: the rest
    length l0 (``rest_length``), or with ``voronoi`` the current (|e_{i-1}| + |e_i|) / 2, as the
    authors' code takes it (its gradient then adds a pull along the two edges: a twisted vertex
    gains by lengthening). Adds -dE/dx into ``forces`` (N, n, 3) and -dE/dtheta into
    ``torques`` (N, n-1), uN mm; ``stiffness`` is mu_b J (uN mm^2); returns E_tw.
    ``ref_twist`` must belong to ``x`` (call :func:`advance_reference_frame` first).
    """
    n_worms, n_vertices = x.shape[0], x.shape[1]
    inv_l0 = 1.0 / rest_length
    energy = 0.0
    for w in range(n_worms):
        for i in range(1, n_vertices - 1):
            m = theta[w, i] - theta[w, i - 1] + ref_twist[w, i - 1]
            a0, a1, a2, b0, b1, b2, la, lb = edge_pair(x, w, i)
            inv_l = inv_l0
            if voronoi:
                if la <= _TINY or lb <= _TINY:
                    continue
                inv_l = 2.0 / (la + lb)
            energy += 0.5 * stiffness * m * m * inv_l
            g = stiffness * m * inv_l                    # dE/dm_i
            torques[w, i] -= g
            torques[w, i - 1] += g
            if la <= _TINY or lb <= _TINY:
                continue
            if voronoi:
                # -dE/dl_i dl_i/dx with dE/dl_i = -mu_b J m^2 / (2 l_i^2), dl_i = (d|a| + d|b|)/2
                c = 0.25 * stiffness * m * m * inv_l * inv_l
                ca = c / la
                cb = c / lb
                forces[w, i - 1, 0] -= ca * a0
                forces[w, i - 1, 1] -= ca * a1
                forces[w, i - 1, 2] -= ca * a2
                forces[w, i, 0] += ca * a0 - cb * b0
                forces[w, i, 1] += ca * a1 - cb * b1
                forces[w, i, 2] += ca * a2 - cb * b2
                forces[w, i + 1, 0] += cb * b0
                forces[w, i + 1, 1] += cb * b1
                forces[w, i + 1, 2] += cb * b2
            d = la * lb + a0 * b0 + a1 * b1 + a2 * b2
            d = max(d, 1e-12 * la * lb)
            # kb = 2 a x b / d; dm/dx_{i-1} = -kb / (2|a|), dm/dx_{i+1} = kb / (2|b|)
            s = g / d
            k0 = s * (a1 * b2 - a2 * b1)
            k1 = s * (a2 * b0 - a0 * b2)
            k2 = s * (a0 * b1 - a1 * b0)
            fa = 1.0 / la
            fb = 1.0 / lb
            forces[w, i - 1, 0] += fa * k0
            forces[w, i - 1, 1] += fa * k1
            forces[w, i - 1, 2] += fa * k2
            forces[w, i, 0] += (fb - fa) * k0
            forces[w, i, 1] += (fb - fa) * k1
            forces[w, i, 2] += (fb - fa) * k2
            forces[w, i + 1, 0] -= fb * k0
            forces[w, i + 1, 1] -= fb * k1
            forces[w, i + 1, 2] -= fb * k2
    return energy


@njit(cache=True)
def twist_viscous_torques(x, omega, rest_length, eta_j, torques):
    """Internal twist damping -eta I3 (omega_3 t)'' . t of eq. 6b, discretised over vertices.

    From the dissipation R = (eta J / 2) sum_i |omega_i t_i - omega_{i-1} t_{i-1}|^2 / l0 over
    interior vertices: tau_e = -eta J sum_{i ~ e} (omega_e - cos(phi_i) omega_other) / l0, a
    symmetric positive semi-definite operator (free ends), as in the authors' code. ``omega``
    is (N, n-1) rad/s, ``eta_j`` is eta J; adds into ``torques`` and returns the power 2R >= 0.
    """
    n_worms, n_edges = omega.shape[0], omega.shape[1]
    g = eta_j / rest_length
    power = 0.0
    for w in range(n_worms):
        for i in range(1, n_edges):
            ax, ay, az, la = _unit_edge(x, w, i - 1)
            bx, by, bz, lb = _unit_edge(x, w, i)
            cos_phi = ax * bx + ay * by + az * bz
            o_prev = omega[w, i - 1]
            o_next = omega[w, i]
            torques[w, i - 1] -= g * (o_prev - cos_phi * o_next)
            torques[w, i] -= g * (o_next - cos_phi * o_prev)
            power += g * (o_prev * o_prev + o_next * o_next - 2.0 * cos_phi * o_prev * o_next)
    return power
