"""Friction of eq. 7a/7b: which vertices couple, and the operator's symmetry and conservation."""
from __future__ import annotations

import math

import numpy as np
import pytest

from tests.sim.test_elastic import random_worms
from wormenv.broadphase import link_pairs
from wormenv.params import WormParams
from wormenv.sim.friction import (add_friction_forces, friction_laplacian, friction_pairs,
                                  twist_friction_torques)

P = WormParams()
H = P.link_contact_radius
L0 = P.edge_length


def pile(seed, n_worms=6, n_vertices=12):
    rng = np.random.default_rng(seed)
    return random_worms(rng, n_worms=n_worms, n_vertices=n_vertices, l0=L0, bend=0.9,
                        spacing=1.0)


def expected_coupling(x, h, l0):
    """The authors' rule by brute force: vertex pairs (i, j), (i+1, j+1) of links in contact."""
    n_worms, n = x.shape[:2]
    mid = 0.5 * (x[:, 1:] + x[:, :-1])
    coupled = {}
    for wa in range(n_worms):
        for i in range(n - 1):
            for wb in range(wa, n_worms):
                for j in range(n - 1):
                    if (wb, j) <= (wa, i) or (wa == wb and j - i <= 1):
                        continue
                    if np.linalg.norm(mid[wa, i] - mid[wb, j]) < 2 * h:
                        for s in (0, 1):
                            a, b = wa * n + i + s, wb * n + j + s
                            r2 = np.sum((x[wa, i + s] - x[wb, j + s]) ** 2)
                            coupled[(a, b)] = l0 ** 2 / r2
    return coupled


@pytest.mark.parametrize("seed", range(3))
def test_coupled_pairs_follow_the_authors_rule(seed):
    x = pile(seed)
    pairs = link_pairs(x, 2 * H + 0.3, 0.0)        # a Verlet skin: some pairs not in contact
    a, b, c = friction_pairs(x, pairs, H, L0)
    got = {(int(i), int(j)): float(v) for i, j, v in zip(a, b, c)}
    assert len(got) == len(a), "a vertex pair is listed twice"
    assert np.all(a < b)
    want = expected_coupling(x, H, L0)
    assert len(want) > 10
    assert got.keys() == want.keys()
    for key, value in want.items():
        assert got[key] == pytest.approx(value, rel=1e-12)


@pytest.mark.parametrize("seed", range(3))
def test_friction_operator_is_symmetric_psd_and_conserves_momentum(seed):
    x = pile(seed)
    n_total = x.shape[0] * x.shape[1]
    a, b, c = friction_pairs(x, link_pairs(x, 2 * H, 0.0), H, L0)
    lap = friction_laplacian(a, b, c, n_total).toarray()
    np.testing.assert_allclose(lap, lap.T, atol=0)
    eig = np.linalg.eigvalsh(lap)
    assert eig.min() > -1e-10 * eig.max()
    assert eig.max() > 0
    np.testing.assert_allclose(lap.sum(axis=1), 0.0, atol=1e-10 * eig.max())

    # the explicit kernel applies the same operator and dissipates v^T L v
    rng = np.random.default_rng(seed)
    v = rng.normal(size=x.shape)
    forces = np.zeros_like(x)
    zeta_area = P.friction * P.area
    power = add_friction_forces(v, a, b, c, zeta_area, forces)
    flat_v = v.reshape(-1, 3)
    np.testing.assert_allclose(forces.reshape(-1, 3), -zeta_area * lap @ flat_v,
                               atol=1e-12 * np.abs(forces).max())
    np.testing.assert_allclose(forces.sum(axis=(0, 1)), 0.0, atol=1e-12 * np.abs(forces).max())
    assert power == pytest.approx(zeta_area * np.einsum("ac,ab,bc->", flat_v, lap, flat_v),
                                  rel=1e-10)
    assert power > 0

    # a uniform translation rubs nothing
    forces[:] = 0
    assert add_friction_forces(np.ones_like(x) * [3.0, -1.0, 2.0], a, b, c, zeta_area,
                               forces) == pytest.approx(0.0, abs=1e-18)
    assert np.abs(forces).max() < 1e-12


def test_coincident_vertices_give_bounded_coefficient():
    x = np.zeros((2, 2, 3))
    x[0, 1, 0] = L0
    x[1] = x[0]                                  # two links on top of each other
    a, b, c = friction_pairs(x, np.array([[0, 0, 1, 0]], dtype=np.int64), H, L0)
    assert len(c) == 2 and np.all(np.isfinite(c))
    assert c.max() == pytest.approx(L0 ** 2 / (0.05 * 2 * H) ** 2)


def test_twist_friction_torque():
    """Two crossing links sliding past one another: the sign and size of eq. 7b's torque."""
    x = np.zeros((2, 2, 3))
    x[0, :, 0] = [-L0 / 2, L0 / 2]               # link along x at the origin
    x[1, :, 1] = [-L0 / 2, L0 / 2]               # link along y ...
    x[1, :, 2] = 1.0                             # ... above it, midpoints 1 mm apart
    pairs = np.array([[0, 0, 1, 0]], dtype=np.int64)
    v = np.zeros_like(x)
    torques = np.zeros((2, 1))
    twist_friction_torques(x, v + [1.0, 2.0, -3.0], pairs, H, 2.0, torques)
    assert np.abs(torques).max() < 1e-15          # common translation: no torque
    v[1, :, 1] = 0.5                             # upper link slides along y
    twist_friction_torques(x, v, pairs, H, 2.0, torques)
    # r = m_0 - m_1 = (0, 0, -1), u = v_0 - v_1 = (0, -0.5, 0): r x u = (-0.5, 0, 0)
    assert torques[0, 0] == pytest.approx(2.0 * L0 * L0 * -0.5 / 1.0 ** 4)
    assert torques[1, 0] == pytest.approx(0.0, abs=1e-15)
    x[1, :, 2] = 2 * H + 0.01                    # out of contact
    torques[:] = 0
    twist_friction_torques(x, v, pairs, H, 2.0, torques)
    assert not torques.any()
    assert math.isfinite(torques.sum())


