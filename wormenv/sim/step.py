"""The one compiled step of the rod model, and the loops that run it over K worlds.

A step of world k (velocity Verlet with the dissipation implicit; `wormenv.sim.integrator`):

1. positions x' = x + dt v + dt^2 a / 2 (and the authors' projection onto the dish, if chosen);
2. the pair lists rebuilt if the skin may have been used up (`wormenv.sim.neighbours`);
3. forces at x' (`wormenv.sim.forces`): elastic, contact, walls, twist with its frames carried
   in time, force and twist noise, the head drive;
4. the new velocity from one implicit solve of drag + viscous term + friction (and, with
   ``Fidelity.stiff_terms = "linear-implicit"``, the stiffness of stretching and contact at the
   new positions, `forces.stiffness_terms`), and the twist rate likewise;
5. a step in which a vertex would move more than ``Consts.max_move``, a contact pair is stiffer
   than ``Consts.stiff_contact`` or a velocity is not finite is taken again from the same state
   as ``Consts.substeps`` substeps of dt / substeps with the same random numbers; if that fails
   too the world stops with its last good state (`wormenv.sim.adaptive`; a dt above the
   stability bound is taken as ``Consts.pieces`` pieces every step);
6. the commit: the parity of the double-buffered fields flips, the pair lists are stored, the
   drive advances (eq. 11a) and the random-number cursor moves on.

`attempt` is a pure function of the current state into the buffers; only `run_world` commits.
`run_worlds` and `run_worlds_parallel` loop `run_world` over the worlds (the second with numba
threads, ``prange``): each world's arithmetic is the same either way, so world k of a batch is
bit-identical to a single simulator with the same seed and commands.
"""
from __future__ import annotations

import numpy as np
from numba import njit, prange

from wormenv.sim import boundaries as bd
from wormenv.sim import forces as fc
from wormenv.sim import integrator as it
from wormenv.sim import neighbours as nb
from wormenv.sim import twist as tw
from wormenv.sim.adaptive import deepest_contact
from wormenv.sim.drive import advance_head_drive
from wormenv.sim.friction import friction_pairs, twist_friction_torques
from wormenv.sim.state import NOT_FINITE, OK, PAIRS_FULL, STIFF, TOO_FAR

_EMPTY_I = np.zeros(0, dtype=np.int64)


