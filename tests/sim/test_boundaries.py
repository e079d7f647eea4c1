"""Scenes and walls: soft walls are exact gradients, the dish keeps worms in, free pays nothing."""
from __future__ import annotations

import numpy as np
import pytest

from wormenv.params import preset
from wormenv.sim import Scene, Simulator
from wormenv.sim import boundaries as bd


def finite_difference(energy_fn, x, eps=1e-6):
    grad = np.zeros_like(x)
    for idx in np.ndindex(x.shape):
        xp, xm = x.copy(), x.copy()
        xp[idx] += eps
        xm[idx] -= eps
        grad[idx] = (energy_fn(xp) - energy_fn(xm)) / (2 * eps)
    return grad


@pytest.mark.parametrize("kernel,arg", [(bd.floor_forces, 0.5), (bd.wall_forces, 3.0)])
def test_soft_walls_are_exact_gradients(kernel, arg):
    rng = np.random.default_rng(0)
    x = rng.uniform(-3.5, 3.5, size=(2, 6, 3))
    x[..., 2] = rng.uniform(0.0, 1.0, size=(2, 6))
    k = 800.0
    forces = np.zeros_like(x)
    energy = kernel(x, arg, k, forces)
    assert energy > 0

    def e(y):
        return kernel(y, arg, k, np.zeros_like(y))

    np.testing.assert_allclose(forces, -finite_difference(e, x), rtol=1e-6, atol=1e-5)


def test_projection_is_the_authors_rule():
    x = np.array([[[4.0, 0.0, 0.2], [0.0, 1.0, 0.7], [0.0, -5.0, 1.0]]])
    bd.project_floor(x, 0.5, 0.1)
    bd.project_wall(x, 3.0)
    np.testing.assert_allclose(x[0, 0], [3.0, 0.0, 0.2 + 0.1 * 0.3])
    np.testing.assert_allclose(x[0, 1], [0.0, 1.0, 0.7])
    np.testing.assert_allclose(x[0, 2], [0.0, -3.0, 1.0])


def test_scene_validation():
    with pytest.raises(ValueError, match="kind"):
        Scene(kind="box")
    with pytest.raises(ValueError, match="box"):
        Scene(kind="periodic")
    with pytest.raises(ValueError, match="dish_radius"):
        Scene(kind="dish", dish_radius=-1.0)
    with pytest.raises(ValueError, match="walls"):
        Scene(walls="hard")
    with pytest.raises(ValueError, match=r"box\[1\]"):
        Scene(kind="periodic", box=(10.0, 0.0, 10.0))


def _worms_heading_out(radius=46.0):
    """Four straight radial worms from r = 3 mm out to r = 43 mm, heads outermost."""
    worm = preset("paper-slow").worm
    s = np.linspace(3.0, 3.0 + worm.length, worm.n_vertices)
    worms = []
    for k, ang in enumerate(np.arange(4) * np.pi / 2):
        d = np.array([np.cos(ang), np.sin(ang), 0.0])
        worms.append(s[:, None] * d + [0, 0, 0.8 + 0.2 * k])
    return np.array(worms), radius


def test_stop_at_walls_takes_only_the_outward_parts():
    # on the wall (r = 3) moving out, on the wall moving in, below the floor sinking, inside
    x = np.array([[[3.0, 0.0, 1.0], [0.0, 3.0, 1.0], [1.0, 0.0, 0.3], [1.0, 1.0, 1.0]]])
    v = np.array([[[5.0, 2.0, 1.0], [0.0, -4.0, 0.0], [1.0, 0.0, -7.0], [9.0, 9.0, -9.0]]])
    a = -v
    v0, a0 = v.copy(), a.copy()
    bd.stop_at_walls(x, v, a, 0.5, 3.0, True)
    np.testing.assert_array_equal(v[0, 0], [0.0, 2.0, 1.0])     # radial 5 taken, tangent kept
    np.testing.assert_array_equal(a[0, 0], a0[0, 0])            # pointing in: kept
    np.testing.assert_array_equal(v[0, 1], v0[0, 1])
    np.testing.assert_array_equal(a[0, 1], [0.0, 0.0, 0.0])     # a_r = +4 out of the dish
    np.testing.assert_array_equal(v[0, 2], [1.0, 0.0, 0.0])     # no sinking below the floor
    np.testing.assert_array_equal(a[0, 2], a0[0, 2])            # a_z = +7 (up): kept
    np.testing.assert_array_equal(v[0, 3], v0[0, 3])            # inside: untouched
    np.testing.assert_array_equal(a[0, 3], a0[0, 3])


def _pressed_on_the_wall(walls, steps=600):
    """Four worms driven straight at the wall; the largest outward radial velocity of a vertex
    that the wall holds (r >= R) over the last 300 steps, and the largest r."""
    x0, radius = _worms_heading_out(radius=44.0)
    params = preset("paper-slow", drive__gamma=1e3, drive__rotational_noise=0.0)
    sim = Simulator(params, x0, scene=Scene("dish", dish_radius=radius, walls=walls),
                    fidelity="paper", seed=1)
    for k in range(4):
        sim.set_head_command(k, 0.0, params.drive.force)
    sim.step(steps - 300)
    worst_vr, worst_r = -np.inf, 0.0
    for _ in range(30):
        sim.step(10)
        x, v = sim.positions, sim.velocities
        r = np.hypot(x[..., 0], x[..., 1])
        vr = (x[..., 0] * v[..., 0] + x[..., 1] * v[..., 1]) / r
        held = r >= radius * (1 - 1e-9)
        if held.any():
            worst_vr = max(worst_vr, float(vr[held].max()))
        worst_r = max(worst_r, float(r.max()))
    return worst_vr, worst_r, radius, sim


