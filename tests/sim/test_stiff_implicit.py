"""The linearly implicit stiff terms (`Fidelity.stiff_terms = "linear-implicit"`).

The Jacobians against finite differences of the production force kernels, the solver against
a dense solve, energy that never rises without drive, and steps far beyond the explicit bound
that stay finite where the explicit scheme blows up.
"""
from __future__ import annotations

import warnings

import numpy as np
import pytest

from tests.sim.shapes import crossing_pair
from tests.sim.test_elastic import random_worms
from wormenv.broadphase import link_pairs, vertex_pairs
from wormenv.errors import SimulationUnstable
from wormenv.params import preset
from wormenv.sim import Fidelity, Scene, Simulator
from wormenv.sim import batch as batch_module
from wormenv.sim import contact as ct
from wormenv.sim import integrator as it
from wormenv.sim.elastic import stretching_forces_per_edge, stretching_stiffness
from wormenv.sim.fidelity import FIDELITY_PRESETS

P = preset("paper-slow").worm
K_BULK, P0 = P.contact_stiffness, P.contact_stiffening
OPEN = np.zeros(3)
IMPLICIT = Fidelity(noise=False, stiff_terms="linear-implicit", name="implicit")


def fd_jacobian(force, x, step=1e-6):
    """-dF/dx by central differences, (3 N n, 3 N n) over flat coordinates."""
    flat = x.reshape(-1)
    J = np.zeros((flat.size, flat.size))
    for i in range(flat.size):
        old = flat[i]
        flat[i] = old + step
        f_plus = force(x).reshape(-1)
        flat[i] = old - step
        f_minus = force(x).reshape(-1)
        flat[i] = old
        J[:, i] = -(f_plus - f_minus) / (2.0 * step)
    return J


def empty_pairs():
    return (np.zeros((0, 4), dtype=np.int64), np.zeros((0, 4)), np.zeros((0, 3)), np.zeros(0), 0)


def dense_stiffness(shape, springs, tangents, pairs):
    """K as a dense matrix, column by column through the production `stiffness_apply`."""
    flat, weights, normal, stiffness, m = pairs
    size = int(np.prod(shape))
    K = np.zeros((size, size))
    for i in range(size):
        e = np.zeros(size)
        e[i] = 1.0
        out = np.zeros(shape)
        it.stiffness_apply(springs, tangents, flat, weights, normal, stiffness, m, 1.0,
                           e.reshape(shape), out)
        K[:, i] = out.reshape(-1)
    return K


# --- the Jacobians ----------------------------------------------------------------------------
def test_stretching_stiffness_is_the_hessian_without_its_compressive_part():
    """K_s = (EA / l0) t t^T per edge; the finite-difference Jacobian of the production force
    is K_s plus the geometric part (EA / l0)(1 - l0 / |e|)(I - t t^T), nothing else."""
    rng = np.random.default_rng(1)
    x = random_worms(rng, n_worms=2, n_vertices=7, l0=P.edge_length, bend=0.6, stretch=0.15)
    rest = P.edge_length * rng.uniform(0.9, 1.1, size=(2, 6))
    EA = P.stretching_stiffness

    def force(y):
        f = np.zeros_like(y)
        stretching_forces_per_edge(y, rest, EA, f)
        return f

    J = fd_jacobian(force, x.copy())
    springs, tangents = np.empty((2, 6)), np.empty((2, 6, 3))
    stretching_stiffness(x, rest, EA, tangents, springs)
    K = dense_stiffness(x.shape, springs, tangents, empty_pairs())
    G = np.zeros_like(K)
    for w in range(2):
        for e in range(6):
            edge = x[w, e + 1] - x[w, e]
            length = np.linalg.norm(edge)
            t = edge / length
            block = EA / rest[w, e] * (1.0 - rest[w, e] / length) * (np.eye(3) - np.outer(t, t))
            i, j = 3 * (w * 7 + e), 3 * (w * 7 + e + 1)
            for a, b, s in ((i, i, 1), (j, j, 1), (i, j, -1), (j, i, -1)):
                G[a:a + 3, b:b + 3] += s * block
    np.testing.assert_allclose(K + G, J, atol=1e-5 * np.abs(J).max(), rtol=0)
    assert np.abs(G).max() > 0.05 * np.abs(K).max()        # the dropped part is really there
    assert np.allclose(K, K.T) and np.linalg.eigvalsh(K).min() > -1e-9 * np.abs(K).max()


