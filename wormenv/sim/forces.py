"""All forces of one world at one configuration: the laws composed (supplement sec. 2.2-2.3).

Each law is its own kernel in its own module and cites its equation there:

| term | kernel | equation |
|---|---|---|
| stretching | `elastic.stretching_forces` | E_s, sec. 2.2.1 |
| bending | `elastic.bending_forces` / `elastic.turning_angle_bending_forces` | E_b, sec. 2.2.1 |
| link-link contact | `contact.paper_link_contact` / `contact.segment_link_contact` | V(p), sec. 2.2.1 |
| vertex contact | `contact.vertex_contact` | V(p), h_eff = 0.75 h |
| floor and wall | `boundaries.floor_forces`, `boundaries.wall_forces` | soft walls |
| twist | `twist.twist_forces` | E_tw, eq. 6b |
| force noise | `integrator.add_force_noise` | eq. 6a |
| head drive | `drive.head_drive_forces`, `drive.head_vertical_forces` | eq. 11b / 21a |

`stiffness_terms` composes the Jacobians of the stiff laws for the linearly implicit step
(`Fidelity.stiff_terms`): `elastic.stretching_stiffness` and `contact.*_stiffness`.

The pair lists they act on come from `wormenv.sim.neighbours`; periodic boxes enter only through
``C.box`` (`wormenv.periodic`). Everything here is compiled and takes one world's arrays and
the `Consts` record ``C``: the step, the initial acceleration and `Simulator.energy` all call
these same functions.
"""
from __future__ import annotations

import numpy as np
from numba import njit

from wormenv.sim import boundaries as bd
from wormenv.sim import contact as ct
from wormenv.sim import elastic as el
from wormenv.sim import integrator as it
from wormenv.sim import twist as tw
from wormenv.sim.drive import head_drive_forces, head_vertical_forces


@njit(cache=True)
def contact_forces(x, forces, energies, C, link_pairs, vertex_pairs):
    """Link-link and vertex contact at ``x`` (energies into slots 2 and 3)."""
    if C.link_model == 1:
        energies[2] = ct.paper_link_contact(x, link_pairs, C.contact, C.h_link, C.stiffening,
                                            forces, C.end_rule, C.box)
    elif C.link_model == 2:
        energies[2] = ct.segment_link_contact(x, link_pairs, C.contact, C.h_link, C.stiffening,
                                              forces, 0.0, C.box)
    if C.vertex_on:
        energies[3] = ct.vertex_contact(x, vertex_pairs, C.contact, C.h_vertex, C.stiffening,
                                        forces, 0.0, C.box, C.vertex_dot_weight)


@njit(cache=True)
def conservative_forces(x, rest_lengths, forces, energies, C, link_pairs, vertex_pairs):
    """Zero ``forces`` and ``energies``, then add every conservative force at ``x`` but twist:
    stretching (each edge's rest length from ``rest_lengths`` if ``C.per_edge_rest``, else
    l0), bending, contact, soft walls (energies by slot of `state.ENERGY_TERMS`)."""
    forces[:] = 0.0
    energies[:] = 0.0
    if C.per_edge_rest:
        energies[0] = el.stretching_forces_per_edge(x, rest_lengths, C.stretching, forces)
    else:
        energies[0] = el.stretching_forces(x, C.rest_length, C.stretching, forces)
    if C.bend_model == 1:
        energies[1] = el.turning_angle_bending_forces(x, C.bending, forces)
    else:
        energies[1] = el.bending_forces(x, C.rest_length, C.bending, forces)
    contact_forces(x, forces, energies, C, link_pairs, vertex_pairs)
    if C.wall_mode == 1:
        if C.floor_on:
            energies[4] = bd.floor_forces(x, C.radius, C.wall_stiffness, forces)
        energies[5] = bd.wall_forces(x, C.dish_radius, C.wall_stiffness, forces)


