"""The composed simulator: determinism, checkpoints, physics of the whole, input validation."""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from wormenv.errors import SimulationUnstable
from wormenv.params import preset
from tests.sim.shapes import crossing_pair
from wormenv.sim import Fidelity, Scene, Simulator

QUIET = Fidelity(noise=False, name="quiet")


def straight(n_worms=2, spacing=4.0, z=1.0):
    worm = preset("paper-slow").worm
    s = np.linspace(-0.5 * worm.length, 0.5 * worm.length, worm.n_vertices)
    x = np.zeros((n_worms, worm.n_vertices, 3))
    for w in range(n_worms):
        x[w, :, 0] = s if w % 2 == 0 else -s
        x[w, :, 1] = spacing * (w - 0.5 * (n_worms - 1))
        x[w, :, 2] = z
    return x


def arc(angle=np.pi, z=1.0, worm=None):
    """One worm bent into a circular arc of total turning ``angle``, at rest length."""
    worm = preset("paper-slow").worm if worm is None else worm
    radius = worm.length / angle
    phi = np.linspace(-angle / 2, angle / 2, worm.n_vertices)
    chord = 2 * radius * np.sin(angle / (2 * worm.n_edges))    # keeps every edge at l0
    radius *= worm.edge_length / chord
    x = np.zeros((1, worm.n_vertices, 3))
    x[0, :, 0] = radius * np.sin(phi)
    x[0, :, 1] = radius * np.cos(phi)
    x[0, :, 2] = z
    return x


def passive(**changes):
    """paper-slow with the head force off: the only forces are elastic, contact and walls."""
    return preset("paper-slow", drive__force=0.0, drive__force_noise=0.0, **changes)


# --- determinism and checkpoints ------------------------------------------------------------
def test_same_seed_same_trajectory_other_seed_another():
    runs = []
    for seed in (3, 3, 4):
        sim = Simulator.from_preset("paper-slow", ic="8_worms", seed=seed)
        sim.step(60)
        runs.append(sim.positions)
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])


def test_checkpoint_round_trip_continues_bit_identically(tmp_path):
    ref = Simulator.from_preset("paper-slow", ic="8_worms", seed=11)
    ref.set_head_command(2, 3.0, 20.0)
    sim = Simulator.from_preset("paper-slow", ic="8_worms", seed=11)
    sim.set_head_command(2, 3.0, 20.0)
    # cross a block of pre-drawn noise and a pair-list rebuild after the restore
    first, second = ref.batch.block - 5, 40
    ref.step(first + second)
    sim.step(first)
    path = sim.save(tmp_path / "state.npz")
    restored = Simulator.load(path)
    assert restored.time == sim.time
    restored.step(second)
    np.testing.assert_array_equal(restored.positions, ref.positions)
    np.testing.assert_array_equal(restored.velocities, ref.velocities)
    for key, value in ref.head_state.items():
        np.testing.assert_array_equal(restored.head_state[key], value)
    assert restored.energy() == ref.energy()
    # the split of step() calls does not matter either
    sim.step(1)
    sim.step(second - 1)
    np.testing.assert_array_equal(sim.positions, ref.positions)


# --- physics of the composed model ------------------------------------------------------------
def test_straight_worm_pulled_along_its_axis_stays_straight():
    x0 = straight(1, z=2.0)
    sim = Simulator(passive(), x0, scene="free", fidelity=QUIET, seed=0)
    # turn off the flips' influence: command a straight pull along the head's axis
    sim.set_head_command(0, 0.0, 28.0)
    sim.step(400)
    x = sim.positions
    assert x[0, -1, 0] > x0[0, -1, 0] + 1.0                  # it moved along +x
    np.testing.assert_allclose(x[0, :, 1:], x0[0, :, 1:], atol=1e-9)
    assert sim.energy()["bending"] < 1e-20


