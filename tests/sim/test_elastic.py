"""Stretching and bending: forces are minus the gradient of the returned energy."""
from __future__ import annotations

import math

import numpy as np
import pytest

from wormenv.params import WormParams
from wormenv.sim.elastic import bending_forces, stretching_forces, turning_angle_bending_forces


def random_worms(rng, n_worms=3, n_vertices=12, l0=0.9, bend=0.5, stretch=0.1, spacing=3.0):
    """Worms as random walks: edge lengths l0 (1 +- stretch), turning angles up to ``bend`` rad."""
    x = np.empty((n_worms, n_vertices, 3))
    for w in range(n_worms):
        x[w, 0] = rng.normal(size=3) * spacing
        t = rng.normal(size=3)
        t /= np.linalg.norm(t)
        for k in range(1, n_vertices):
            kick = rng.normal(size=3)
            kick -= kick.dot(t) * t
            t = t + bend * kick
            t /= np.linalg.norm(t)
            x[w, k] = x[w, k - 1] + l0 * (1.0 + stretch * rng.uniform(-1, 1)) * t
    return x


def fd_gradient(energy, x, step=1e-6):
    """Central finite-difference gradient of ``energy(x)`` over every coordinate."""
    grad = np.zeros_like(x)
    flat, gflat = x.reshape(-1), grad.reshape(-1)
    for i in range(flat.size):
        old = flat[i]
        flat[i] = old + step
        e_plus = energy(x)
        flat[i] = old - step
        e_minus = energy(x)
        flat[i] = old
        gflat[i] = (e_plus - e_minus) / (2.0 * step)
    return grad


def kernel_energy(kernel, *args):
    def energy(x):
        return kernel(x, *args, np.zeros_like(x))
    return energy


def kernel_forces(kernel, x, *args):
    forces = np.zeros_like(x)
    energy = kernel(x, *args, forces)
    return energy, forces


@pytest.mark.parametrize("kernel,stiffness", [(stretching_forces, 785.0),
                                              (bending_forces, 0.49)])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_force_is_minus_energy_gradient(kernel, stiffness, seed):
    rng = np.random.default_rng(seed)
    x = random_worms(rng, bend=0.6, stretch=0.15)
    l0 = 0.9
    energy, forces = kernel_forces(kernel, x, l0, stiffness)
    assert energy > 0
    grad = fd_gradient(kernel_energy(kernel, l0, stiffness), x)
    scale = np.abs(grad).max()
    np.testing.assert_allclose(forces, -grad, atol=1e-6 * scale, rtol=0)


def test_forces_add_into_existing_array():
    rng = np.random.default_rng(5)
    x = random_worms(rng)
    _, alone = kernel_forces(bending_forces, x, 0.9, 0.5)
    forces = np.ones_like(x)
    bending_forces(x, 0.9, 0.5, forces)
    np.testing.assert_allclose(forces, alone + 1.0, atol=1e-12)


def test_elastic_forces_are_internal():
    """No net force and no net torque on any worm: the energies are rigid-motion invariant."""
    rng = np.random.default_rng(7)
    x = random_worms(rng, n_worms=4, bend=0.8, stretch=0.2)
    for kernel in (stretching_forces, bending_forces):
        _, f = kernel_forces(kernel, x, 0.9, 1.0)
        np.testing.assert_allclose(f.sum(axis=1), 0.0, atol=1e-10)
        np.testing.assert_allclose(np.cross(x, f).sum(axis=1), 0.0, atol=1e-10)


def test_straight_worm_feels_no_bending_force():
    p = WormParams()
    s = np.arange(p.n_vertices) * p.edge_length * 1.03          # straight, slightly stretched
    direction = np.array([0.3, -0.5, 0.8]) / math.sqrt(0.98)
    x = np.stack([s[:, None] * direction + [1.0, 2.0, 0.9], s[:, None] * -direction])
    energy, forces = kernel_forces(bending_forces, x, p.edge_length, p.bending_stiffness)
    assert energy == pytest.approx(0.0, abs=1e-20)
    assert np.abs(forces).max() < 1e-12