def test_inelastic_projection_leaves_no_velocity_into_the_wall():
    # the authors' projection moves the heads back but keeps their velocity: a head held on
    # the wall "moves" outwards at a speed of the order of the free swimming speed or more
    vr, r, radius, _ = _pressed_on_the_wall("projection")
    assert r == pytest.approx(radius)
    assert vr > 50.0
    vr, r, radius, sim = _pressed_on_the_wall("projection-inelastic")
    assert r == pytest.approx(radius)                # the heads are held on the wall
    assert vr <= 0.0
    assert "wall:projection-inelastic" in sim.active_terms


@pytest.mark.parametrize("walls", ["soft", "projection", "projection-inelastic"])
def test_dish_keeps_worms_inside(walls):
    x0, radius = _worms_heading_out(radius=44.0)
    params = preset("paper-slow", drive__gamma=1e3, drive__rotational_noise=0.0)
    sim = Simulator(params, x0, scene=Scene("dish", dish_radius=radius, walls=walls),
                    fidelity="fast", seed=1)
    for k in range(4):
        sim.set_head_command(k, 0.0, params.drive.force)   # straight at the wall
    worst_r, worst_z = 0.0, np.inf
    for _ in range(15):
        sim.step(100)
        x = sim.positions
        worst_r = max(worst_r, float(np.hypot(x[..., 0], x[..., 1]).max()))
        worst_z = min(worst_z, float(x[..., 2].min()))
    h = params.worm.radius
    assert worst_r > radius - 1.0                   # the heads did reach the wall
    # the head pushes with q; a soft wall of stiffness EA / l0 gives way by q l0 / EA << h
    assert worst_r < radius + 0.2 * h
    assert worst_z > 0.5 * h
    assert ("wall" if walls == "soft" else f"wall:{walls}") in sim.active_terms


def test_free_scene_has_no_boundary_terms():
    x0, _ = _worms_heading_out()
    x0[..., 2] -= 5.0                               # below any floor: fine in free space
    sim = Simulator(preset("paper-slow"), x0, scene="free", seed=0)
    assert not any(t.startswith(("wall", "floor")) for t in sim.active_terms)
    assert "floor" not in sim.energy() and "wall" not in sim.energy()
    sim.step(5)
    assert sim.scene.dish_radius is None


def test_dish_needs_a_radius_and_worms_inside_it():
    x0, _ = _worms_heading_out()
    with pytest.raises(ValueError, match="dish_radius"):
        Simulator(preset("paper-slow"), x0, scene="dish")
    with pytest.raises(ValueError, match="outside the dish"):
        Simulator(preset("paper-slow"), x0, scene=Scene("dish", dish_radius=30.0))


# --- periodic box -------------------------------------------------------------------------------
def _pair_across(box, gap, shift_x):
    """Two parallel worms along y, ``gap`` apart in x; worm 1 shifted by ``shift_x``."""
    worm = preset("paper-slow").worm
    s = np.linspace(2.0, 2.0 + worm.length, worm.n_vertices)
    x = np.zeros((2, worm.n_vertices, 3))
    x[:, :, 1] = s
    x[:, :, 2] = 10.0
    x[0, :, 0] = box[0] - 0.5 * gap
    x[1, :, 0] = 0.5 * gap + shift_x
    return x


@pytest.mark.parametrize("model", ["paper", "segment"])
def test_periodic_contact_through_a_face_equals_free_contact(model):
    from wormenv.sim import Fidelity

    box = (50.0, 50.0, 50.0)
    fid = Fidelity(noise=False, contact_model=model, dt_factor=0.5)
    params = preset("paper-slow", drive__force=0.0, drive__force_noise=0.0)
    across = Simulator(params, _pair_across(box, 1.2, 0.0), scene=Scene("periodic", box=box),
                       fidelity=fid, seed=0)
    inside = Simulator(params, _pair_across(box, 1.2, box[0]), scene="free", fidelity=fid,
                       seed=0)
    e_across, e_inside = across.energy(), inside.energy()
    assert e_inside["link_contact"] > 0
    assert e_across["link_contact"] == pytest.approx(e_inside["link_contact"], rel=1e-12)
    f_across, f_inside = across.forces(), inside.forces()
    np.testing.assert_allclose(f_across, f_inside, rtol=1e-10, atol=1e-12)
    # and they push each other apart through the face, with momentum conserved
    across.step(200)
    x = across.positions
    gap = (x[1, :, 0].mean() - x[0, :, 0].mean()) % box[0]
    assert gap > 1.25
    np.testing.assert_allclose(across.velocities.sum(axis=(0, 1)), 0.0, atol=1e-9)


def test_periodic_box_must_hold_three_contact_ranges():
    """The minimum image (wormenv.periodic) is exact while a side holds three contact
    ranges; the worms themselves may be longer than a side."""
    from wormenv.sim import Fidelity

    x = _pair_across((30.0, 30.0, 30.0), 2.0, 0.0)
    with pytest.raises(ValueError, match="box"):
        Simulator(preset("paper-slow"), x, scene=Scene("periodic", box=(5.0, 45.0, 30.0)))
    sim = Simulator(preset("paper-slow"), x, scene=Scene("periodic", box=(10.0, 45.0, 10.0)))
    sim.step(20)
    assert np.all(np.isfinite(sim.positions))
    # a straight worm longer than its period lies on its own image: refused as an overlap
    with pytest.raises(ValueError, match="overlap"):
        Simulator(preset("paper-slow"), x, scene=Scene("periodic", box=(10.0, 30.0, 10.0)))
    # without contact any box will do
    Simulator(preset("paper-slow"), x, scene=Scene("periodic", box=(5.0, 5.0, 5.0)),
              fidelity=Fidelity(contact_model="none"))