@pytest.mark.parametrize("form", ["curvature", "turning-angle"])
def test_bent_worm_relaxes(form):
    """A 10 mm worm bent into a half circle straightens, monotonically, with either bending
    energy (the compiled loop and `energy()` use the same one).

    Its lowest bending mode has omega = (4.73 / L)^2 sqrt(E_b I / rho A) = 18 / s, but the
    viscous term damps that wavelength at about eta (4.73 / L)^2 / rho = 80 / s: an overdamped
    creep with an amplitude rate omega^2 / (80 + 11) ~ 3 / s.
    """
    from wormenv.sim.elastic import bending_forces, turning_angle_bending_forces

    params = passive(worm__length=10.0, worm__n_edges=10)
    x0 = arc(np.pi, worm=params.worm)
    sim = Simulator(params, x0, scene="free", fidelity=QUIET.replace(bending=form), seed=0)
    EbI = params.worm.bending_stiffness
    kernel = (turning_angle_bending_forces(x0, EbI, np.zeros_like(x0)) if form == "turning-angle"
              else bending_forces(x0, params.worm.edge_length, EbI, np.zeros_like(x0)))
    assert sim.energy()["bending"] == pytest.approx(kernel, rel=1e-12)
    # the compiled step uses the chosen form too: the two forms differ by ~1 % at this bend
    other = "curvature" if form == "turning-angle" else "turning-angle"
    a = Simulator(params, x0, scene="free", fidelity=QUIET.replace(bending=form), seed=0)
    b = Simulator(params, x0, scene="free", fidelity=QUIET.replace(bending=other), seed=0)
    a.step(5)
    b.step(5)
    dv = np.abs(a.velocities - b.velocities).max()
    assert 1e-3 * np.abs(a.velocities).max() < dv < 0.2 * np.abs(a.velocities).max()
    bending = [sim.energy()["bending"]]
    for _ in range(8):
        sim.step(500)                                        # 0.19 s
        bending.append(sim.energy()["bending"])
    assert np.all(np.diff(bending) < 0)
    assert bending[-1] < 0.02 * bending[0]
    rate = -np.log(bending[-1] / bending[4]) / (4 * 500 * sim.dt)
    assert 2.0 < rate < 12.0                                 # 2 x the amplitude rate
    x = sim.positions[0]
    assert np.linalg.norm(x[-1] - x[0]) > 0.99 * params.worm.length   # straight again


def test_total_energy_never_rises_without_noise_and_drive():
    """Elastic + walls + kinetic energy, every step, at a tenth of the paper's dt."""
    x0 = arc(1.5 * np.pi, z=0.48)                           # slightly into the floor
    x0[0, :, 0] += 13.0 - x0[0, :, 0].max() + 0.04          # and past the wall at r = 13
    sim = Simulator(passive(), x0, scene=Scene("dish", dish_radius=13.0),
                    fidelity=QUIET.replace(dt_factor=0.1), seed=0)
    energies = [sim.energy()["total"]]
    terms = sim.energy()
    assert terms["floor"] > 0 and terms["wall"] > 0
    for _ in range(1500):
        sim.step()
        energies.append(sim.energy()["total"])
    energies = np.array(energies)
    rises = np.diff(energies)
    assert rises.max() <= 1e-12 * energies[0], rises.max()
    assert energies[-1] < 0.7 * energies[0]


def test_turning_rate_of_a_free_head_is_alpha():
    """A lone worm in free space, no noise: its drive direction turns at +-alpha."""
    params = preset("paper-slow", drive__gamma=1e4)
    sim = Simulator(params, straight(1), scene="free", fidelity=QUIET, seed=5)
    th0 = sim.head_state["theta"].copy()
    sim.step(200)
    turned = sim.head_state["theta"] - th0
    np.testing.assert_allclose(np.abs(turned), params.drive.alpha * 200 * sim.dt, rtol=1e-9)
    d = sim.head_direction
    np.testing.assert_allclose(d[:, 0], np.cos(sim.head_state["theta"]))
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)


