"""Dynamic twist: frames transported in time, reference twist, exact twist gradients."""
from __future__ import annotations

import math

import numpy as np
import pytest

from tests.sim.test_elastic import random_worms
from wormenv.params import WormParams
from wormenv.sim.twist import (advance_reference_frame, initial_reference_frame,
                               transport_reference_frame, twist_forces, twist_viscous_torques,
                               update_reference_twist)

P = WormParams()
BETA = P.twisting_stiffness


class TwistState:
    """The simulator's twist bookkeeping for one configuration, for finite differences."""

    def __init__(self, x, rng):
        self.x = x.copy()
        self.tangent, self.director = initial_reference_frame(x)
        self.ref_twist = np.zeros((x.shape[0], x.shape[1] - 2))
        # frames that have seen some history: wiggle the worm, transport, come back
        for _ in range(3):
            y = x + rng.normal(size=x.shape) * 0.05
            advance_reference_frame(y, self.tangent, self.director, self.ref_twist)
        advance_reference_frame(x, self.tangent, self.director, self.ref_twist)
        self.theta = rng.normal(size=(x.shape[0], x.shape[1] - 1))

    def energy_at(self, y, theta=None, voronoi=False):
        """Energy after moving to y with the frames transported in time (state unchanged)."""
        t, d, m = self.tangent.copy(), self.director.copy(), self.ref_twist.copy()
        advance_reference_frame(y, t, d, m)
        return twist_forces(y, self.theta if theta is None else theta, m, 0.9, BETA,
                            np.zeros_like(y), np.zeros_like(self.theta), voronoi)


@pytest.mark.parametrize("seed,voronoi", [(0, False), (1, False), (2, False), (0, True),
                                          (1, True)])
def test_twist_force_is_minus_energy_gradient(seed, voronoi):
    """Exact gradients, with the Voronoi length l0 or (the authors') the current one."""
    rng = np.random.default_rng(seed)
    x = random_worms(rng, n_worms=3, n_vertices=10, l0=0.9, bend=0.7, stretch=0.1)
    state = TwistState(x, rng)
    forces, torques = np.zeros_like(x), np.zeros_like(state.theta)
    energy = twist_forces(x, state.theta, state.ref_twist, 0.9, BETA, forces, torques, voronoi)
    assert energy == pytest.approx(state.energy_at(x, voronoi=voronoi), rel=1e-12)
    assert energy > 0

    step = 1e-6
    grad = np.zeros_like(x)
    for idx in np.ndindex(x.shape):
        plus, minus = x.copy(), x.copy()
        plus[idx] += step
        minus[idx] -= step
        grad[idx] = (state.energy_at(plus, voronoi=voronoi)
                     - state.energy_at(minus, voronoi=voronoi)) / (2 * step)
    assert np.abs(grad).max() > 0.1 * BETA       # bent and twisted: positions feel the twist
    np.testing.assert_allclose(forces, -grad, atol=1e-6 * np.abs(grad).max(), rtol=0)

    grad_theta = np.zeros_like(state.theta)
    for idx in np.ndindex(state.theta.shape):
        plus, minus = state.theta.copy(), state.theta.copy()
        plus[idx] += step
        minus[idx] -= step
        grad_theta[idx] = (state.energy_at(x, plus, voronoi)
                           - state.energy_at(x, minus, voronoi)) / (2 * step)
    np.testing.assert_allclose(torques, -grad_theta, atol=1e-6 * np.abs(grad_theta).max())
    # the energy depends on differences of theta only: the torques cancel on each worm
    np.testing.assert_allclose(torques.sum(axis=1), 0.0, atol=1e-12 * np.abs(torques).max())


def test_initial_frame_is_orthonormal_with_zero_reference_twist():
    rng = np.random.default_rng(4)
    x = random_worms(rng, n_worms=4, n_vertices=15, bend=1.0)
    tangent, director = initial_reference_frame(x)
    edges = x[:, 1:] - x[:, :-1]
    np.testing.assert_allclose(tangent, edges / np.linalg.norm(edges, axis=2, keepdims=True),
                               atol=1e-14)
    np.testing.assert_allclose(np.linalg.norm(director, axis=2), 1.0, atol=1e-14)
    np.testing.assert_allclose(np.sum(director * tangent, axis=2), 0.0, atol=1e-14)
    ref_twist = np.full((4, 13), 0.3)
    update_reference_twist(tangent, director, ref_twist)
    np.testing.assert_allclose(ref_twist, 0.0, atol=1e-12)