def test_periodic_friction_matches_open_space():
    x = pile(3)
    box = np.array([50.0, 0.0, 45.0])
    y = x.copy()
    y[1] += [100.0, 0.0, -45.0]
    y[4] += [-50.0, 0.0, 90.0]
    a, b, c = friction_pairs(x, link_pairs(x, 2 * H, 0.0), H, L0)
    wrapped = link_pairs(y, 2 * H, 0.0, 1, box)
    pa, pb, pc = friction_pairs(y, wrapped, H, L0, box)
    assert len(a) > 5
    assert dict(zip(zip(a, b), c)) == pytest.approx(dict(zip(zip(pa, pb), pc)), rel=1e-9)
    v = np.random.default_rng(0).normal(size=x.shape)
    t_open, t_periodic = np.zeros((6, 11)), np.zeros((6, 11))
    twist_friction_torques(x, v, link_pairs(x, 2 * H, 0.0), H, 1.0, t_open)
    twist_friction_torques(y, v, wrapped, H, 1.0, t_periodic, box)
    assert np.abs(t_open).max() > 0
    np.testing.assert_allclose(t_periodic, t_open, rtol=1e-9, atol=1e-12)


def _side_by_side(gap, n_vertices=12, z=5.0):
    """Two straight parallel worms along x at rest length, midpoints ``gap`` mm apart in y."""
    x = np.zeros((2, n_vertices, 3))
    x[:, :, 0] = np.arange(n_vertices) * L0
    x[1, :, 1] = gap
    x[:, :, 2] = z
    return x


@pytest.mark.parametrize("integrator", ["implicit-cg", "implicit-lagged"])
@pytest.mark.parametrize("model", ["paper", "segment"])
@pytest.mark.parametrize("friction_range", [1.0, 2.0])
def test_friction_grips_out_to_the_stated_range_and_not_beyond(friction_range, model,
                                                               integrator):
    """Through the simulator's step: worm 0 slides along its axis past worm 1 at rest. Friction
    conserves momentum and the worm's own forces sum to zero, so worm 1's x-momentum, compared
    with the same steps without friction, is the impulse friction passed to it. It must be there
    when the link midpoints are just inside 2 h_eff x friction_range (the pair list reaching that
    far, beyond the contact range at 2.0) and absent just outside."""
    from wormenv.params import preset
    from wormenv.sim import Fidelity, Simulator

    params = preset("paper-slow", drive__force=0.0, drive__force_noise=0.0)
    fid = Fidelity(noise=False, contact_model=model, integrator=integrator, dt_factor=0.5,
                   friction_range=friction_range)
    reach = 2.0 * H * friction_range

    def momentum(gap, fidelity):
        sim = Simulator(params, _side_by_side(gap), scene="free", fidelity=fidelity, seed=0)
        sim.current("v")[0, :, 0] = 10.0          # mm/s along the worm
        sim.step(3)
        v = sim.velocities
        assert np.all(np.isfinite(v))
        return float(sim.mass @ v[1, :, 0]), float(sim.mass @ v[0, :, 0])

    (in_1, in_0), (out_1, out_0) = (
        np.subtract(momentum(g, fid), momentum(g, fid.replace(friction=False)))
        for g in (0.98 * reach, 1.02 * reach))
    # inside: worm 1 is pulled along +x by what worm 0 loses (drag acts on both alike)
    assert in_1 > 0.05 * float(momentum(0.98 * reach, fid.replace(friction=False))[1]), \
        "friction did not grip inside its range"
    assert in_0 == pytest.approx(-in_1, rel=0.05)
    # outside: nothing passes between the worms (worm 0's own momentum may still move by ~1e-4
    # of that, through its self-friction: links i, i + 2 of one worm are 2 l0 = 0.98 mm apart)
    assert abs(out_1) <= 1e-9 * in_1, "friction acted beyond its range"
    assert abs(out_0) <= 1e-2 * in_1


def test_friction_range_is_checked():
    from wormenv.sim import Fidelity

    with pytest.raises(ValueError, match="friction_range"):
        Fidelity(friction_range=0.0)
    with pytest.raises(ValueError, match="friction_range"):
        Fidelity(friction_range=float("nan"))


def test_accurate_uses_the_documented_calibrated_friction_range():
    """The friction range of closest-point contact was calibrated on the 8-worm run
    (docs/speed_accuracy.md states the value it found); `accurate` must use that value, and
    beyond the authors' range (at 1 segment contact does not tangle)."""
    import re
    from pathlib import Path

    from wormenv.sim.fidelity import FIDELITY_PRESETS, SEGMENT_FRICTION_RANGE

    text = (Path(__file__).resolve().parents[2] / "docs" / "speed_accuracy.md").read_text()
    found = re.findall(r"calibrated `friction_range` = ([0-9.]+)", text)
    assert found, "docs/speed_accuracy.md no longer states the calibrated friction range"
    accurate = FIDELITY_PRESETS["accurate"]
    assert accurate.contact_model == "segment"
    assert {float(v) for v in found} == {accurate.friction_range} == {SEGMENT_FRICTION_RANGE}
    assert accurate.friction_range > 1.0
    assert FIDELITY_PRESETS["paper"].friction_range == FIDELITY_PRESETS["fast"].friction_range == 1.0