@njit(cache=True)
def attempt(C, dt, c_prime, inv_denom, diag, off, friction_scale, stiff_limit,
            x, v, a, xb, vb, ab, theta, omega, alpha_w, tangent, director, ref_twist,
            theta_b, omega_b, alpha_b, tangent_b, director_b, ref_twist_b,
            link_pairs, vertex_pairs, x_ref, rest_lengths, row, head_theta, head_force, controlled,
            command_force, command_vertical, xi_head, forces, energies, torques, tw_scratch,
            rhs, cg, pdiag, pscratch, blocks):
    """One step of length ``dt`` from (x, v, a) and the twist state into the ``*_b`` buffers.

    The state arrays are only read. Returns (status, link pairs, vertex pairs, rebuilt,
    CG iterations): status OK, TOO_FAR (a vertex would move more than ``C.max_move``),
    STIFF (the stiffest contact pair at the new positions exceeds ``stiff_limit`` times the
    onset stiffness, `adaptive.deepest_contact`; pass inf to take any) or NOT_FINITE (a
    velocity is not finite).
    """
    new_link, new_vertex = link_pairs, vertex_pairs
    # 1. positions
    step_move = it.advance_positions(x, v, a, dt, xb)
    if C.wall_mode >= 2:
        if C.floor_on:
            bd.project_floor(xb, C.radius, 0.1)
        bd.project_wall(xb, C.dish_radius)
        # the projection puts points back but keeps their velocity (the authors' scheme): a
        # head pressing on the wall carries a velocity of ~400 mm/s while it stays put, so the
        # guard takes the move that is left after the projection
        step_move = it.largest_displacement(x, xb)
    if not step_move <= C.max_move:
        return TOO_FAR, new_link, new_vertex, False, 0
    # 2. neighbour lists
    rebuilt = nb.needs_rebuild(xb, x_ref, C)
    if rebuilt:
        new_link, new_vertex = nb.rebuild(xb, C)
    if stiff_limit < np.inf:
        stiffest, _ = deepest_contact(xb, new_link, new_vertex, C)
        if stiffest > stiff_limit:
            return STIFF, new_link, new_vertex, rebuilt, 0
    # 3. forces at the new positions
    fc.conservative_forces(xb, rest_lengths, forces, energies, C, new_link, new_vertex)
    if C.twist_on:
        # frames carried to x' by parallel transport in time (into the buffers, so that a
        # failed step leaves the old ones), then the twist energy at (x', theta')
        tangent_b[:] = tangent
        director_b[:] = director
        ref_twist_b[:] = ref_twist
        tw.advance_reference_frame(xb, tangent_b, director_b, ref_twist_b)
        it.advance_angles(theta, omega, alpha_w, dt, theta_b)
        fc.twist_torques(xb, theta_b, ref_twist_b, forces, torques, energies, C)
        if C.twist_consts[5] > 0.0:
            twist_friction_torques(xb, v, new_link, C.h_friction, C.twist_consts[5], torques, C.box)
        if C.n_twist_normals > 0:
            fc.twist_noise(torques, C, row)
    fc.active_forces(forces, C, row, head_theta, head_force, controlled, command_force,
                     command_vertical, xi_head)
    # 4. the implicit velocity
    if C.friction_on:
        fa, fb, coef = friction_pairs(xb, new_link, C.h_friction, C.rest_length, C.box)
    else:
        fa, fb, coef = _EMPTY_I, _EMPTY_I, np.zeros(0)
    if C.stiff_theta > 0.0:
        # the stiff terms linearly implicit (Fidelity.stiff_terms): K at the new positions
        # the step's displacement xb - x tells which pairs are closing in (into ``rhs``, free
        # until the solve fills it)
        for w in range(x.shape[0]):
            for i in range(x.shape[1]):
                for c in range(3):
                    rhs[w, i, c] = xb[w, i, c] - x[w, i, c]
        springs, tangents, sflat, sweights, snormal, sstiff, n_stiff = fc.stiffness_terms(
            xb, rest_lengths, C, new_link, new_vertex, rhs)
        iters = it.solve_velocity_stiff(C.integrator, C.mass, diag, off, friction_scale,
                                        C.stiff_theta, C.tol, C.max_iter, C.sweeps, v, a,
                                        forces, dt, fa, fb, coef, springs, tangents, sflat,
                                        sweights, snormal, sstiff, n_stiff, rhs, cg, blocks, vb)
    else:
        iters = it.solve_velocity(C.integrator, C.mass, c_prime, inv_denom, diag, off,
                                  friction_scale, C.tol, C.max_iter, C.sweeps, v, a, forces, dt,
                                  fa, fb, coef, rhs, cg, pdiag, pscratch, vb)
    if not it.finish_step(vb, v, a, dt, ab):
        return NOT_FINITE, new_link, new_vertex, rebuilt, iters
    if C.wall_mode == 3:
        bd.stop_at_walls(xb, vb, ab, C.radius, C.dish_radius, C.floor_on)
    if C.twist_on:
        it.twist_velocity_solve(xb, omega, alpha_w, torques, C.twist_consts[0],
                                C.twist_consts[1], C.twist_consts[2], dt, omega_b,
                                tw_scratch[0], tw_scratch[1], tw_scratch[2])
        if not it.finish_twist(omega_b, omega, alpha_w, dt, alpha_b):
            return NOT_FINITE, new_link, new_vertex, rebuilt, iters
    return OK, new_link, new_vertex, rebuilt, iters


@njit(cache=True)
def _store_pairs(S, k, link, vertex):
    """Keep the lists in world k's buffers; False if they do not fit (the caller grows them)."""
    if link.shape[0] > S.link_pairs.shape[1] or vertex.shape[0] > S.vertex_pairs.shape[1]:
        return False
    S.link_pairs[k, :link.shape[0]] = link
    S.n_link_pairs[k] = link.shape[0]
    S.vertex_pairs[k, :vertex.shape[0]] = vertex
    S.n_vertex_pairs[k] = vertex.shape[0]
    return True


@njit(cache=True)
def _fits(S, link, vertex):
    return link.shape[0] <= S.link_pairs.shape[1] and vertex.shape[0] <= S.vertex_pairs.shape[1]


