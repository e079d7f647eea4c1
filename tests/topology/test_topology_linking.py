"""Exactness and sign conventions of linking_number, writhe and linking_matrix (eq. 1)."""
from __future__ import annotations

import numpy as np
import pytest

from tests.topology.gauss import gauss_integral, gauss_writhe
from wormenv.topology import linking_matrix, linking_number, writhe


def random_walk(rng, n, step=1.0, start=(0.0, 0.0, 0.0)):
    return np.asarray(start) + np.cumsum(rng.normal(scale=step, size=(n, 3)), axis=0)


def smooth_curve(rng, n, modes=3, scale=3.0):
    """A random Fourier curve: gentle bends, so non-neighbouring segments stay apart."""
    t = np.linspace(0.0, 1.0, n)[:, None]
    k = np.arange(1, modes + 1)[None, :]
    c = rng.normal(size=(3, modes)) / np.arange(1, modes + 1)
    s = rng.normal(size=(3, modes)) / np.arange(1, modes + 1)
    return scale * np.stack([(c[d] * np.cos(np.pi * k * t) + s[d] * np.sin(np.pi * k * t)).sum(1)
                             for d in range(3)], axis=1)


def closed(curve):
    return np.vstack([curve, curve[:1]])


def ring(n, radius=1.0, centre=(0.0, 0.0, 0.0), plane="xy", phase=0.0):
    t = phase + np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    u, v = radius * np.cos(t), radius * np.sin(t)
    zeros = np.zeros_like(t)
    axes = {"xy": (u, v, zeros), "xz": (u, zeros, v), "yz": (zeros, u, v)}[plane]
    return closed(np.stack(axes, axis=1) + np.asarray(centre))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_matches_quadrature_on_random_open_curves(seed):
    rng = np.random.default_rng(seed)
    a = random_walk(rng, 9)
    b = random_walk(rng, 8, start=(1.5, 0.5, 0.0))
    shift = np.zeros(3)
    # push b away until no segment pair is closer than 0.4 edge lengths, so that plain
    # Gauss-Legendre converges to ~1e-13 (checked below by doubling the resolution)
    from wormenv.topology import minimum_distance
    while minimum_distance(a, b + shift) < 0.4:
        shift += rng.normal(size=3) * 0.3
    b = b + shift
    coarse = gauss_integral(a, b, nodes=30, pieces=4)
    fine = gauss_integral(a, b, nodes=40, pieces=6)
    assert abs(coarse - fine) < 1e-12           # the reference itself has converged
    assert abs(linking_number(a, b) - fine) < 1e-10
    assert abs(fine) > 1e-3                     # the curves do wind about each other


def test_matches_quadrature_for_worms_side_by_side():
    # the nearly coplanar case of neighbouring worms: two 41-edge curves 1 mm apart
    s = np.linspace(0.0, 40.0, 42)
    a = np.stack([s, 2.0 * np.sin(s / 6.0), 0.05 * np.cos(s / 3.0)], axis=1)
    b = np.stack([s, 2.0 * np.sin(s / 6.0) + 1.0, 0.05 * np.sin(s / 2.0)], axis=1)
    ref = gauss_integral(a, b, nodes=16, pieces=2)
    assert abs(ref - gauss_integral(a, b, nodes=12, pieces=2)) < 1e-13
    assert abs(ref) > 1e-3
    assert abs(linking_number(a, b) - ref) < 1e-12


@pytest.mark.parametrize("seed", [3, 4])
def test_writhe_matches_quadrature(seed):
    a = smooth_curve(np.random.default_rng(seed), 30)
    ref = gauss_writhe(a, nodes=16, pieces=2)
    assert abs(ref - gauss_writhe(a, nodes=12, pieces=2)) < 1e-12
    assert abs(ref) > 1e-2
    assert abs(writhe(a) - ref) < 1e-10


