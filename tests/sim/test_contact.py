"""Contact laws: V(p) and its derivative, exact gradients, the paper model's blind spot."""
from __future__ import annotations

import math

import numpy as np
import pytest

from tests.sim.test_elastic import fd_gradient, random_worms
from wormenv.broadphase import link_pairs, vertex_pairs
from wormenv.params import WormParams
from wormenv.sim.contact import (END_WHOLE, closest_parameters, contact_energy_density,
                                 contact_force_magnitude, paper_link_contact,
                                 segment_link_contact, vertex_contact)

P = WormParams()
K, P0 = P.contact_stiffness, P.contact_stiffening


def test_force_magnitude_is_derivative_of_energy_density():
    for p in np.linspace(0.01, 0.9, 40):
        step = 1e-6
        fd = (contact_energy_density(p + step, K, P0)
              - contact_energy_density(p - step, K, P0)) / (2 * step)
        assert contact_force_magnitude(p, K, P0) == pytest.approx(fd, rel=1e-7)
    # the printed polynomial at one point
    p = 0.3
    assert contact_energy_density(p, K, P0) == pytest.approx(
        K / 2 * p ** 2 + K * P0 * (p ** 4 / 4 + p ** 6 / 6 + p ** 8 / 8), rel=1e-14)
    assert contact_force_magnitude(p, K, P0) == pytest.approx(
        K * (p + P0 * (p ** 3 + p ** 5 + p ** 7)), rel=1e-14)


def test_no_contact_for_non_positive_overlap():
    for p in (0.0, -1e-12, -0.5, -30.0):
        assert contact_energy_density(p, K, P0) == 0.0
        assert contact_force_magnitude(p, K, P0) == 0.0
    # both vanish continuously at p = 0+
    assert contact_energy_density(1e-9, K, P0) < 1e-12 * K
    assert contact_force_magnitude(1e-9, K, P0) < 1e-8 * K


def closest_distance_sampled(p0, p1, q0, q1, n=201):
    s = np.linspace(0, 1, n)
    a = p0 + s[:, None] * (p1 - p0)
    b = q0 + s[:, None] * (q1 - q0)
    return np.min(np.linalg.norm(a[:, None] - b[None], axis=2))


def test_closest_points_of_segments():
    rng = np.random.default_rng(0)
    for _ in range(200):
        p0, p1, q0, q1 = rng.normal(size=(4, 3))
        if rng.random() < 0.3:                  # (nearly) parallel cases
            q1 = q0 + (p1 - p0) * rng.uniform(-2, 2) + rng.normal(size=3) * 1e-9
        if rng.random() < 0.1:                  # a point-like segment
            q1 = q0.copy()
        s, t = closest_parameters(*(p0 - q0), *(p1 - p0), *(q1 - q0))
        assert 0.0 <= s <= 1.0 and 0.0 <= t <= 1.0
        d = np.linalg.norm(p0 + s * (p1 - p0) - q0 - t * (q1 - q0))
        # within 1e-6 rad of parallel the middle of the overlap stands in for the minimum
        assert d <= closest_distance_sampled(p0, p1, q0, q1) + 1e-8
    # parallel overlapping segments: the middle of the overlap
    s, t = closest_parameters(0, -1, 0, 2, 0, 0, 2, 0, 0)  # p = [0,2] at y=1, q = [0,2] at y=0
    assert (s, t) == (0.5, 0.5)
    s, t = closest_parameters(0, 0, 0, 0, 0, 0, 0, 0, 0)   # two points on top of each other
    assert math.isfinite(s) and math.isfinite(t)


def crumpled_pile(seed, n_worms=4, n_vertices=10, spacing=1.2):
    """Worms crowded enough that many links (or vertices) overlap (p up to ~0.5)."""
    rng = np.random.default_rng(seed)
    return random_worms(rng, n_worms=n_worms, n_vertices=n_vertices, l0=P.edge_length,
                        bend=0.9, stretch=0.1, spacing=spacing)


def contact_energy(kernel, pairs, h_eff, *rest_length):
    def energy(x):
        return kernel(x, pairs, K, h_eff, P0, np.zeros_like(x), *rest_length)
    return energy


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("model", ["segment", "vertex"])
@pytest.mark.parametrize("rest_length", [0.0, P.edge_length])
def test_contact_force_is_minus_energy_gradient(seed, model, rest_length):
    x = crumpled_pile(seed, n_worms=5 if model == "segment" else 6,
                      spacing=0.6 if model == "segment" else 0.4)
    if model == "segment":
        kernel, h_eff = segment_link_contact, P.link_contact_radius
        pairs = link_pairs(x, 2 * h_eff + 1.3 * P.edge_length, 0.0)
    else:
        kernel, h_eff = vertex_contact, P.vertex_contact_radius
        pairs = vertex_pairs(x, 2 * h_eff, 0.0)
    forces = np.zeros_like(x)
    energy = kernel(x, pairs, K, h_eff, P0, forces, rest_length)
    assert energy > 0 and len(pairs) > 5
    grad = fd_gradient(contact_energy(kernel, pairs, h_eff, rest_length), x, step=1e-7)
    np.testing.assert_allclose(forces, -grad, atol=2e-5 * np.abs(grad).max(), rtol=0)
    # internal forces: no net force on the whole system
    np.testing.assert_allclose(forces.sum(axis=(0, 1)), 0.0, atol=1e-9 * np.abs(forces).max())


