"""Capstan check (Figs. S4B, S5): a worm wound n times around a held worm and pulled at its head.

Supplement sec. 2.2.2: eq. 7's friction "scales with the length of the contact region", and the
contact link grows with it. Eq. 7a is viscous (-zeta A c_ab (v_a - v_b)), independent of how hard
the worms press together, so the pull needed to slide the worm out at a given speed grows in
proportion to the wrapped length -- not as the Coulomb capstan's exp(mu theta) -- and is
proportional to the speed. These runs go through the simulator (`paper` fidelity, noise off)
with the apparatus of `benchmarks.capstan`; docs/reproduce/capstan.md has the full table.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from benchmarks.capstan import HeldPull, pull, wound_pair
from wormenv.params import preset
from wormenv.topology import linking_number

PARAMS = preset("paper-slow")
Q = PARAMS.drive.force
LENGTHS = 1          # measured over one rest length of sliding (the ripple's period)


@pytest.fixture(scope="module")
def runs():
    """Constant-force pulls shared by the tests (about 8000 steps in all)."""
    out = {(n, 1.0): pull(n, Q, lengths=LENGTHS) for n in (0.0, 1.0, 2.0, 3.0)}
    for m in (0.5, 2.0):
        out[(3.0, m)] = pull(3.0, m * Q, lengths=LENGTHS)
    out["no friction"] = pull(2.0, Q, lengths=LENGTHS, friction=False)
    out["back"] = pull(2.0, 2.0 * Q, lengths=LENGTHS, back=Q)
    assert all(r["complete"] for r in out.values())
    return out


def friction_resistance(r):
    """P_f / v^2 (g/s): the eq. 7a part of F / v."""
    return r["friction_power"] / r["speed"] ** 2


def test_wound_pair_geometry():
    worm = PARAMS.worm
    for n in (0.0, 0.5, 1.0, 3.0):
        x, t, info = wound_pair(n, worm)
        edges = np.linalg.norm(np.diff(x[1], axis=0), axis=1)
        assert np.all(edges <= worm.edge_length + 1e-12)       # chords of arc l0
        assert np.all(edges > 0.97 * worm.edge_length)
        assert abs(np.linalg.norm(t) - 1.0) < 1e-12
    with pytest.raises(ValueError, match="n_turns"):
        wound_pair(4.5, worm)
    with pytest.raises(ValueError, match="tail lead"):
        wound_pair(3.5, worm, head_lead=10.0)


def test_held_worm_stays_put():
    rig = HeldPull(2.0, Q)
    x0 = rig.sim.positions
    rig.step(200)
    x = rig.sim.positions
    assert np.array_equal(x[0], x0[0])
    assert not rig.sim.velocities[0].any()
    assert (x[1, -1] - x0[1, -1]) @ rig.pull_dir > 0.2        # while the wound one slides


def test_zero_wraps_is_skin_drag_only(runs):
    r0, r1 = runs[(0.0, 1.0)], runs[(1.0, 1.0)]
    assert r0["clk_start"] > 0.3            # it starts touching, crossing the held worm
    assert friction_resistance(r0) < 0.02 * friction_resistance(r1)
    worm = PARAMS.worm
    drag = worm.skin_drag * worm.area * worm.edge_length * worm.n_vertices   # every vertex l0
    assert r0["resistance"] == pytest.approx(drag, rel=0.02)
    assert r0["resistance"] < 0.15 * r1["resistance"]


def test_friction_grows_in_proportion_to_wraps_not_exponentially(runs):
    xi = [friction_resistance(runs[(n, 1.0)]) for n in (1.0, 2.0, 3.0)]
    assert xi[0] < xi[1] < xi[2]
    first, second = xi[1] - xi[0], xi[2] - xi[1]
    # linear in the wrapped angle: equal steps per turn ...
    assert abs(second - first) < 0.15 * first
    # ... where a capstan law through n = 1, 2 would give xi_3 / xi_1 = (xi_2 / xi_1)^2
    assert xi[2] / xi[0] < 0.85 * (xi[1] / xi[0]) ** 2
    pairs = [runs[(n, 1.0)]["pairs"] for n in (1.0, 2.0, 3.0)]
    assert pairs[0] < pairs[1] < pairs[2]


def test_friction_is_eq7a_sliding_friction(runs):
    """P_f / v = zeta A v sum c_ab: every contact pair slides at the pull speed."""
    for n in (1.0, 2.0, 3.0):
        r = runs[(n, 1.0)]
        assert r["friction_force"] == pytest.approx(r["friction_sliding"], rel=0.12)


def test_pull_out_force_is_viscous(runs):
    """F / v does not depend on F: no tension-dependent (Coulomb, capstan) friction."""
    xi = [runs[(3.0, m)]["resistance"] for m in (0.5, 1.0, 2.0)]
    assert max(xi) / min(xi) < 1.08
    speeds = [runs[(3.0, m)]["speed"] for m in (0.5, 1.0, 2.0)]
    assert speeds[0] < speeds[1] < speeds[2]


def test_a_back_tension_adds_to_the_pull_it_is_not_multiplied(runs):
    """The capstan's own test: a load T_b on the slack (tail) end. Coulomb friction would need
    F = T_b exp(mu theta) to slide the worm, eq. 7 needs F = T_b + (F / v) v. Pulling with
    2 q against T_b = q over 2 turns -- below the T_b exp(mu_eff theta) = 3.9 q of the capstan
    fit to F_out(theta), where a capstan would not let it go -- it slides at 0.69 of the speed
    it has with q and no load: the load presses the coil onto the held worm (23 % more contact
    pairs) and friction grows with it, but nothing like exponentially."""
    loaded, free = runs["back"], runs[(2.0, 1.0)]
    assert 0.5 * free["speed"] < loaded["speed"] < free["speed"]
    assert loaded["pairs"] > 1.1 * free["pairs"]


def test_friction_off_removes_the_eq7a_part(runs):
    on, off = runs[(2.0, 1.0)], runs["no friction"]
    assert off["resistance"] < 0.6 * on["resistance"]
    assert on["resistance"] - off["resistance"] == pytest.approx(friction_resistance(on),
                                                                 rel=0.1)


def test_friction_off_leaves_drag_and_the_viscous_bending_term(runs):
    """Without eq. 7a the coil resists through skin drag gamma_d A L and the viscous term
    eta A v'': material running at v along a curve of curvature kappa dissipates
    eta A v^2 kappa^2 per length, so F / v = gamma_d A L + eta A kappa^2 s_coil."""
    worm = PARAMS.worm
    _, _, info = wound_pair(2.0, worm)
    R, c = info["radius"], info["pitch"] / (2 * math.pi)
    kappa = R / (R * R + c * c)                          # curvature of the helix
    s_coil = 2.0 * math.hypot(2 * math.pi * R, info["pitch"])
    drag = worm.skin_drag * worm.area * worm.edge_length * worm.n_vertices
    expected = drag + worm.viscosity * worm.area * kappa ** 2 * s_coil
    assert runs["no friction"]["resistance"] == pytest.approx(expected, rel=0.06)


def test_contact_link_rises_with_wraps():
    """Each added turn around the long held worm adds one to the linking number (Fig. S4B)."""
    worm = PARAMS.worm
    lk = []
    for n in (0.5, 1.0, 2.0, 3.0):
        x, _, _ = wound_pair(n, worm)
        lk.append(abs(linking_number(x[0], x[1])))
    assert all(a < b for a, b in zip(lk, lk[1:]))
    assert lk[3] - lk[1] == pytest.approx(2.0, abs=0.1)
    assert lk[2] - lk[1] == pytest.approx(1.0, abs=0.05)


def test_contact_link_during_the_pull(runs):
    clk = [runs[(n, 1.0)]["clk"] for n in (1.0, 2.0, 3.0)]
    assert clk[0] < clk[1] < clk[2]
    assert clk[2] - clk[0] == pytest.approx(2.0, abs=0.15)
    assert math.isfinite(runs[(0.0, 1.0)]["clk"])