@pytest.mark.parametrize("n", [4, 7, 40])
def test_hopf_link_is_plus_or_minus_one(n):
    a = ring(n)
    b = ring(n, centre=(1.0, 0.0, 0.0), plane="xz", phase=0.3)
    lk = linking_number(a, b)
    assert abs(abs(lk) - 1.0) < 1e-10
    # right-handed convention: a line along +z through a loop counterclockwise about +z is +1
    axis = np.array([[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]])
    axis_through = np.vstack([axis, [[3.0, 0.0, 1.0], [3.0, 0.0, -1.0], [0.0, 0.0, -1.0]]])
    assert abs(linking_number(axis_through, ring(n, radius=1.0)) - 1.0) < 1e-10


def test_random_closed_pairs_give_integers():
    rng = np.random.default_rng(5)
    values = []
    for _ in range(30):
        # two random 30-step loops about the same centre: about half of them link
        a, b = random_walk(rng, 30), random_walk(rng, 30)
        values.append(linking_number(closed(a - a.mean(0)), closed(b - b.mean(0))))
    values = np.array(values)
    assert np.all(np.abs(values - np.round(values)) < 1e-10)
    assert np.count_nonzero(np.round(values)) >= 5       # many of them really link
    assert np.abs(np.round(values)).max() >= 2


def test_sign_conventions():
    rng = np.random.default_rng(6)
    a, b = random_walk(rng, 30), random_walk(rng, 30)
    a, b = a - a.mean(0), b - b.mean(0)
    lk = linking_number(a, b)
    assert abs(lk) > 0.1
    assert linking_number(b, a) == pytest.approx(lk, abs=1e-13)          # symmetric
    assert linking_number(a[::-1], b) == pytest.approx(-lk, abs=1e-13)   # reversal flips
    assert linking_number(a, b[::-1]) == pytest.approx(-lk, abs=1e-13)
    mirror = np.array([1.0, 1.0, -1.0])
    assert linking_number(a * mirror, b * mirror) == pytest.approx(-lk, abs=1e-13)
    # rigid motions and scaling keep it
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    moved = linking_number(2.5 * a @ q.T + 7.0, 2.5 * b @ q.T + 7.0)
    assert moved == pytest.approx(lk, abs=1e-12)
    # writhe: reversal keeps it, mirroring flips it
    w = smooth_curve(rng, 25)
    assert writhe(w[::-1]) == pytest.approx(writhe(w), abs=1e-13)
    assert writhe(w * mirror) == pytest.approx(-writhe(w), abs=1e-13)


def test_helix_around_a_line_links_more_with_more_turns():
    line = np.stack([np.zeros(401), np.zeros(401), np.linspace(-200.0, 200.0, 401)], axis=1)
    values = []
    for turns in (1, 2, 3, 5):
        t = np.linspace(0.0, 2.0 * np.pi * turns, 40 * turns + 1)
        helix = np.stack([np.cos(t), np.sin(t), 0.5 * t / np.pi - 0.5 * turns], axis=1)
        values.append(linking_number(line, helix))
    assert np.all(np.diff(np.abs(values)) > 0.9)
    # a long line: Lk approaches the number of turns (the open ends miss a little)
    assert values == pytest.approx([1, 2, 3, 5], abs=0.05)


@pytest.mark.parametrize("z0,z1", [(-2.0, 2.0), (0.0, 3.0), (0.5, 1.5), (-1.0, 0.0)])
def test_segment_on_the_axis_of_a_loop(z0, z1):
    # sec. 2.1.2 / Fig. S4B: an open straight segment on the axis of a loop of radius R links
    # by (z1 / sqrt(z1^2 + R^2) - z0 / sqrt(z0^2 + R^2)) / 2 (the loop's solid angle seen from
    # the two ends, over 4 pi). A 4096-gon differs from the circle by ~1e-7.
    loop = ring(4096, radius=1.3)
    segment = np.array([[0.0, 0.0, z0], [0.0, 0.0, z1]])
    exact = 0.5 * (z1 / np.hypot(z1, 1.3) - z0 / np.hypot(z0, 1.3))
    assert linking_number(segment, loop) == pytest.approx(exact, abs=1e-6)