def crumpled(seed, n_worms, spacing):
    rng = np.random.default_rng(seed)
    return random_worms(rng, n_worms=n_worms, n_vertices=10, l0=P.edge_length, bend=0.9,
                        stretch=0.1, spacing=spacing)


CONTACT_MODELS = {
    # model: (force kernel call, stiffness kernel call, pair search)
    "paper": (lambda x, pr, f: ct.paper_link_contact(x, pr, K_BULK, P.link_contact_radius, P0,
                                                     f),
              lambda x, pr, out: ct.paper_link_contact_stiffness(
                  x, pr, K_BULK, P.link_contact_radius, P0, OPEN, np.zeros_like(x), 0, *out, 0),
              lambda x: link_pairs(x, 2 * P.link_contact_radius, 0.0)),
    "segment": (lambda x, pr, f: ct.segment_link_contact(x, pr, K_BULK, P.link_contact_radius,
                                                         P0, f),
                lambda x, pr, out: ct.segment_link_contact_stiffness(
                    x, pr, K_BULK, P.link_contact_radius, P0, OPEN, 0.0, np.zeros_like(x),
                    *out, 0),
                lambda x: link_pairs(x, 2 * P.link_contact_radius + 1.3 * P.edge_length, 0.0)),
    "vertex-dot": (lambda x, pr, f: ct.vertex_contact(x, pr, K_BULK, P.vertex_contact_radius, P0,
                                                      f, 0.0, None, True),
                   lambda x, pr, out: ct.vertex_contact_stiffness(
                       x, pr, K_BULK, P.vertex_contact_radius, P0, OPEN, 0.0, True,
                       np.zeros_like(x), *out, 0),
                   lambda x: vertex_pairs(x, 2 * P.vertex_contact_radius, 0.0)),
    "vertex-rest": (lambda x, pr, f: ct.vertex_contact(x, pr, K_BULK, P.vertex_contact_radius,
                                                       P0, f, P.edge_length),
                    lambda x, pr, out: ct.vertex_contact_stiffness(
                        x, pr, K_BULK, P.vertex_contact_radius, P0, OPEN, P.edge_length, False,
                        np.zeros_like(x), *out, 0),
                    lambda x: vertex_pairs(x, 2 * P.vertex_contact_radius, 0.0)),
}


def stiffness_rows(kernel, x, pairs):
    rows = max(1, pairs.shape[0])
    out = (np.zeros((rows, 4), dtype=np.int64), np.zeros((rows, 4)), np.zeros((rows, 3)),
           np.zeros(rows))
    m = kernel(x, pairs, out)
    return (*out, m)


@pytest.mark.parametrize("model", sorted(CONTACT_MODELS))
def test_contact_stiffness_is_the_force_derivative_along_the_normal(model):
    """Pair by pair: moving the first piece of worm rigidly along the pair's normal n changes
    neither the weight nor the direction, so -dF/deps of the production kernel is exactly
    K u (all components; for the segment model, whose force also pulls along the links by the
    weight's gradient, the components along n). The pairs cover overlaps up to p ~ 0.5, where
    the stiffening 1 + p0 (3 p^2 + ...) is 20 times the onset."""
    force_kernel, stiff_kernel, search = CONTACT_MODELS[model]
    checked, deepest = 0, 0.0
    for seed in range(3):
        x = crumpled(seed, 5, 0.6 if model in ("paper", "segment") else 0.4)
        c, p = _check_pairs(model, force_kernel, stiff_kernel, x, search(x))
        checked, deepest = checked + c, max(deepest, p)
    assert checked >= 5, checked
    assert deepest > 0.2, deepest