def test_head_command_steers_and_releases():
    sim = Simulator.from_preset("paper-slow", ic="8_worms", seed=2)
    sim.set_head_command(0, 0.0, 0.0)
    state = sim.head_state
    assert state["controlled"][0] and not state["controlled"][1]
    assert state["force"][0] == 0.0
    th = state["theta"][0]
    sim.step(20)
    # only rotational noise turns it: sqrt(2 D_R t) ~ 0.3 rad, far from alpha t = 0.06 rad each way
    sim.release_head_command(0)
    assert not sim.head_state["controlled"][0]
    assert sim.head_state["force"][0] == preset("paper-slow").drive.force
    with pytest.raises(ValueError, match="worm"):
        sim.set_head_command(8, 0.0, 1.0)
    with pytest.raises(ValueError, match="force"):
        sim.set_head_command(0, 0.0, -1.0)
    with pytest.raises(ValueError, match="turn_rate"):
        sim.set_head_command(0, float("nan"), 1.0)
    assert np.isfinite(th)


def test_vertical_head_command_pushes_the_centre_of_mass_at_the_drag_limited_rate(tmp_path):
    """F_z on the head of a free worm: dP/dt = F - (gamma_d / rho) P (drag is the only force
    on the total momentum), so P_z(t) = F rho / gamma_d (1 - exp(-gamma_d t / rho))."""
    params = passive()
    sim = Simulator(params, straight(1, z=2.0), scene="free", fidelity=QUIET, seed=0)
    sim.set_head_command(0, 0.0, 0.0, vertical=5.0)
    sim.step(200)
    worm = params.worm
    rate = worm.skin_drag / worm.density
    momentum = sim.mass[:, None] * sim.velocities[0]
    expected = 5.0 / rate * -np.expm1(-rate * sim.time)
    # the first step's trapezoid still holds the old acceleration (no force): half an impulse
    # F dt / 2 is missing, decayed since
    expected -= 0.5 * 5.0 * sim.dt * np.exp(-rate * sim.time)
    np.testing.assert_allclose(momentum[:, 2].sum(), expected, rtol=2e-4)
    np.testing.assert_allclose(momentum[:, :2].sum(axis=0), 0.0, atol=1e-12 * expected)
    assert sim.positions[0, -1, 2] > 2.0 + 1e-3                  # the head rose
    # a checkpoint keeps the command; a release drops it; bad values name the argument
    restored = Simulator.load(sim.save(tmp_path / "vertical.npz"))
    sim.step(10)
    restored.step(10)
    np.testing.assert_array_equal(restored.positions, sim.positions)
    sim.release_head_command(0)
    sim.set_head_command(0, 0.0, 0.0)                           # vertical defaults to 0
    assert sim.state.command_vertical[0, 0] == 0.0
    with pytest.raises(ValueError, match="vertical"):
        sim.set_head_command(0, 0.0, 1.0, vertical=float("nan"))
    with pytest.raises(ValueError, match="vertical"):
        sim.set_head_command(0, 0.0, 1.0, vertical=1e9)


def test_run_returns_a_trajectory():
    sim = Simulator.from_preset("paper-slow", ic="8_worms", seed=0)
    traj = sim.run(50 * sim.dt, record_every=10 * sim.dt)
    assert traj.positions.shape == (6, 8, 42, 3)
    np.testing.assert_allclose(traj.times, np.arange(6) * 10 * sim.dt)
    np.testing.assert_array_equal(traj.positions[-1], sim.positions)
    assert traj.head_state["theta"].shape == (6, 8)
    assert traj.dish_radius == pytest.approx(35.0)
    assert np.all(np.isfinite(traj.positions))