def test_curve_lying_on_top_of_another_has_zero_link():
    # Fig. S4C: a curve lying flat on top of another can be lifted off: the Gauss integrand of
    # a planar curve and its copy moved out of the plane cancels pairwise, Lk = 0
    rng = np.random.default_rng(7)
    purple = random_walk(rng, 30) * np.array([1.0, 1.0, 0.0])
    green = purple + np.array([0.0, 0.0, 1.0])
    assert abs(linking_number(purple, green)) < 1e-12
    # and coplanar curves that do not cross never link
    other = random_walk(rng, 25) * np.array([1.0, 1.0, 0.0])
    other += np.array([0.0, purple[:, 1].max() - other[:, 1].min() + 0.5, 0.0])
    assert abs(linking_number(purple, other)) < 1e-12
    t = np.linspace(0.0, 6.0 * np.pi, 60)
    spiral = np.stack([(1.0 + 0.3 * t) * np.cos(t), (1.0 + 0.3 * t) * np.sin(t), 0 * t], axis=1)
    assert abs(writhe(spiral)) < 1e-12          # a plane curve without crossings


def test_linking_matrix_has_lk_off_and_writhe_on_the_diagonal():
    rng = np.random.default_rng(8)
    curves = [random_walk(rng, n, start=rng.normal(size=3)) for n in (10, 14, 7)]
    m = linking_matrix(curves)
    assert m.shape == (3, 3)
    np.testing.assert_allclose(m, m.T, atol=0)
    for i in range(3):
        assert m[i, i] == pytest.approx(writhe(curves[i]), abs=1e-14)
        for j in range(i + 1, 3):
            assert m[i, j] == pytest.approx(linking_number(curves[i], curves[j]), abs=1e-14)
    stacked = np.stack([random_walk(rng, 9) for _ in range(4)])
    assert linking_matrix(stacked) == pytest.approx(linking_matrix(list(stacked)), abs=1e-14)


def _both_routes(a, b):
    """(cell sum, crossing route or None) for one pair: the two exact ways of summing eq. 1."""
    from wormenv.topology import linking as lk
    ux, uy, uz, bt, acc, u, half = lk._workspace(max(len(a), len(b), 3))
    value, ok = lk._fast_gauss_sum(a, b, lk._DIRECTIONS, u, half, uz, bt, ux, uy)
    lk._unit_grid(a, b, ux, uy, uz, bt)
    cells = -lk._grid_half_angles(ux, uy, uz, len(a), len(b), False, acc) / lk._TWO_PI
    return cells, (value if ok else None)


def test_crossing_route_equals_the_cell_sum():
    # long curves go through the boundary fan + projected crossing count; it must agree with
    # the plain cell sum, integer part included, on open, closed and worm-like pairs
    rng = np.random.default_rng(9)
    taken = 0
    for k in range(150):
        if k % 3 == 0:
            a, b = random_walk(rng, 20), random_walk(rng, 25, start=rng.normal(size=3))
        elif k % 3 == 1:
            a, b = random_walk(rng, 25), random_walk(rng, 25)
            a, b = closed(a - a.mean(0)), closed(b - b.mean(0))
        else:
            s = np.linspace(0.0, 40.0, 42)
            a = np.stack([s, 3 * np.sin(s / 7 + k), 1 + 0.8 * np.sin(s / 5)], 1)
            a = a + 0.3 * rng.normal(size=a.shape)
            b = a + 1.5 * rng.normal(size=3) + 0.3 * rng.normal(size=a.shape)
        cells, fast = _both_routes(a, b)
        if fast is not None:
            taken += 1
            assert fast == pytest.approx(cells, abs=1e-12)
    assert taken >= 140


def test_crossing_route_declines_degenerate_pairs():
    # repeated points (zero-length segments) and curves on a lattice that touch or cross make
    # the crossing count untrustworthy: the route must hand them back to the cell sum
    rng = np.random.default_rng(10)
    a = random_walk(rng, 15)
    a_rep = np.insert(a, 5, a[5], axis=0)
    assert _both_routes(a_rep, random_walk(rng, 12))[1] is None
    grid_a = np.array([[x, y, 0.0] for x in range(4) for y in range(4)])
    grid_b = grid_a[::-1] + np.array([0.0, 0.0, 0.0])
    assert _both_routes(grid_a, grid_b)[1] is None