def test_paper_model_matches_its_definition():
    """Midpoint distance, weight |e_i . e_j|, force along the midpoint line, half per vertex."""
    x = crumpled_pile(4)
    h_eff = P.link_contact_radius
    pairs = link_pairs(x, 2 * h_eff, 0.0)
    assert len(pairs) > 3
    forces = np.zeros_like(x)
    energy = paper_link_contact(x, pairs, K, h_eff, P0, forces)
    expected_f = np.zeros_like(x)
    expected_e = 0.0
    for wa, i, wb, j in pairs:
        ei, ej = x[wa, i + 1] - x[wa, i], x[wb, j + 1] - x[wb, j]
        r = 0.5 * (x[wa, i] + x[wa, i + 1]) - 0.5 * (x[wb, j] + x[wb, j + 1])
        d = np.linalg.norm(r)
        p = 1 - d / (2 * h_eff)
        w = abs(ei @ ej)
        f = w * K * (p + P0 * (p ** 3 + p ** 5 + p ** 7)) * r / d
        expected_e += 2 * h_eff * w * (K / 2 * p ** 2 + K * P0 * (p ** 4 / 4 + p ** 6 / 6 + p ** 8 / 8))
        expected_f[wa, i] += f / 2
        expected_f[wa, i + 1] += f / 2
        expected_f[wb, j] -= f / 2
        expected_f[wb, j + 1] -= f / 2
    assert energy == pytest.approx(expected_e, rel=1e-12)
    np.testing.assert_allclose(forces, expected_f, rtol=1e-12, atol=1e-9)
    # the whole end rule: each worm's end vertices (one link each) get twice their half;
    # interior vertices and the energy unchanged (the authors' rule, concatenated, is checked
    # against their assembly in test_authors_model.py)
    whole = np.zeros_like(x)
    assert paper_link_contact(x, pairs, K, h_eff, P0, whole, END_WHOLE) == pytest.approx(
        energy, rel=1e-12)
    ends = np.zeros(x.shape[1], dtype=bool)
    ends[[0, -1]] = True
    np.testing.assert_allclose(whole[:, ends], 2 * expected_f[:, ends], rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(whole[:, ~ends], expected_f[:, ~ends], rtol=1e-12, atol=1e-9)
    assert np.abs(expected_f[:, ends]).max() > 0          # the pile has end links in contact


def crossing_links(gap, angle):
    """Two 2-vertex 'worms' of one link each, crossing at ``angle`` with their centres ``gap`` apart."""
    l0 = P.edge_length
    x = np.zeros((2, 2, 3))
    x[0, :, 0] = [-l0 / 2, l0 / 2]
    x[1, 0] = [-l0 / 2 * math.cos(angle), -l0 / 2 * math.sin(angle), gap]
    x[1, 1] = [l0 / 2 * math.cos(angle), l0 / 2 * math.sin(angle), gap]
    return x


def test_right_angle_crossing_repels_only_in_segment_model():
    h_eff = P.link_contact_radius
    pairs = np.array([[0, 0, 1, 0]], dtype=np.int64)
    for gap in (0.8, 0.3, 0.05):                    # overlaps p = 0.36 ... 0.96
        fp, fs = np.zeros((2, 2, 3)), np.zeros((2, 2, 3))
        x = crossing_links(gap, math.pi / 2)
        paper_link_contact(x, pairs, K, h_eff, P0, fp)
        segment_link_contact(x, pairs, K, h_eff, P0, fs)
        push_paper = -fp[0, :, 2].sum()              # downward push on the lower link
        push_segment = -fs[0, :, 2].sum()
        assert abs(push_paper) < 1e-9 * push_segment
        assert push_segment > K * P.edge_length ** 2 * 0.3
        # nearly aligned links: the two models agree on the normal push
        x = crossing_links(gap, 1e-3)
        fp[:], fs[:] = 0, 0
        paper_link_contact(x, pairs, K, h_eff, P0, fp)
        segment_link_contact(x, pairs, K, h_eff, P0, fs)
        assert -fp[0, :, 2].sum() == pytest.approx(-fs[0, :, 2].sum(), rel=1e-3)


def test_segment_contact_holds_worms_apart_at_any_angle():
    """The energy barrier of a link passing through another grows without bound as gap -> 0."""
    h_eff = P.link_contact_radius
    pairs = np.array([[0, 0, 1, 0]], dtype=np.int64)
    for angle in np.linspace(0, math.pi / 2, 7):
        energies = [segment_link_contact(crossing_links(g, angle), pairs, K, h_eff, P0,
                                         np.zeros((2, 2, 3))) for g in (1.2, 0.6, 0.2, 0.0)]
        assert np.all(np.diff(energies) > 0)
        assert energies[-1] > 1e3 * energies[0]


def test_touching_segments_and_point_links_stay_finite():
    h_eff = P.link_contact_radius
    pairs = np.array([[0, 0, 1, 0]], dtype=np.int64)
    cases = [crossing_links(0.0, math.pi / 2),      # exact intersection
             crossing_links(0.0, 0.0),              # coincident
             np.zeros((2, 2, 3))]                   # two zero-length links at one point
    for x in cases:
        for kernel in (paper_link_contact, segment_link_contact):
            f = np.zeros_like(x)
            e = kernel(x, pairs, K, h_eff, P0, f)
            assert math.isfinite(e) and np.all(np.isfinite(f))
    f = np.zeros((2, 2, 3))
    e = vertex_contact(np.zeros((2, 2, 3)), pairs, K, P.vertex_contact_radius, P0, f)
    assert math.isfinite(e) and np.all(np.isfinite(f))


def test_separated_pairs_contribute_nothing():
    x = crossing_links(2 * P.link_contact_radius + 0.01, 0.3)
    pairs = np.array([[0, 0, 1, 0]], dtype=np.int64)
    for kernel in (paper_link_contact, segment_link_contact, vertex_contact):
        f = np.zeros_like(x)
        assert kernel(x, pairs, K, P.link_contact_radius, P0, f) == 0.0
        assert not f.any()


def test_straight_or_gently_bent_worm_has_no_self_contact():
    """Links i, i + 2 of a worm are closer than 2 h_eff at their near ends, but along the worm."""
    n = P.n_vertices
    s = np.arange(n) * P.edge_length
    x = np.zeros((2, n, 3))
    x[0, :, 0] = s
    x[1, :, 0] = 8.0 * np.cos(s / 8.0)                   # bent into an arc of radius 8 mm
    x[1, :, 1] = 8.0 * np.sin(s / 8.0) + 30.0
    h_eff = P.link_contact_radius
    pairs = link_pairs(x, 2 * h_eff + 1.5 * P.edge_length, 0.0)
    assert np.any(pairs[:, 3] - pairs[:, 1] == 2)
    for kernel in (paper_link_contact, segment_link_contact):
        f = np.zeros_like(x)
        assert kernel(x, pairs, K, h_eff, P0, f) == 0.0
        assert not f.any()
    # a hairpin still touches itself
    y = np.zeros((1, 12, 3))
    y[0, :6, 0] = np.arange(6) * P.edge_length
    y[0, 6:, 0] = y[0, 5::-1, 0]
    y[0, 6:, 1] = 1.0
    f = np.zeros_like(y)
    pairs = link_pairs(y, 2 * h_eff + 1.5 * P.edge_length, 0.0)
    assert segment_link_contact(y, pairs, K, h_eff, P0, f) > 0.0
    assert f[0, 0, 1] < 0 < f[0, -1, 1]                  # the two strands pushed apart


def test_periodic_kernels_see_worms_through_the_faces():
    """Worms shifted by whole periods interact exactly as the unshifted ones do in open space."""
    x = crumpled_pile(9, n_worms=5, spacing=0.6)
    box = np.array([40.0, 35.0, 0.0])
    rng = np.random.default_rng(9)
    y = x + np.concatenate([rng.integers(-3, 4, size=(5, 1, 2)) * box[:2],
                            np.zeros((5, 1, 1))], axis=2)
    cut = 2 * P.link_contact_radius + 1.3 * P.edge_length
    cases = [(lambda *a, box=None: paper_link_contact(*a, False, box), P.link_contact_radius,
              "link"),
             (lambda *a, box=None: segment_link_contact(*a, 0.0, box), P.link_contact_radius,
              "link"),
             (lambda *a, box=None: vertex_contact(*a, 0.0, box), P.vertex_contact_radius,
              "vertex")]
    for kernel, h_eff, kind in cases:
        if kind == "link":
            pairs, wrapped = link_pairs(x, cut, 0.0), link_pairs(y, cut, 0.0, 1, box)
        else:
            pairs = vertex_pairs(x, 2 * h_eff, 0.0)
            wrapped = vertex_pairs(y, 2 * h_eff, 0.0, 1, box)
        assert sorted(map(tuple, pairs)) == sorted(map(tuple, wrapped))
        f_open, f_periodic = np.zeros_like(x), np.zeros_like(x)
        e_open = kernel(x, pairs, K, h_eff, P0, f_open)
        e_periodic = kernel(y, wrapped, K, h_eff, P0, f_periodic, box=box)
        assert e_open > 0
        assert e_periodic == pytest.approx(e_open, rel=1e-9)
        np.testing.assert_allclose(f_periodic, f_open, rtol=0, atol=1e-7 * np.abs(f_open).max())


@pytest.mark.parametrize("model", ["paper", "segment"])
def test_link_pushed_onto_a_crossing_link(model):
    """A link pushed down onto another at right angles (overdamped, no stretching stiffness):
    the paper model lets it through, the segment model (rest-length weight) holds it at the
    overlap where contact balances the push."""
    h_eff = P.link_contact_radius
    x = crossing_links(2.0, math.pi / 2)
    pairs = np.array([[0, 0, 1, 0]], dtype=np.int64)
    push = 500.0                                 # uN on each vertex of the upper link
    drag, dt = 1.0, 1e-5            # uN s/mm; dt 1/5 of the contact's overdamped bound
    for _ in range(2_000):
        f = np.zeros_like(x)
        if model == "paper":
            paper_link_contact(x, pairs, K, h_eff, P0, f)
        else:
            segment_link_contact(x, pairs, K, h_eff, P0, f, P.edge_length)
        f[1, :, 2] -= push
        x[1] += dt * f[1] / drag                 # the lower link is held fixed
    gap = x[1, :, 2].mean() - x[0, :, 2].mean()
    if model == "paper":
        assert gap < -1.0                        # went straight through
    else:
        p = 1 - gap / (2 * h_eff)
        assert 0 < gap < 2 * h_eff
        assert P.edge_length ** 2 * contact_force_magnitude(p, K, P0) == \
            pytest.approx(2 * push, rel=1e-3)


def test_all_kernels_stay_finite_on_degenerate_worms():
    """Coincident vertices, zero-length and folded edges, collinear and stacked worms: every
    kernel returns finite energies and forces (the simulator turns blow-ups into errors)."""
    from wormenv.sim.elastic import bending_forces, stretching_forces, turning_angle_bending_forces
    from wormenv.sim.friction import friction_pairs, twist_friction_torques
    from wormenv.sim.twist import (advance_reference_frame, initial_reference_frame,
                                   twist_forces, twist_viscous_torques)
    rng = np.random.default_rng(12)
    for trial in range(30):
        x = np.round(rng.normal(size=(3, 8, 3)) * 0.7, 1)   # a coarse lattice: many coincidences
        x[trial % 3, 2:5] = x[trial % 3, 2]                 # a run of coincident vertices
        if trial % 4 == 0:
            x[1] = x[0]                                      # two worms on top of each other
        h_eff = P.link_contact_radius
        links = link_pairs(x, 2 * h_eff + 2.0, 0.0)
        verts = vertex_pairs(x, 2 * P.vertex_contact_radius, 0.0)
        f = np.zeros_like(x)
        torques = np.zeros((3, 7))
        energies = [
            stretching_forces(x, 0.9, 1.0, f), bending_forces(x, 0.9, 1.0, f),
            turning_angle_bending_forces(x, 1.0, f),
            paper_link_contact(x, links, K, h_eff, P0, f),
            segment_link_contact(x, links, K, h_eff, P0, f),
            segment_link_contact(x, links, K, h_eff, P0, f, 0.9),
            vertex_contact(x, verts, K, P.vertex_contact_radius, P0, f),
            vertex_contact(x, verts, K, P.vertex_contact_radius, P0, f, 0.9)]
        tangent, director = initial_reference_frame(x)
        ref_twist = np.zeros((3, 6))
        advance_reference_frame(x + 0.01, tangent, director, ref_twist)
        energies.append(twist_forces(x, rng.normal(size=(3, 7)), ref_twist, 0.9, 1.0, f, torques))
        energies.append(twist_viscous_torques(x, rng.normal(size=(3, 7)), 0.9, 1.0, torques))
        a, b, c = friction_pairs(x, links, h_eff, 0.9)
        twist_friction_torques(x, rng.normal(size=x.shape), links, h_eff, 1.0, torques)
        assert np.all(np.isfinite(energies)), energies
        assert np.all(np.isfinite(f)) and np.all(np.isfinite(torques)) and np.all(np.isfinite(c))
        for arr in (tangent, director, ref_twist):
            assert np.all(np.isfinite(arr))