# --- bad input ------------------------------------------------------------------------------
def test_bad_input_raises_value_errors_naming_the_parameter():
    x = straight(2)
    params = preset("paper-slow")
    bad = x.copy()
    bad[0, 3, 1] = np.nan
    with pytest.raises(ValueError, match="ic"):
        Simulator(params, bad, scene="free")
    with pytest.raises(ValueError, match="ic"):
        Simulator(params, x[:, :, :2], scene="free")
    with pytest.raises(ValueError, match="ic"):
        Simulator(params, x[0], scene="free")
    with pytest.raises(ValueError, match="dt"):     # 240 bounds (up to 64 go in pieces)
        Simulator(params.replace(dt=0.1), x, scene="free")
    with pytest.raises(ValueError, match="dt"):
        Simulator(params.replace(dt=-1e-4), x, scene="free")
    with pytest.raises(ValueError, match="seed"):
        Simulator(params, x, scene="free", seed="zero")
    with pytest.raises(ValueError, match="fidelity"):
        Simulator(params, x, scene="free", fidelity="ultra")
    with pytest.raises(ValueError, match="params"):
        Simulator({"dt": 1e-4}, x, scene="free")
    with pytest.raises(ValueError, match="radius"):
        preset("paper-slow", worm__radius=0.0)
    with pytest.raises(ValueError, match="youngs_modulus"):
        preset("paper-slow", worm__youngs_modulus=-1.0)
    with pytest.raises(ValueError, match="dt_factor"):
        Fidelity(dt_factor=0.0)
    with pytest.raises(ValueError, match="contact_model"):
        Fidelity(contact_model="soft")
    with pytest.raises(ValueError, match="bending"):
        Fidelity(bending="tan")
    with pytest.raises(ValueError, match="end_force"):
        Fidelity(end_force="half")
    with pytest.raises(ValueError, match="n"):
        Simulator(params, x, scene="free").step(-1)


def test_overlapping_initial_worms_are_rejected():
    x = straight(2, spacing=0.3)
    with pytest.raises(ValueError, match="overlap"):
        Simulator(preset("paper-slow"), x, scene="free")


def test_blow_up_raises_and_keeps_the_last_good_state():
    sim = Simulator(passive(), straight(2), scene="free", fidelity=QUIET, seed=0)
    sim.step(3)
    good_x, good_v, t = sim.positions, sim.velocities, sim.time
    sim.current("v")[0, 5, 2] = 1e6                       # a kick no physical step survives
    kicked_v = sim.velocities
    with pytest.raises(SimulationUnstable):
        sim.step()
    np.testing.assert_array_equal(sim.positions, good_x)
    np.testing.assert_array_equal(sim.velocities, kicked_v)
    assert sim.time == t
    assert np.all(np.isfinite(sim.positions)) and np.all(np.isfinite(good_v))


# --- topology: contact models ---------------------------------------------------------------
def linking_history(model, steps=300, speed=150.0):
    from wormenv.topology import linking_number

    fid = Fidelity(noise=False, friction=False, contact_model=model, dt_factor=0.5)
    sim = Simulator(passive(), crossing_pair(), scene="free", fidelity=fid, seed=0)
    sim.current("v")[0, :, 2] = speed                  # a head-on squeeze at 2 x 150 mm/s
    sim.current("v")[1, :, 2] = -speed
    lk = [linking_number(sim.current("x")[0], sim.current("x")[1])]
    for _ in range(steps):
        sim.step()
        lk.append(linking_number(sim.current("x")[0], sim.current("x")[1]))
    return np.array(lk), sim


def test_segment_contact_never_lets_worms_pass_through():
    lk, sim = linking_history("segment")
    assert np.abs(np.diff(lk)).max() < 0.1          # Lk never jumps by ~1
    assert np.all(lk < 0)                           # worm 1 stays on its side
    x = sim.positions
    mid = x.shape[1] // 2
    assert x[1, mid, 2] > x[0, mid, 2] + 1.0        # still above at the crossing
    assert sim.energy()["link_contact"] >= 0


def test_paper_contact_lets_crossing_worms_pass_through():
    """The authors' weight |e_i . e_j| vanishes for links at right angles (reference README):
    the same squeeze ends with the worms through each other, Lk jumping by about 1."""
    lk, _ = linking_history("paper")
    assert np.abs(np.diff(lk)).max() > 0.8