def test_stretching_energy_of_uniform_strain_matches_continuum():
    """(1/2) EA L strain^2 for a straight worm stretched uniformly, and zero at rest length."""
    p = WormParams()
    for strain in (0.0, 0.02, -0.05):
        s = np.arange(p.n_vertices) * p.edge_length * (1 + strain)
        x = np.zeros((1, p.n_vertices, 3))
        x[0, :, 0] = s
        energy, forces = kernel_forces(stretching_forces, x, p.edge_length,
                                       p.stretching_stiffness)
        expected = 0.5 * p.stretching_stiffness * p.length * strain ** 2
        assert energy == pytest.approx(expected, rel=1e-10, abs=1e-18)
        # Only the end vertices feel the tension EA strain.
        assert forces[0, 0, 0] == pytest.approx(p.stretching_stiffness * strain, abs=1e-9)
        assert np.abs(forces[0, 1:-1]).max() < 1e-9


def test_bending_energy_of_a_circle_matches_continuum():
    """A ring of radius R: (1/2) E_b I L / R^2 up to the O(l0^2 / R^2) discretisation error."""
    n, radius = 200, 5.0
    phi = np.linspace(0, 2 * np.pi * (n - 1) / n, n)
    x = np.zeros((1, n, 3))
    x[0, :, 0] = radius * np.cos(phi)
    x[0, :, 1] = radius * np.sin(phi)
    l0 = 2 * radius * math.sin(np.pi / n)
    energy, _ = kernel_forces(bending_forces, x, l0, 2.0)
    # n - 2 interior vertices of a closed ring of n edges
    expected = 0.5 * 2.0 * (n - 2) * l0 / radius ** 2
    assert energy == pytest.approx(expected, rel=1e-3)


def test_fold_back_and_zero_length_edges_stay_finite():
    x = np.zeros((1, 4, 3))
    x[0, 1] = [1.0, 0, 0]
    x[0, 2] = [0.0, 0, 0]        # exact fold-back at vertex 1
    x[0, 3] = [0.0, 0, 0]        # zero-length edge
    for kernel in (stretching_forces, bending_forces):
        energy, forces = kernel_forces(kernel, x, 1.0, 1.0)
        assert math.isfinite(energy)
        assert np.all(np.isfinite(forces))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_turning_angle_bending_is_exact_and_close_to_kb_form(seed):
    """The authors' phi^2 / (|e_{i-1}| + |e_i|): exact gradient, and within O(phi^2, strain)
    of the curvature-binormal form for gently bent worms."""
    rng = np.random.default_rng(seed)
    x = random_worms(rng, bend=0.6, stretch=0.15)
    forces = np.zeros_like(x)
    energy = turning_angle_bending_forces(x, 0.49, forces)
    grad = fd_gradient(lambda y: turning_angle_bending_forces(y, 0.49, np.zeros_like(y)), x)
    np.testing.assert_allclose(forces, -grad, atol=1e-6 * np.abs(grad).max(), rtol=0)
    np.testing.assert_allclose(forces.sum(axis=1), 0.0, atol=1e-10)
    gentle = random_worms(rng, bend=0.05, stretch=0.0, l0=0.9)
    e_phi = turning_angle_bending_forces(gentle, 0.49, np.zeros_like(gentle))
    e_kb = bending_forces(gentle, 0.9, 0.49, np.zeros_like(gentle))
    assert e_phi == pytest.approx(e_kb, rel=0.01)
    assert energy > 0


def test_turning_angle_bending_straight_and_folded():
    x = np.zeros((1, 5, 3))
    x[0, :, 0] = np.arange(5) * 0.9
    f = np.zeros_like(x)
    assert turning_angle_bending_forces(x, 1.0, f) == 0.0
    assert np.abs(f).max() < 1e-12
    x[0, 3:, 0] = [0.9, 0.0]                     # an exact fold-back at vertex 2... and 3
    f = np.zeros_like(x)
    e = turning_angle_bending_forces(x, 1.0, f)
    assert math.isfinite(e) and np.all(np.isfinite(f))