def test_uniformly_twisted_straight_worm():
    """Straight worm, theta growing linearly: E = mu J (n_edges - 1) dtheta^2 / (2 l0), torque at the ends."""
    n, l0, dtheta = 20, P.edge_length, 0.05
    x = np.zeros((1, n, 3))
    x[0, :, 0] = np.arange(n) * l0
    tangent, director = initial_reference_frame(x)
    ref_twist = np.zeros((1, n - 2))
    update_reference_twist(tangent, director, ref_twist)
    theta = dtheta * np.arange(n - 1)[None, :]
    forces, torques = np.zeros_like(x), np.zeros((1, n - 1))
    energy = twist_forces(x, theta, ref_twist, l0, BETA, forces, torques)
    assert energy == pytest.approx(BETA * (n - 2) * dtheta ** 2 / (2 * l0), rel=1e-12)
    assert np.abs(forces).max() < 1e-15          # a straight twisted rod feels no force
    np.testing.assert_allclose(torques[0, 1:-1], 0.0, atol=1e-15)
    assert torques[0, 0] == pytest.approx(BETA * dtheta / l0)
    assert torques[0, -1] == pytest.approx(-BETA * dtheta / l0)


def test_transport_keeps_frames_orthonormal_and_translation_changes_nothing():
    rng = np.random.default_rng(8)
    x = random_worms(rng, n_worms=2, n_vertices=12, bend=0.8)
    tangent, director = initial_reference_frame(x)
    ref_twist = np.zeros((2, 10))
    for _ in range(500):
        x = x + rng.normal(size=x.shape) * 0.03
        advance_reference_frame(x, tangent, director, ref_twist)
    np.testing.assert_allclose(np.linalg.norm(director, axis=2), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.sum(director * tangent, axis=2), 0.0, atol=1e-12)
    before = (tangent.copy(), director.copy(), ref_twist.copy())
    advance_reference_frame(x + [5.0, -2.0, 1.0], tangent, director, ref_twist)
    for old, new in zip(before, (tangent, director, ref_twist)):
        np.testing.assert_allclose(new, old, atol=1e-13)


@pytest.mark.parametrize("cone", [0.7, 2.0])
def test_reference_twist_holonomy_of_a_cone(cone):
    """Edge 1 swept once around a cone about edge 0: the reference twist gains the enclosed
    solid angle 2 pi (1 - cos cone), continuously past +-pi (cone = 2 gives 8.9 rad)."""
    def worm(phi):
        x = np.zeros((1, 3, 3))
        x[0, 1] = [0.0, 0.0, 1.0]
        x[0, 2] = x[0, 1] + [math.sin(cone) * math.cos(phi), math.sin(cone) * math.sin(phi),
                             math.cos(cone)]
        return x
    tangent, director = initial_reference_frame(worm(0.0))
    ref_twist = np.zeros((1, 1))
    update_reference_twist(tangent, director, ref_twist)
    steps = 4000
    for k in range(1, steps + 1):
        advance_reference_frame(worm(2 * math.pi * k / steps), tangent, director, ref_twist)
    assert abs(ref_twist[0, 0]) == pytest.approx(2 * math.pi * (1 - math.cos(cone)), rel=1e-3)


def test_twist_viscous_torque_is_dissipative():
    rng = np.random.default_rng(2)
    x = random_worms(rng, n_worms=3, n_vertices=10, bend=0.9)
    omega = rng.normal(size=(3, 9))
    torques = np.zeros_like(omega)
    power = twist_viscous_torques(x, omega, 0.9, 0.4, torques)
    assert power > 0
    assert np.sum(torques * omega) == pytest.approx(-power, rel=1e-12)
    # a straight worm spinning rigidly about its axis is not damped internally
    y = np.zeros((1, 6, 3))
    y[0, :, 2] = np.arange(6)
    torques = np.zeros((1, 5))
    assert twist_viscous_torques(y, np.full((1, 5), 3.0), 0.9, 0.4, torques) == pytest.approx(0)
    assert np.abs(torques).max() < 1e-14
    # the operator is symmetric: torques are linear in omega with a symmetric matrix
    n = omega.size
    mat = np.zeros((n, n))
    for k in range(n):
        e = np.zeros(n)
        e[k] = 1.0
        t = np.zeros_like(omega)
        twist_viscous_torques(x, e.reshape(omega.shape), 0.9, 0.4, t)
        mat[:, k] = t.ravel()
    np.testing.assert_allclose(mat, mat.T, atol=1e-14)
    assert np.linalg.eigvalsh(-mat).min() > -1e-12