@pytest.mark.parametrize("friction", [False, True])
def test_energy_never_rises_through_a_segment_contact(friction):
    """Elastic + contact + kinetic energy of two squeezed worms (segment contact, an exact
    gradient; friction dissipates), step by step at a quarter of the paper's dt."""
    fid = Fidelity(noise=False, friction=friction, contact_model="segment", dt_factor=0.25)
    x = crossing_pair(gap=1.3)
    sim = Simulator(passive(), x, scene="free", fidelity=fid, seed=0)
    sim.current("v")[0, 15:27, 2] = 100.0
    sim.current("v")[1, 15:27, 2] = -100.0
    energies, contact = [sim.energy()["total"]], 0.0
    for _ in range(600):
        sim.step()
        e = sim.energy()
        energies.append(e["total"])
        contact = max(contact, e["link_contact"])
    assert contact > 0.05 * energies[0]             # the contact did take up energy
    rises = np.diff(energies)
    assert rises.max() <= 1e-11 * energies[0], rises.max()
    assert ("friction" in sim.active_terms) == friction


# --- dynamic twist ----------------------------------------------------------------------------
TWIST = Fidelity(noise=False, twist=True, name="twist")


def test_twisted_bent_worm_loses_energy_monotonically():
    """Bending + twist + kinetic (translational and twist) energy never rises, noise and drive
    off, while a bent worm with a uniform twist of one turn relaxes."""
    sim = Simulator(passive(), arc(np.pi), scene="free", fidelity=TWIST.replace(dt_factor=0.1),
                    seed=0)
    ne = sim.n_vertices - 1
    sim.current("twist_angle")[:] = np.linspace(0.0, 2 * np.pi, ne)   # theta ramp: one turn
    sim.restart()                                                   # start at rest from there
    start = sim.energy()
    assert start["twist"] > 0.5 * start["total"]
    energies = [start["total"]]
    for _ in range(1500):
        sim.step()
        energies.append(sim.energy()["total"])
    rises = np.diff(energies)
    assert rises.max() <= 1e-11 * energies[0], rises.max()
    end = sim.energy()
    assert end["twist"] < 0.5 * start["twist"]
    assert "twist" in sim.active_terms


def test_untwisted_straight_worm_stays_untwisted():
    sim = Simulator(passive(), straight(1, z=2.0), scene="free", fidelity=TWIST, seed=0)
    sim.set_head_command(0, 0.0, 28.0)
    sim.step(300)
    assert np.abs(sim.current("twist_angle")).max() < 1e-12
    assert np.abs(sim.current("reference_twist")).max() < 1e-12      # reference twist
    assert sim.energy()["twist"] < 1e-20


def test_checkpoint_with_twist_continues_bit_identically(tmp_path):
    fid = Fidelity(twist=True)
    ref = Simulator.from_preset("paper-slow", ic="8_worms", seed=5, fidelity=fid)
    sim = Simulator.from_preset("paper-slow", ic="8_worms", seed=5, fidelity=fid)
    ref.step(120)
    sim.step(70)
    restored = Simulator.load(sim.save(tmp_path / "twist.npz"))
    restored.step(50)
    np.testing.assert_array_equal(restored.positions, ref.positions)
    for field in restored.state._fields:        # the whole record, twist included
        np.testing.assert_array_equal(getattr(restored.state, field), getattr(ref.state, field))


def test_segment_contact_at_the_papers_dt_is_taken_in_two_pieces():
    """Closest-point contact is stiffer per vertex than the authors' split: at dt = 0.373 ms every
    8-worm run blew up within 3500 steps. That dt is above its bound, so every step is taken as
    two pieces of dt / 2 (`wormenv.sim.adaptive`), and the simulator says so; `accurate`'s dt / 2
    is below the bound and is taken whole."""
    with pytest.warns(RuntimeWarning, match="above the stability bound"):
        sim = Simulator.from_preset("paper-slow", ic="8_worms",
                                    fidelity=Fidelity(contact_model="segment"))
    assert sim.pieces == 2 and sim.dt == preset("paper-slow").dt
    sim.step(3)
    assert sim.substepped == 3
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        fine = Simulator.from_preset("paper-slow", ic="8_worms", fidelity="accurate")
    assert fine.pieces == 1