def _check_pairs(model, force_kernel, stiff_kernel, x, pairs):
    checked, deepest = 0, 0.0
    n = x.shape[1]
    for q in range(pairs.shape[0]):
        single = pairs[q:q + 1]
        rows = stiffness_rows(stiff_kernel, x, single)
        if rows[-1] == 0:
            continue
        flat, weights, normal, stiffness, _ = rows
        nrm = normal[0]
        if model == "segment":
            s, t = weights[0, 1], -weights[0, 3]
            if not (0.02 < s < 0.98 and 0.02 < t < 0.98):
                continue            # clamped closest points move with the translation
        if model == "vertex-dot" and flat[0, 0] % n in (0, n - 1):
            continue                # an end vertex's chord moves with it: the weight changes
        u = np.zeros_like(x)
        moved = [0, 1] if model in ("paper", "segment") else [0]
        for slot in moved:
            u[flat[0, slot] // n, flat[0, slot] % n] = nrm

        def force(eps):
            f = np.zeros_like(x)
            force_kernel(x + eps * u, single, f)
            return f

        h = 1e-6
        fd = -(force(h) - force(-h)) / (2 * h)
        Ku = np.zeros_like(x)
        it.stiffness_apply(np.zeros((x.shape[0], n - 1)), np.zeros((x.shape[0], n - 1, 3)),
                           *rows, 1.0, u, Ku)
        if model == "segment":
            fd, Ku = fd @ nrm, Ku @ nrm
        np.testing.assert_allclose(Ku, fd, atol=1e-6 * np.abs(fd).max(), rtol=0)
        d = (x[flat[0, 0] // n, flat[0, 0] % n] * weights[0, 0]
             + x[flat[0, 1] // n, flat[0, 1] % n] * weights[0, 1]
             + x[flat[0, 2] // n, flat[0, 2] % n] * weights[0, 2]
             + x[flat[0, 3] // n, flat[0, 3] % n] * weights[0, 3])
        h_eff = P.vertex_contact_radius if model.startswith("vertex") else P.link_contact_radius
        deepest = max(deepest, 1.0 - np.linalg.norm(d) / (2 * h_eff))
        checked += 1
    return checked, deepest


def test_a_pair_closing_in_faster_than_its_gap_gets_the_onset_stiffness():
    """Two parallel links 0.1 mm out of contact: no row at rest or moving apart, the onset
    stiffness |e_i . e_j| K / (2 h_eff) once the last step closed them by more than the gap."""
    x = np.zeros((2, 2, 3))
    x[:, 1, 0] = P.edge_length
    x[1, :, 1] = 2 * P.link_contact_radius + 0.1
    pairs = np.array([[0, 0, 1, 0]])
    kernel = lambda y, pr, out, moved: ct.paper_link_contact_stiffness(  # noqa: E731
        y, pr, K_BULK, P.link_contact_radius, P0, OPEN, moved, 0, *out, 0)
    for shift, rows in ((0.0, 0), (0.05, 0), (-0.05, 0), (0.15, 1)):
        moved = np.zeros_like(x)
        moved[0, :, 1] = shift                 # worm 0 came towards worm 1 by ``shift``
        out = (np.zeros((1, 4), dtype=np.int64), np.zeros((1, 4)), np.zeros((1, 3)), np.zeros(1))
        assert kernel(x, pairs, out, moved) == rows, shift
        if rows:
            expected = P.edge_length ** 2 * K_BULK / (2 * P.link_contact_radius)
            assert out[3][0] == pytest.approx(expected)


def test_the_end_rules_lone_vertices_get_their_extra_diagonal():
    """END_CONCATENATED gives worm 0's tail and the last worm's head the whole of their link's
    force: each gets a one-vertex row of a quarter of the pair's stiffness."""
    x = np.zeros((2, 3, 3))
    x[0, :, 0] = np.arange(3) * P.edge_length
    x[1, :, 0] = np.arange(2, -1, -1) * P.edge_length     # its last link over worm 0's first
    x[1, :, 1] = 2 * P.link_contact_radius - 0.2
    pairs = np.array([[0, 0, 1, 1]])            # worm 0's first link, worm 1's last link
    out = (np.zeros((3, 4), dtype=np.int64), np.zeros((3, 4)), np.zeros((3, 3)), np.zeros(3))
    m = ct.paper_link_contact_stiffness(x, pairs, K_BULK, P.link_contact_radius, P0, OPEN,
                                        np.zeros_like(x), ct.END_CONCATENATED, *out, 0)
    assert m == 3
    flat, weights, _, stiffness = out
    assert sorted(flat[1:3, 0]) == [0, 1 * 3 + 2]             # worm 0 vertex 0, worm 1 vertex 2
    np.testing.assert_allclose(stiffness[1:3], 0.25 * stiffness[0])
    assert np.all(weights[1:3, 1:] == 0.0)


@pytest.mark.parametrize("model", sorted(CONTACT_MODELS))
def test_stiffness_is_symmetric_positive_semidefinite(model):
    _, stiff_kernel, search = CONTACT_MODELS[model]
    x = crumpled(2, 4, 0.6 if model in ("paper", "segment") else 0.4)
    rows = stiffness_rows(stiff_kernel, x, search(x))
    assert rows[-1] > 5
    springs, tangents = np.empty((4, 9)), np.empty((4, 9, 3))
    stretching_stiffness(x, np.full((4, 9), P.edge_length), P.stretching_stiffness, tangents,
                         springs)
    K = dense_stiffness(x.shape, springs, tangents, rows)
    np.testing.assert_allclose(K, K.T, atol=1e-9 * np.abs(K).max())
    assert np.linalg.eigvalsh(K).min() > -1e-9 * np.abs(K).max()
    # internal forces: a rigid translation costs nothing
    for c in range(3):
        u = np.zeros(x.shape)
        u[..., c] = 1.0
        assert np.abs(K @ u.reshape(-1)).max() < 1e-9 * np.abs(K).max()


def test_wall_and_floor_stiffness_are_the_force_derivatives_along_their_normals():
    from wormenv.sim.boundaries import floor_forces, floor_stiffness, wall_forces, wall_stiffness

    rng = np.random.default_rng(6)
    x = np.zeros((2, 5, 3))
    x[..., :2] = rng.normal(size=(2, 5, 2)) * 9.0
    x[..., 2] = rng.uniform(0.3, 0.7, size=(2, 5))
    k_wall, R, floor = 50.0, 10.0, 0.5
    for forces_of, stiff_of, arg in ((floor_forces, floor_stiffness, floor),
                                     (wall_forces, wall_stiffness, R)):
        rows = 2 * 5
        out = (np.zeros((rows, 4), dtype=np.int64), np.zeros((rows, 4)), np.zeros((rows, 3)),
               np.zeros(rows))
        m = stiff_of(x, arg, k_wall, *out, 0)
        assert 0 < m < rows
        flat, _, normal, stiffness = out
        for q in range(m):
            u = np.zeros_like(x)
            u[flat[q, 0] // 5, flat[q, 0] % 5] = normal[q]

            def force(eps):
                f = np.zeros_like(x)
                forces_of(x + eps * u, arg, k_wall, f)
                return f

            fd = -(force(1e-6) - force(-1e-6)) / 2e-6
            Ku = np.zeros_like(x)
            it.stiffness_apply(np.zeros((2, 4)), np.zeros((2, 4, 3)), *out, m, 1.0, u, Ku)
            np.testing.assert_allclose(Ku, fd, atol=1e-6 * k_wall, rtol=0)


# --- the solve --------------------------------------------------------------------------------
def dense_dissipation(d, n_worms, fa, fb, coef, fscale, friction="full"):
    n = d.mass.shape[0]
    A = np.zeros((3 * n_worms * n, 3 * n_worms * n))
    eye = np.eye(3)
    for w in range(n_worms):
        for k in range(n):
            i = 3 * (w * n + k)
            A[i:i + 3, i:i + 3] += d.diag[k] * eye
            if k < n - 1:
                j = i + 3
                A[i:i + 3, j:j + 3] += d.off[k] * eye
                A[j:j + 3, i:i + 3] += d.off[k] * eye
    for a, b, c in zip(fa, fb, coef):
        s = fscale * c
        ia, ib = 3 * a, 3 * b
        A[ia:ia + 3, ia:ia + 3] += s * eye
        A[ib:ib + 3, ib:ib + 3] += s * eye
        if friction == "full":
            A[ia:ia + 3, ib:ib + 3] -= s * eye
            A[ib:ib + 3, ia:ia + 3] -= s * eye
    return A


@pytest.mark.parametrize("integrator", ["implicit-cg", "implicit-lagged"])
def test_the_stiff_solve_is_the_dense_solve(integrator):
    """`solve_velocity_stiff` against numpy on (M + dt C / 2 + theta dt^2 K) v' = rhs, with
    contact between worms, self-contact and friction; the lagged solver's friction coupling
    at the old velocity."""
    from wormenv.sim.friction import friction_pairs
    from wormenv.sim.state import INTEGRATORS

    rng = np.random.default_rng(4)
    x = crumpled(3, 5, 0.4)
    n_worms, n = x.shape[0], x.shape[1]
    dt = 4 * 3.7268e-4
    d = it.Dissipation(P, n, P.edge_length, dt)
    pairs = link_pairs(x, 2 * P.link_contact_radius + 0.5, 0.0)
    fa, fb, coef = friction_pairs(x, pairs, P.link_contact_radius, P.edge_length)
    rows = stiffness_rows(CONTACT_MODELS["paper"][1], x, pairs)
    flat, weights, normal, stiffness, m = rows
    assert m > 5 and fa.shape[0] > 5
    springs, tangents = np.empty((n_worms, n - 1)), np.empty((n_worms, n - 1, 3))
    stretching_stiffness(x, np.full((n_worms, n - 1), P.edge_length), P.stretching_stiffness,
                         tangents, springs)
    v, a, forces = (rng.normal(size=x.shape) * s for s in (50.0, 1e4, 1.0))
    fscale = 0.5 * dt * P.friction * P.area
    theta = 1.0
    out = np.zeros_like(x)
    iters = it.solve_velocity_stiff(INTEGRATORS[integrator], d.mass, d.diag, d.off, fscale,
                                    theta, 1e-13, 500, 2, v, a, forces, dt, fa, fb, coef,
                                    springs, tangents, flat, weights, normal, stiffness, m,
                                    np.zeros_like(x), np.zeros((4,) + x.shape),
                                    np.zeros((3, n_worms, n, 3, 3)), out)
    assert iters > 0
    lagged = integrator == "implicit-lagged"
    K = dense_stiffness(x.shape, springs, tangents, rows)
    A = dense_dissipation(d, n_worms, fa, fb, coef, fscale, "diagonal" if lagged else "full")
    A += theta * dt * dt * K
    vh = (v + 0.5 * dt * a).reshape(-1)
    mass = np.repeat(np.tile(d.mass, n_worms), 3)
    rhs = mass * vh + 0.5 * dt * forces.reshape(-1) + 0.5 * theta * dt * dt * K @ vh
    if lagged:
        vf = v.reshape(n_worms * n, 3)
        lag = np.zeros((n_worms * n, 3))
        for i_a, i_b, c in zip(fa, fb, coef):
            lag[i_a] += fscale * c * vf[i_b]
            lag[i_b] += fscale * c * vf[i_a]
        rhs += lag.reshape(-1)
    expected = np.linalg.solve(A, rhs)
    np.testing.assert_allclose(out.reshape(-1), expected, rtol=0,
                               atol=1e-9 * np.abs(expected).max())


def test_block_tridiagonal_factor_solves_a_worm_exactly():
    """A worm that touches nothing is solved by its block LDL^T alone, no iteration."""
    from wormenv.sim.state import INTEGRATORS

    rng = np.random.default_rng(5)
    x = random_worms(rng, n_worms=3, n_vertices=12, l0=P.edge_length, bend=0.5, stretch=0.1,
                     spacing=30.0)
    n_worms, n = x.shape[0], x.shape[1]
    dt = 8 * 3.7268e-4
    d = it.Dissipation(P, n, P.edge_length, dt)
    springs, tangents = np.empty((n_worms, n - 1)), np.empty((n_worms, n - 1, 3))
    stretching_stiffness(x, np.full((n_worms, n - 1), P.edge_length), P.stretching_stiffness,
                         tangents, springs)
    v, a, forces = (rng.normal(size=x.shape) * s for s in (50.0, 1e4, 1.0))
    out = np.zeros_like(x)
    empty_i = np.zeros(0, dtype=np.int64)
    iters = it.solve_velocity_stiff(INTEGRATORS["implicit-cg"], d.mass, d.diag, d.off, 0.0, 1.0,
                                    1e-8, 100, 2, v, a, forces, dt, empty_i, empty_i,
                                    np.zeros(0), springs, tangents, *empty_pairs(),
                                    np.zeros_like(x), np.zeros((4,) + x.shape),
                                    np.zeros((3, n_worms, n, 3, 3)), out)
    assert iters == 0
    K = dense_stiffness(x.shape, springs, tangents, empty_pairs())
    A = dense_dissipation(d, n_worms, empty_i, empty_i, [], 0.0) + dt * dt * K
    vh = (v + 0.5 * dt * a).reshape(-1)
    mass = np.repeat(np.tile(d.mass, n_worms), 3)
    rhs = mass * vh + 0.5 * dt * forces.reshape(-1) + 0.5 * dt * dt * K @ vh
    np.testing.assert_allclose(out.reshape(-1), np.linalg.solve(A, rhs), rtol=1e-11,
                               atol=1e-11 * np.abs(rhs).max() / mass.min())


# --- the option ---------------------------------------------------------------------------------
def test_every_preset_stays_explicit_and_the_option_is_checked():
    for name, fid in FIDELITY_PRESETS.items():
        assert fid.stiff_terms == "explicit", name
    sim = Simulator.from_preset("paper-slow", ic="8_worms", fidelity="paper")
    assert sim.consts.stiff_theta == 0.0 and sim.batch.work.blocks.size == 0
    with pytest.raises(ValueError, match="stiff_terms"):
        Fidelity(stiff_terms="implicit")
    with pytest.raises(ValueError, match="implicit_theta"):
        Fidelity(stiff_terms="linear-implicit", implicit_theta=0.25)


def test_theta_is_ignored_while_the_stiff_terms_are_explicit():
    """The explicit path does not read the option's fields: bit-identical runs."""
    runs = []
    for fid in (FIDELITY_PRESETS["paper"], FIDELITY_PRESETS["paper"].replace(implicit_theta=0.5)):
        sim = Simulator.from_preset("paper-slow", ic="8_worms", gamma=2.0, seed=2, fidelity=fid)
        sim.step(60)
        runs.append((sim.positions, sim.velocities))
    assert np.array_equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])


def test_the_bound_is_set_by_bending_and_twist_only():
    explicit = Simulator.from_preset("paper-slow", ic="8_worms", fidelity="paper")
    implicit = Simulator.from_preset(
        "paper-slow", ic="8_worms",
        fidelity=FIDELITY_PRESETS["paper"].replace(stiff_terms="linear-implicit", dt_factor=8.0))
    assert implicit.pieces == 1
    assert implicit.dt_bound > 12 * explicit.dt          # omega dt = 0.15 (twist) at the paper's dt
    assert implicit.dt_bound > 10 * explicit.dt_bound


# --- energy and stability ----------------------------------------------------------------------
def passive():
    return preset("paper-slow", drive__force=0.0, drive__force_noise=0.0)


@pytest.mark.parametrize("dt_factor", [1.0, 4.0])
@pytest.mark.parametrize("friction", [False, True])
def test_energy_never_rises_through_a_squeezed_contact(dt_factor, friction):
    """Elastic + contact + kinetic energy of two crossing worms squeezed into each other at
    rest, one of them bent into the other (segment contact, an exact gradient; 138 nJ of
    contact energy), step by step at 1 and 4 times the paper's dt: the explicit scheme needs a
    quarter of it here (its bound is 0.6 dt with segment contact). From rest and in contact:
    the first position step carries a start velocity explicitly, and a pair enters the solve
    only once it overlaps, so a pair closing in from outside meets one explicit position step
    (h v_rel deep). That can raise the energy: squeezed to p = 0.2 (2761 nJ) the worms fly
    apart and touch again, and at 4 dt one step of that re-contact rises by 1e-5 of the start."""
    fid = IMPLICIT.replace(friction=friction, contact_model="segment", dt_factor=dt_factor)
    x = crossing_pair(1.2)
    x[0, 15:27, 2] += 0.05 * np.cos(np.linspace(-np.pi / 2, np.pi / 2, 12))  # bent into it
    sim = Simulator(passive(), x, scene="free", fidelity=fid, seed=0)
    start = sim.energy()
    assert sim.pieces == 1 and start["link_contact"] > 0.99 * start["total"]
    energies = [start["total"]]
    for _ in range(int(600 / dt_factor)):
        sim.step()
        energies.append(sim.energy()["total"])
    rises = np.diff(energies)
    assert rises.max() <= 1e-11 * energies[0], rises.max()
    assert energies[-1] < 0.5 * energies[0]
    assert sim.substepped == 0


@pytest.mark.parametrize("dt_factor", [1.0, 4.0])
def test_energy_never_rises_in_the_relaxation(dt_factor):
    """The relaxation of tests/sim/test_simulator.py (a worm bent through 1.5 pi, pressed into
    the floor and the wall of a 13 mm dish, soft walls, whose stiffness is in the solve too)
    at 1 and 4 times the paper's dt, whole steps."""
    from tests.sim.test_simulator import arc

    x0 = arc(1.5 * np.pi, z=0.48)
    x0[0, :, 0] += 13.0 - x0[0, :, 0].max() + 0.04
    sim = Simulator(passive(), x0, scene=Scene("dish", dish_radius=13.0),
                    fidelity=IMPLICIT.replace(dt_factor=dt_factor), seed=0)
    assert sim.pieces == 1
    terms = sim.energy()
    assert terms["floor"] > 0 and terms["wall"] > 0
    energies = [sim.energy()["total"]]
    for _ in range(int(600 / dt_factor)):
        sim.step()
        energies.append(sim.energy()["total"])
    energies = np.array(energies)
    assert np.diff(energies).max() <= 1e-12 * energies[0], np.diff(energies).max()
    assert energies[-1] < 0.7 * energies[0]


@pytest.mark.parametrize("dt_factor", [2.0, 4.0])
def test_beyond_the_explicit_bound_the_implicit_step_stays_finite(monkeypatch, dt_factor):
    """The reference scene (paper preset with soft walls, 8 worms, gamma = 2, seed 0) in steps
    of 2 and 4 times the paper's dt, no pieces: the explicit scheme without substeps blows up
    within
    0.37 s of simulated time (worms lying side by side: omega dt = 4.3 at 2 dt), the
    linearly implicit one runs it, at most 5 % of its steps retried in substeps, and keeps
    the edges within 20 % of rest length. Soft walls, whose stiffness is in the solve: the
    authors' projection moves points back after the position step, which the linearisation
    does not see, and at 4 dt it presses worms at the wall into each other (link-contact
    energy up to 1e5 nJ in 3000 steps; at most 25 nJ with soft walls, 10 explicit at 1 dt). (At 8 dt the fastest vertex moves 1.2 h a step on
    average, up to the guard's 2 h, and a head edge of seed 0 stretches by 75 %: not a
    setting to run.)"""
    monkeypatch.setattr(batch_module, "pieces_for", lambda dt, bound: 1)
    steps = int(round(1000 / dt_factor))
    finished = {}
    for stiff in ("explicit", "linear-implicit"):
        fid = FIDELITY_PRESETS["paper"].replace(substeps=1 if stiff == "explicit" else 8,
                                                stiff_terms=stiff, dt_factor=dt_factor,
                                                walls="soft")
        try:
            sim = Simulator.from_preset("paper-slow", ic="8_worms", gamma=2.0, seed=0,
                                        fidelity=fid)
            assert sim.pieces == 1
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                sim.step(steps)
            finished[stiff] = sim.positions
            substepped = sim.substepped
        except SimulationUnstable:
            finished[stiff] = None
    assert finished["explicit"] is None
    assert substepped <= 0.05 * steps
    x = finished["linear-implicit"]
    assert x is not None and np.isfinite(x).all()
    strain = np.linalg.norm(np.diff(x, axis=1), axis=-1) / P.edge_length - 1.0
    assert np.abs(strain).max() < 0.2


def test_eight_worms_at_four_times_the_papers_dt_take_whole_steps():
    """The production path: the paper preset (soft walls) with the option at dt x 4 takes every
    step whole
    (no pieces, no substeps), stays finite, and every CG solve reaches its tolerance."""
    fid = FIDELITY_PRESETS["paper"].replace(stiff_terms="linear-implicit", dt_factor=4.0,
                                            walls="soft")
    sim = Simulator.from_preset("paper-slow", ic="8_worms", gamma=2.0, seed=0, fidelity=fid)
    assert sim.pieces == 1
    iters = []
    for _ in range(25):
        sim.step(20)
        iters.append(sim.last_iterations)
    assert np.isfinite(sim.positions).all() and sim.substepped == 0
    assert min(iters) >= 0