@njit(cache=True)
def _in_pieces(C, n, dt_piece, c_prime, inv_denom, diag, off, friction_scale, stiff_limit,
               x, v, a, theta, omega, alpha_w, tangent, director, ref_twist,
               xb, vb, ab, theta_b, omega_b, alpha_b, tangent_b, director_b, ref_twist_b,
               link, vertex, x_ref, rest_lengths, row, head_theta, head_force, controlled,
               cmd_force, cmd_vertical, xi_head, forces, energies, torques, tw_scratch, rhs, cg,
               pdiag, pscratch, blocks):
    """The step as ``n`` pieces of ``dt_piece`` from the state (only read) into the buffers,
    with the step's random numbers held over the pieces (the factorisation passed is for
    ``dt_piece``). Returns (status, link pairs, vertex pairs, CG iterations, the positions of
    the last rebuild); on a failed piece the buffers hold nothing usable."""
    xs, vs, acc = x.copy(), v.copy(), a.copy()
    ts, os_, als = theta.copy(), omega.copy(), alpha_w.copy()
    tans, dirs, refs = tangent.copy(), director.copy(), ref_twist.copy()
    ls, vps, xr = link, vertex, x_ref.copy()
    status = OK
    iters = 0
    for _k in range(n):
        status, ls2, vps2, rb, iters = attempt(
            C, dt_piece, c_prime, inv_denom, diag, off, friction_scale, stiff_limit,
            xs, vs, acc, xb, vb, ab, ts, os_, als, tans, dirs, refs,
            theta_b, omega_b, alpha_b, tangent_b, director_b, ref_twist_b,
            ls, vps, xr, rest_lengths, row, head_theta, head_force, controlled, cmd_force,
            cmd_vertical, xi_head, forces, energies, torques, tw_scratch, rhs, cg,
            pdiag, pscratch, blocks)
        if status != OK:
            break
        xs[:] = xb
        vs[:] = vb
        acc[:] = ab
        if C.twist_on:
            ts[:] = theta_b
            os_[:] = omega_b
            als[:] = alpha_b
            tans[:] = tangent_b
            dirs[:] = director_b
            refs[:] = ref_twist_b
        ls, vps = ls2, vps2
        if rb:
            xr[:] = xs
    if status == OK:
        # the result of the pieces stands in the buffers, as after a plain step
        xb[:] = xs
        vb[:] = vs
        ab[:] = acc
        if C.twist_on:
            theta_b[:] = ts
            omega_b[:] = os_
            alpha_b[:] = als
            tangent_b[:] = tans
            director_b[:] = dirs
            ref_twist_b[:] = refs
    return status, ls, vps, iters, xr