def test_initial_condition_from_a_generator_uses_the_seed():
    from wormenv.sim.initial import random_worms

    def gen(worm, rng):
        return random_worms(6, 30.0, worm, rng)

    a = Simulator.from_preset("paper-slow", ic=gen, seed=3)
    b = Simulator.from_preset("paper-slow", ic=gen, seed=3)
    c = Simulator.from_preset("paper-slow", ic=gen, seed=4)
    np.testing.assert_array_equal(a.positions, b.positions)
    assert not np.array_equal(a.positions, c.positions)
    assert a.n_worms == 6 and a.scene.dish_radius == 30.0


def test_a_failed_step_is_carried_through_in_substeps():
    """A worm gliding at 500 mm/s moves 0.19 mm = 0.37 h per step, past the guard: without the
    retry that is SimulationUnstable, with it each step is taken as 8 substeps, and the glide
    is the same as at dt / 8 (drag only: uniform motion)."""
    x0 = straight(1, z=2.0)
    slow = Simulator(passive(), x0, scene="free", fidelity=QUIET.replace(substeps=1), seed=0)
    slow.current("v")[:, :, 1] = 500.0
    with pytest.raises(SimulationUnstable):
        slow.step()
    sim = Simulator(passive(), x0, scene="free", fidelity=QUIET, seed=0)
    sim.current("v")[:, :, 1] = 500.0
    sim.step(4)
    assert sim.substepped == 4
    fine = Simulator(passive(), x0, scene="free", fidelity=QUIET.replace(dt_factor=1 / 8), seed=0)
    fine.current("v")[:, :, 1] = 500.0
    fine.step(32)
    np.testing.assert_allclose(sim.positions, fine.positions, rtol=0, atol=1e-9)
    assert fine.substepped == 0


@pytest.mark.parametrize("distribution", ["gaussian", "uniform"])
def test_force_noise_balances_drag_as_fluctuation_dissipation_predicts(distribution):
    """The centre of mass of a free worm obeys M dV = -Gamma V dt + sqrt(2 D_b L) dW (the
    viscous term and the elastic forces are internal), so Var(V) = D_b L / (Gamma M) per
    component with M = rho A L, Gamma = gamma_d A L: the noise amplitude and the scheme.

    Twist likewise (eq. 6b): the elastic and viscous twist torques are internal, so the mean
    twist rate W of a worm's n_e edges obeys n_e I dW = -n_e G W dt + sqrt(n_e 2 D_tw l0) dW_t
    with I = rho J l0, G = gamma_d J l0: Var(W) = D_tw l0 / (n_e G I) (twist noise is Gaussian
    whatever ``noise_distribution``: checked once)."""
    params = passive()
    worm = params.worm
    x0 = straight(8, spacing=10.0, z=5.0)
    twist = distribution == "gaussian"
    fid = Fidelity(contact_model="none", friction=False, noise_distribution=distribution,
                   twist=twist)
    sim = Simulator(params, x0, scene="free", fidelity=fid, seed=7)
    sim.step(1000)                                        # 4 relaxation times rho / gamma_d
    samples, rates = [], []
    for _ in range(300):
        sim.step(60)                                      # a quarter relaxation time apart
        samples.append(sim.velocities.mean(axis=1))       # (8, 3) centre-of-mass velocities
        rates.append(sim.current("twist_rate").mean(axis=1))       # (8,) mean twist rates
    samples = np.array(samples)
    if twist:
        n_e, l0, J = sim.n_vertices - 1, worm.edge_length, worm.polar_moment
        expected_rate = worm.twist_noise * l0 / (n_e * worm.skin_drag * J * l0
                                                 * worm.density * J * l0)
        # 300 samples x 8 worms, correlated over ~4 samples: ~8 % of error (seeds 7-10:
        # 0.87-0.97 of it)
        assert np.var(rates) == pytest.approx(expected_rate, rel=0.2), (np.var(rates),
                                                                        expected_rate)
    length = worm.edge_length * sim.n_vertices
    expected = worm.force_noise * length / (worm.skin_drag * worm.area * length
                                           * worm.density * worm.area * length)
    measured = samples.var(axis=0).mean()
    # 300 samples x 24 components, correlated over ~4 samples: a few percent of error
    assert measured == pytest.approx(expected, rel=0.12), (measured, expected)