@njit(cache=True)
def twist_torques(x, theta, ref_twist, forces, torques, energies, C):
    """The twist energy's forces into ``forces`` and torques into ``torques`` (zeroed here)."""
    torques[:] = 0.0
    energies[6] = tw.twist_forces(x, theta, ref_twist, C.rest_length, C.twist_consts[3], forces,
                                  torques, C.twist_voronoi)


@njit(cache=True)
def active_forces(forces, C, row, theta, Q, controlled, command_force, command_vertical,
                  xi_head):
    """The non-conservative forces of a step: force noise (eq. 6a) and the head drive (eq. 11b)."""
    n_worms, n = forces.shape[0], forces.shape[1]
    nf = C.n_force_normals
    if nf > 0:
        it.add_force_noise(C.noise_amp, row[:nf].reshape((n_worms, n, 3)), forces)
    head_drive_forces(theta, Q, controlled, command_force, C.head_noise_amp, xi_head, forces)
    head_vertical_forces(controlled, command_vertical, forces)


@njit(cache=True)
def twist_noise(torques, C, row):
    """White twist-noise torques (eq. 6b), from the step's normals after the drive's."""
    n_worms, ne = torques.shape[0], torques.shape[1]
    base = C.n_force_normals + 5 * n_worms
    for w in range(n_worms):
        for e in range(ne):
            torques[w, e] += C.twist_consts[4] * row[base + w * ne + e]


@njit(cache=True)
def stiffness_terms(x, rest_lengths, C, link_pairs, vertex_pairs, moved):
    """The stiffness K of the stiff terms at ``x`` for the linearly implicit velocity solve:
    (springs (N, n - 1), tangents (N, n - 1, 3)) of stretching (`elastic.stretching_stiffness`,
    each edge's rest length from ``rest_lengths``, which holds l0 for every edge unless
    ``C.per_edge_rest``) and the touching contact pairs of ``C``'s models as (flat, weights,
    normal, stiffness, count) rows (`contact.paper_link_contact_stiffness` and its siblings,
    which also take in the pairs that closed in by more than their gap over the last step's
    vertex displacements ``moved``; zeros: touching pairs only),
    then one row per vertex in a soft wall or floor (`boundaries.floor_stiffness`,
    `boundaries.wall_stiffness`). Bending and twist stay explicit
    (`integrator.stability_bound`)."""
    n_worms, n = x.shape[0], x.shape[1]
    springs = np.empty((n_worms, n - 1))
    tangents = np.empty((n_worms, n - 1, 3))
    el.stretching_stiffness(x, rest_lengths, C.stretching, tangents, springs)
    # a link pair's row, and one for each worm end among its vertices (the end rules)
    rows = 3 * link_pairs.shape[0] + (vertex_pairs.shape[0] if C.vertex_on else 0)
    if C.wall_mode == 1:
        rows += 2 * n_worms * n
    flat = np.empty((rows, 4), dtype=np.int64)
    weights = np.empty((rows, 4))
    normal = np.empty((rows, 3))
    stiffness = np.empty(rows)
    m = 0
    if C.link_model == 1:
        m = ct.paper_link_contact_stiffness(x, link_pairs, C.contact, C.h_link, C.stiffening,
                                            C.box, moved, C.end_rule, flat, weights, normal,
                                            stiffness, m)
    elif C.link_model == 2:
        m = ct.segment_link_contact_stiffness(x, link_pairs, C.contact, C.h_link,
                                              C.stiffening, C.box, 0.0, moved, flat, weights,
                                              normal, stiffness, m)
    if C.vertex_on:
        m = ct.vertex_contact_stiffness(x, vertex_pairs, C.contact, C.h_vertex, C.stiffening,
                                        C.box, 0.0, C.vertex_dot_weight, moved, flat,
                                        weights, normal, stiffness, m)
    if C.wall_mode == 1:
        if C.floor_on:
            m = bd.floor_stiffness(x, C.radius, C.wall_stiffness, flat, weights, normal,
                                   stiffness, m)
        m = bd.wall_stiffness(x, C.dish_radius, C.wall_stiffness, flat, weights, normal,
                              stiffness, m)
    return springs, tangents, flat, weights, normal, stiffness, m