@njit(cache=True)
def run_world(S, W, C, k, n_steps):
    """Up to ``n_steps`` committed steps of world k; returns (steps done, status).

    A step is one `attempt` of dt, or ``C.pieces`` pieces of dt / pieces when dt is above the
    stability bound (`wormenv.sim.adaptive`). A step that fails (TOO_FAR, NOT_FINITE) or meets
    a contact stiffer than ``C.stiff_contact`` (STIFF) is taken again from the same state as
    ``C.pieces * C.substeps`` substeps (`Fidelity.substeps`; 1 turns the retry and the
    contact rule off). ``S.substepped`` counts the steps taken in more than one piece.
    Stops early with the state at the last good step when the substeps fail too, or with
    PAIRS_FULL when a new pair list does not fit its buffer (nothing of that step is kept:
    grow the buffers and call again, and the step is taken exactly as it would have been).
    """
    n_worms = S.x.shape[2]
    forces, energies, torques = W.forces[k], W.energies[k], W.torques[k]
    tw_scratch, xi_head = W.twist_scratch[k], W.xi_head[k]
    rhs, cg, pdiag, pscratch = W.rhs[k], W.cg[k], W.pdiag[k], W.pscratch[k]
    blocks = W.blocks[k]
    x_ref = S.x_ref[k]
    rest_lengths = S.rest_lengths[k]
    head_theta, head_sign, head_force = S.head_theta[k], S.head_sign[k], S.head_force[k]
    controlled, cmd_turn = S.controlled[k], S.command_turn[k]
    cmd_force, cmd_vertical = S.command_force[k], S.command_vertical[k]
    nf = C.n_force_normals
    n_fine = C.pieces * C.substeps
    dt_fine = C.dt / n_fine
    # the contact rule only subdivides: without substeps there is nothing to subdivide into
    stiff_limit = C.stiff_contact if C.substeps > 1 else np.inf
    done = 0
    status = OK
    for _ in range(n_steps):
        p = S.parity[k]
        q = 1 - p
        x, xb = S.x[k, p], S.x[k, q]
        v, vb = S.v[k, p], S.v[k, q]
        a, ab = S.a[k, p], S.a[k, q]
        theta, theta_b = S.twist_angle[k, p], S.twist_angle[k, q]
        omega, omega_b = S.twist_rate[k, p], S.twist_rate[k, q]
        alpha_w, alpha_b = S.twist_acceleration[k, p], S.twist_acceleration[k, q]
        tangent, tangent_b = S.tangent[k, p], S.tangent[k, q]
        director, director_b = S.director[k, p], S.director[k, q]
        ref_twist, ref_twist_b = S.reference_twist[k, p], S.reference_twist[k, q]
        link = S.link_pairs[k, :S.n_link_pairs[k]]
        vertex = S.vertex_pairs[k, :S.n_vertex_pairs[k]]
        cursor = S.cursor[k]
        row = S.normals[k, cursor]
        for w in range(n_worms):
            for c in range(3):
                xi_head[w, c] = row[nf + (1 + c) * n_worms + w]
        if C.pieces == 1:
            status, new_link, new_vertex, rebuilt, iters = attempt(
                C, C.dt, C.c_prime, C.inv_denom, C.diag, C.off, C.friction_scale, stiff_limit,
                x, v, a, xb, vb, ab, theta, omega, alpha_w, tangent, director, ref_twist,
                theta_b, omega_b, alpha_b, tangent_b, director_b, ref_twist_b,
                link, vertex, x_ref, rest_lengths, row, head_theta, head_force, controlled,
                cmd_force, cmd_vertical, xi_head, forces, energies, torques, tw_scratch, rhs, cg,
                pdiag, pscratch, blocks)
            pieced = False
            xr_keep = x_ref
        else:
            status, new_link, new_vertex, iters, xr_keep = _in_pieces(
                C, C.pieces, C.dt / C.pieces, C.c_prime, C.inv_denom, C.diag, C.off,
                C.friction_scale, stiff_limit,
                x, v, a, theta, omega, alpha_w, tangent, director, ref_twist,
                xb, vb, ab, theta_b, omega_b, alpha_b, tangent_b, director_b, ref_twist_b,
                link, vertex, x_ref, rest_lengths, row, head_theta, head_force, controlled,
                cmd_force, cmd_vertical, xi_head, forces, energies, torques, tw_scratch, rhs, cg,
                pdiag, pscratch, blocks)
            rebuilt = True
            pieced = True
        retried = False
        if status != OK and C.substeps > 1:
            # the same step as substeps from the same state, with the same random numbers
            # (the noise is held over the step): carries a stiff collision
            retried = True
            status, new_link, new_vertex, iters, xr_keep = _in_pieces(
                C, n_fine, dt_fine, C.sub_c_prime, C.sub_inv_denom, C.sub_diag, C.sub_off,
                C.sub_friction_scale, np.inf,
                x, v, a, theta, omega, alpha_w, tangent, director, ref_twist,
                xb, vb, ab, theta_b, omega_b, alpha_b, tangent_b, director_b, ref_twist_b,
                link, vertex, x_ref, rest_lengths, row, head_theta, head_force, controlled,
                cmd_force, cmd_vertical, xi_head, forces, energies, torques, tw_scratch, rhs, cg,
                pdiag, pscratch, blocks)
            rebuilt = True
            pieced = True
        if status != OK:
            if retried:
                S.substepped[k] += 1
            break
        if rebuilt and not _fits(S, new_link, new_vertex):
            status = PAIRS_FULL
            break
        if pieced:
            S.substepped[k] += 1
        # commit
        S.parity[k] = q
        if rebuilt:
            _store_pairs(S, k, new_link, new_vertex)
            x_ref[:] = xr_keep if pieced else xb
        S.iterations[k] = iters
        base = nf
        advance_head_drive(head_theta, head_sign, head_force, controlled, cmd_turn, C.alpha,
                           C.dt, C.rotation_amp, C.flip_prob, C.head_force, C.ou_decay,
                           C.ou_amp, row[base:base + n_worms], S.uniforms[k, cursor],
                           row[base + 4 * n_worms:base + 5 * n_worms])
        S.cursor[k] = cursor + 1
        S.steps[k] += 1
        done += 1
    return done, status