def test_fidelity_can_coarsen_the_mesh():
    """20 links of 2 mm: the contact stiffness grows as l0^2, the mass as l0, so the bound
    tightens (0.34 ms) and the paper's dt is taken in two pieces; 0.8 of it runs whole."""
    with pytest.warns(RuntimeWarning, match="above the stability bound"):
        coarse = Simulator.from_preset("paper-slow", ic="8_worms", fidelity=Fidelity(n_edges=20))
    assert coarse.pieces == 2
    sim = Simulator.from_preset("paper-slow", ic="8_worms", seed=0,
                                fidelity=Fidelity(n_edges=20, dt_factor=0.8))
    assert sim.positions.shape == (8, 21, 3)
    assert sim.params.worm.n_edges == 20
    assert sim.rest_length == pytest.approx(2.0)
    sim.step(200)
    edges = np.linalg.norm(np.diff(sim.positions, axis=1), axis=-1)
    assert abs(edges.mean() / sim.rest_length - 1) < 0.03


@pytest.mark.parametrize("n_edges", [82, 123])
def test_a_finer_mesh_skips_self_contact_within_the_contact_range_only(n_edges):
    """Links of one worm closer than 2 h_eff in arc length are not in contact (sec. 2.2.1). At
    82 edges the midpoints of links i and i + 2 are 0.98 mm apart, inside the 1.25 mm range:
    skipping only |i - j| <= 1 gave the straight 8-worm start 2.7e5 nJ of self-contact. The
    exclusion grows with the mesh, and a hairpin's legs still repel."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)     # dt above the bound: in pieces
        sim = Simulator.from_preset("paper-slow", ic="8_worms", seed=0,
                                    fidelity=Fidelity(n_edges=n_edges))
    C, l0 = sim.consts, sim.rest_length
    reach = 2.0 * C.h_link
    assert C.link_exclude * l0 < reach <= (C.link_exclude + 1) * l0
    assert C.vertex_exclude * l0 < 2.0 * C.h_vertex <= (C.vertex_exclude + 1) * l0
    assert sim.energy()["link_contact"] == 0.0
    # a hairpin of this mesh, legs 2.2 h apart (overlap p = 0.12): far links of one worm touch
    n, r = n_edges + 1, C.radius
    leg = (n - 3) // 2
    pts = [(-(leg - k) * l0, -1.1 * r) for k in range(leg)]
    pts += [(0.0, -1.1 * r), (1.1 * r, 0.0), (0.0, 1.1 * r)]
    pts += [(-(k + 1) * l0, 1.1 * r) for k in range(n - len(pts))]
    x = np.zeros((1, n, 3))
    x[0, :, :2] = pts
    x[0, :, 2] = 1.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        hairpin = Simulator(sim.params, x, scene="free", fidelity=Fidelity(n_edges=n_edges))
    assert hairpin.energy()["link_contact"] > 0.0
    f = hairpin.forces()
    assert f[0, leg // 2, 1] < 0.0 < f[0, n - 1 - leg // 2, 1]      # the legs pushed apart


def test_ou_head_force_option_in_the_simulator():
    """drive__ou_rate > 0 promotes q to the OU process of eq. 21 (head_state reports Q)."""
    sim = Simulator.from_preset("paper-slow", ic="8_worms", seed=4, drive__ou_rate=50.0,
                                drive__ou_relative_noise=0.3)
    q = sim.params.drive.force
    forces = []
    for _ in range(40):
        sim.step(25)
        forces.append(sim.head_state["force"])
    forces = np.array(forces)
    assert np.std(forces) > 0.05 * q                         # it fluctuates ...
    assert abs(forces.mean() - q) < 0.1 * q                  # ... about q
    plain = Simulator.from_preset("paper-slow", ic="8_worms", seed=4)
    plain.step(25)
    assert np.all(plain.head_state["force"] == q)
