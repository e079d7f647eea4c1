"""Winding about lattice points by ray crossings (eq. 12) against the angle-sum definition."""
from __future__ import annotations

import math

import numpy as np
import pytest

from wormenv.meanfield.heads import simulate_heads
from wormenv.meanfield.winding import (LATTICES, WindingAccumulator, contact_winding,
                                       lattice_points_near, tangled_count, winding_numbers)


def _circle(center, radius, turns=1.0, n=400, start=0.0):
    a = start + np.linspace(0.0, 2 * math.pi * turns, int(n * abs(turns)) + 1)
    return np.c_[center[0] + radius * np.cos(a), center[1] + radius * np.sin(a)]


@pytest.mark.parametrize("lattice", sorted(LATTICES))
def test_ray_crossings_equal_angle_sum_and_contact_set_is_complete(lattice):
    """On random eq.-15 paths: the ray-crossing winding equals the angle sum to 1e-12, and
    the contacted points are exactly the lattice points within r of the polyline."""
    heads = simulate_heads(0.8, 1.3, t=25.0, n=30, dt=0.1, seed=5, theta0=None)
    r = 0.45
    for k in range(30):
        path = heads.position[k] + np.array([0.31, 0.17])
        pts, w = contact_winding(path, contact=r, lattice=lattice)
        np.testing.assert_allclose(w, winding_numbers(path, pts), atol=1e-12)
        # brute force: every lattice point near the path, exact point-segment distance
        cand = lattice_points_near(path.mean(axis=0), np.ptp(path, axis=0).max() + 2, lattice)
        a, b = path[:-1], path[1:]
        e = b - a
        s = np.clip(np.einsum("kij,ij->ki", cand[:, None] - a, e) / np.sum(e * e, axis=1),
                    0, 1)
        d = np.linalg.norm(a + s[..., None] * e - cand[:, None], axis=2).min(axis=1)
        expected = {tuple(np.round(p, 9)) for p in cand[d < r]}
        assert {tuple(np.round(p, 9)) for p in pts} == expected


def test_circle_windings_and_orientation():
    p = np.array([0.0, 0.0])
    ccw = _circle(p, 0.3, 1.0)
    cw = ccw[::-1]
    twice = _circle(p, 0.3, 2.0)
    for path, expected in ((ccw, 1.0), (cw, -1.0), (twice, 2.0)):
        pts, w = contact_winding(path)
        assert pts.tolist() == [[0.0, 0.0]]
        assert w[0] == pytest.approx(expected, abs=1e-12)
        assert tangled_count(path) == 1
    # same loop shifted so it starts exactly on the ray through the point (y = 0, x < 0)
    pts, w = contact_winding(_circle(p, 0.3, 1.0, start=math.pi))
    assert w[0] == pytest.approx(1.0, abs=1e-12)


def test_straight_pass_has_the_supplements_arctan_winding_and_does_not_count():
    """x(t) = (eps, t - L/2) about p = 0: W_p = arctan(L / 2 eps) / pi (sec. 2.4), < 1."""
    eps, length = 0.1, 10.0
    path = np.c_[np.full(201, eps), np.linspace(-length / 2, length / 2, 201)]
    pts, w = contact_winding(path)
    i = np.flatnonzero(np.all(pts == 0.0, axis=1))[0]
    assert w[i] == pytest.approx(math.atan(length / (2 * eps)) / math.pi, abs=1e-12)
    assert tangled_count(path) == 0


def test_contact_threshold_decides_whether_a_loop_counts():
    loop = _circle((0.0, 0.0), 0.5, 1.0)          # encloses (0, 0) at distance 0.5
    assert tangled_count(loop, contact=1 / 3) == 0 # no contact: cW = 0 (eq. 12)
    assert tangled_count(loop, contact=0.55) == 1


def test_triangular_lattice_has_six_neighbours_at_unit_distance():
    pts = lattice_points_near((0.0, 0.0), 1.01, "triangular")
    d = np.sort(np.linalg.norm(pts, axis=1))
    np.testing.assert_allclose(d, [0, 1, 1, 1, 1, 1, 1], atol=1e-12)
    sq = lattice_points_near((0.0, 0.0), 1.01, "square")
    assert len(sq) == 5
    # same point density per unit area as advertised: 1 (square), 2/sqrt(3) (triangular)
    assert len(lattice_points_near((0.3, 0.2), 30.0, "triangular")) / (math.pi * 900) == \
        pytest.approx(2 / math.sqrt(3), rel=0.01)


def test_accumulator_matches_batch_function():
    heads = simulate_heads(2.0, 1.0, t=25.0, n=1, dt=0.1, seed=9)
    path = heads.position[0] + 0.37
    acc = WindingAccumulator(path[0], capacity=4)
    for q in path[1:]:
        acc.append(q)
    p1, w1 = acc.contact_winding()
    p2, w2 = contact_winding(path)
    np.testing.assert_array_equal(p1, p2)
    np.testing.assert_allclose(w1, w2)
    assert acc.tangled_count() == tangled_count(path) and len(acc) == len(path)


def test_bad_input():
    with pytest.raises(ValueError, match="path"):
        contact_winding(np.array([[0.0, 0.0], [np.nan, 1.0]]))
    with pytest.raises(ValueError, match="lattice"):
        contact_winding(np.zeros((3, 2)), lattice="hexagonal")
    with pytest.raises(ValueError, match="contact"):
        tangled_count(np.zeros((3, 2)), contact=0.0)
    with pytest.raises(ValueError, match="point"):
        WindingAccumulator((0, 0)).append((np.inf, 0))
    with pytest.raises(ValueError, match="bounding box"):
        tangled_count(np.array([[0.0, 0.0], [1e5, 1e5]]))


def _distance_to_path(points, path):
    a, b = path[:-1], path[1:]
    e = b - a
    s = np.clip(np.einsum("kij,ij->ki", points[:, None] - a, e) / np.sum(e * e, axis=1), 0, 1)
    return np.linalg.norm(a + s[..., None] * e - points[:, None], axis=2).min(axis=1)


def test_grid_aligned_paths_agree_with_angle_sum():
    """Vertices exactly on row lines and segments lying along them (the half-open convention)
    still give the angle-sum winding for every contacted point off the path; points the path
    runs through get a finite number."""
    path = np.array([[-0.5, 0.0], [0.5, 0.0], [0.5, -0.5], [1.5, -0.5], [1.5, 1.0],
                     [-0.5, 1.0], [-0.5, 0.0], [0.5, 0.0], [0.5, 2.0], [-1.0, 2.0]])
    for lattice in sorted(LATTICES):
        pts, w = contact_winding(path, contact=0.6, lattice=lattice)
        assert len(pts) > 5 and np.all(np.isfinite(w))
        off = _distance_to_path(pts, path) > 1e-9
        assert off.sum() >= 4
        np.testing.assert_allclose(w[off], winding_numbers(path, pts[off]), atol=1e-12)