@njit(cache=True)
def run_worlds(S, W, C, todo, done, status):
    """``todo[k]`` steps of every world k, one after another; results into ``done``, ``status``."""
    for k in range(todo.shape[0]):
        if todo[k] > 0:
            done[k], status[k] = run_world(S, W, C, k, todo[k])


@njit(cache=True, parallel=True)
def run_worlds_parallel(S, W, C, todo, done, status):
    """`run_worlds` with the worlds spread over numba's threads (``NUMBA_NUM_THREADS``)."""
    for k in prange(todo.shape[0]):
        if todo[k] > 0:
            done[k], status[k] = run_world(S, W, C, k, todo[k])


@njit(cache=True)
def start_world(S, W, C, k):
    """World k at rest from its positions: pair lists at x_0, then a_0 = M^-1 F(x_0) and the
    twist's I^-1 tau(x_0, theta_0) (no noise, no drive). False if the lists do not fit."""
    p = S.parity[k]
    x = S.x[k, p]
    link, vertex = nb.rebuild(x, C)
    if not _store_pairs(S, k, link, vertex):
        return False
    S.x_ref[k] = x
    forces = W.forces[k]
    fc.conservative_forces(x, S.rest_lengths[k], forces, W.energies[k], C, link, vertex)
    torques = W.torques[k]
    if C.twist_on:
        fc.twist_torques(x, S.twist_angle[k, p], S.reference_twist[k, p], forces, torques,
                         W.energies[k], C)
    a = S.a[k, p]
    if C.stiff_theta > 0.0:
        # the scheme's own a_0 = (M + theta dt^2 K / 2)^-1 F(x_0) at rest, from the recurrence
        # M a = F - C v - theta dt K (v + dt a / 2): M^-1 F would throw a vertex pressed into a
        # stiff wall or contact (theta dt^2/2) (omega dt)^2 times past it in the first step
        dt = C.dt / C.pieces
        zero = np.zeros_like(x)
        springs, tangents, sflat, sweights, snormal, sstiff, n_stiff = fc.stiffness_terms(
            x, S.rest_lengths[k], C, link, vertex, zero)
        empty_f = np.zeros(0)
        it.solve_velocity_stiff(0, C.mass, C.mass.copy(), np.zeros(x.shape[1] - 1), 0.0,
                                0.5 * C.stiff_theta, 1e-12, C.max_iter, C.sweeps, zero, zero,
                                forces, dt, _EMPTY_I, _EMPTY_I, empty_f, springs, tangents,
                                sflat, sweights, snormal, sstiff, n_stiff, W.rhs[k], W.cg[k],
                                W.blocks[k], a)
        for w in range(x.shape[0]):
            for i in range(x.shape[1]):
                for c in range(3):
                    a[w, i, c] *= 2.0 / dt
    else:
        for w in range(x.shape[0]):
            for i in range(x.shape[1]):
                for c in range(3):
                    a[w, i, c] = forces[w, i, c] / C.mass[i]
    if C.twist_on:
        alpha_w = S.twist_acceleration[k, p]
        for w in range(torques.shape[0]):
            for e in range(torques.shape[1]):
                alpha_w[w, e] = torques[w, e] / C.twist_consts[0]
    return True


@njit(cache=True)
def world_energies(S, W, C, k):
    """The conservative energies of world k's current state by slot (`state.ENERGY_TERMS`)."""
    p = S.parity[k]
    x = S.x[k, p]
    link = S.link_pairs[k, :S.n_link_pairs[k]]
    vertex = S.vertex_pairs[k, :S.n_vertex_pairs[k]]
    fc.conservative_forces(x, S.rest_lengths[k], W.forces[k], W.energies[k], C, link,
                           vertex)
    if C.twist_on:
        fc.twist_torques(x, S.twist_angle[k, p], S.reference_twist[k, p], W.forces[k],
                         W.torques[k], W.energies[k], C)
    return W.energies[k].copy()
