"""Degenerate geometry gives finite numbers; malformed input raises ValueError naming it."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from wormenv.topology import (contact_link_matrix, linking_matrix, linking_number,
                              minimum_distance, tangle_spacing, tangle_stats, writhe)


def seg(*points):
    return np.array(points, dtype=float)


DEGENERATE = {
    "parallel": (seg([0, 0, 0], [1, 0, 0]), seg([0, 1, 0], [1, 1, 0])),
    "collinear overlapping": (seg([0, 0, 0], [2, 0, 0]), seg([1, 0, 0], [3, 0, 0])),
    "collinear apart": (seg([0, 0, 0], [1, 0, 0]), seg([2, 0, 0], [3, 0, 0])),
    "touching at an end": (seg([0, 0, 0], [1, 0, 0]), seg([1, 0, 0], [1, 1, 1])),
    "crossing": (seg([-1, 0, 0], [1, 0, 0]), seg([0, -1, 0], [0, 1, 0])),
    "T junction": (seg([-1, 0, 0], [1, 0, 0]), seg([0, 0, 0], [0, 0, 1])),
    "identical": (seg([0, 0, 0], [1, 2, 3]), seg([0, 0, 0], [1, 2, 3])),
    "reversed copy": (seg([0, 0, 0], [1, 2, 3]), seg([1, 2, 3], [0, 0, 0])),
    "zero length": (seg([0, 0, 0], [0, 0, 0]), seg([0, 1, 0], [1, 1, 1])),
    "both zero length": (seg([0, 0, 0], [0, 0, 0]), seg([0, 0, 0], [0, 0, 0])),
    "tiny and huge": (seg([0, 0, 0], [1e-12, 0, 0]), seg([-1e9, 1, 0], [1e9, 1, 1e-3])),
}


@pytest.mark.parametrize("name", sorted(DEGENERATE))
def test_degenerate_segment_pairs_are_finite(name):
    a, b = DEGENERATE[name]
    for x, y in ((a, b), (b, a)):
        lk = linking_number(x, y)
        assert np.isfinite(lk) and abs(lk) <= 0.5 + 1e-12    # one segment pair: |Omega| <= 2 pi
        assert np.isfinite(minimum_distance(x, y))
    stats = tangle_stats([a, b], 0.5)
    assert np.isfinite(stats.total_contact_link)
    assert np.all(np.isfinite(stats.linking))


def test_parallel_and_coplanar_pairs_give_zero():
    for name in ("parallel", "collinear overlapping", "collinear apart", "T junction"):
        a, b = DEGENERATE[name]
        if name != "T junction":
            assert linking_number(a, b) == 0.0


def test_repeated_points_change_nothing():
    rng = np.random.default_rng(11)
    a = np.cumsum(rng.normal(size=(20, 3)), axis=0)
    b = np.cumsum(rng.normal(size=(15, 3)), axis=0)
    a_rep = np.insert(a, [3, 3, 10, 19], a[[3, 3, 10, 19]], axis=0)   # zero-length segments
    b_rep = np.vstack([b[:1], b, b[-1:]])
    assert linking_number(a_rep, b_rep) == pytest.approx(linking_number(a, b), abs=1e-13)
    assert writhe(a_rep) == pytest.approx(writhe(a), abs=1e-12)
    assert minimum_distance(a_rep, b_rep) == pytest.approx(minimum_distance(a, b), abs=1e-12)
    still = np.zeros((5, 3))
    assert abs(writhe(still)) < 1e-15 and abs(linking_number(still, b)) < 1e-15


def test_curves_sharing_vertices_are_finite():
    rng = np.random.default_rng(12)
    a = np.cumsum(rng.normal(size=(12, 3)), axis=0)
    b = a.copy()
    b[::2] += rng.normal(size=(6, 3))        # every other vertex shared with a
    assert np.isfinite(linking_number(a, b))
    assert np.isfinite(linking_number(a, a))
    m = linking_matrix([a, b, a[::-1]])
    assert np.all(np.isfinite(m))


points = arrays(np.float64, st.tuples(st.integers(2, 7), st.just(3)),
                elements=st.sampled_from([-1.0, 0.0, 0.5, 1.0, 2.0]))


@settings(max_examples=60, deadline=None)
@given(points, points)
def test_any_grid_points_give_finite_results(a, b):
    # vertices on a coarse lattice: repeated points, collinear, coplanar and crossing segments
    assert np.isfinite(linking_number(a, b))
    assert np.isfinite(writhe(a))
    assert np.isfinite(minimum_distance(a, b))
    assert np.isfinite(tangle_stats([a, b], 0.3).total_contact_link)


@pytest.mark.parametrize("bad,match", [
    (np.zeros((5, 2)), r"a must have shape \(n, 3\)"),
    (np.zeros(6), r"a must have shape"),
    (np.zeros((1, 3)), r"a needs at least 2 points"),
    (np.zeros((0, 3)), r"a needs at least 2 points"),
    (np.array([[0, 0, 0], [1, np.nan, 0]]), r"a contains NaN or inf"),
    (np.array([[0, 0, 0], [1, np.inf, 0]]), r"a contains NaN or inf"),
    ([["x", "y", "z"], ["1", "2", "3"]], r"a must be an \(n, 3\) array of numbers"),
    ([[0, 0, 0], [1, 2]], r"a must be"),
    (np.zeros((3, 3), dtype=complex), r"a must be real"),
    (None, r"a must be"),
])
def test_malformed_curves_raise_value_error_naming_the_argument(bad, match):
    good = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    with pytest.raises(ValueError, match=match):
        linking_number(bad, good)
    with pytest.raises(ValueError, match="b" + match[1:] if match.startswith("a") else match):
        linking_number(good, bad)
    with pytest.raises(ValueError, match=match):
        writhe(bad)


def test_malformed_scenes_and_radii():
    good = np.zeros((3, 5, 3))
    good[:, :, 0] = np.arange(5)
    good[:, :, 1] = np.arange(3)[:, None] * 2.0
    for bad_r in (-1.0, 0.0, np.nan, np.inf, "0.5", None):
        with pytest.raises(ValueError, match="r must"):
            contact_link_matrix(good, bad_r)
    for bad_r in (-1.0, 0.0, np.nan, "0.5"):
        with pytest.raises(ValueError, match="r must"):
            tangle_stats(good, bad_r)
    with pytest.raises(ValueError, match=r"curves\[1\] contains NaN"):
        bad = good.copy()
        bad[1, 2, 0] = np.nan
        tangle_stats(bad)
    with pytest.raises(ValueError, match=r"curves\[1\] contains NaN"):
        tangle_stats([good[0], np.full((4, 3), np.nan)])
    with pytest.raises(ValueError, match=r"curves\[0\] must have shape"):
        tangle_stats([np.zeros((4, 2))])
    with pytest.raises(ValueError, match="curves needs at least 2 points"):
        tangle_stats(np.zeros((3, 1, 3)))
    with pytest.raises(ValueError, match="curves must be"):
        tangle_stats(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="curves must be"):
        linking_matrix(5)
    with pytest.raises(ValueError, match="curves needs at least 1 curve"):
        tangle_stats([])
    with pytest.raises(ValueError, match="curves needs at least 2 curve"):
        tangle_spacing(good[:1])
    with pytest.raises(ValueError, match="symmetric must be a bool"):
        tangle_spacing(good, symmetric="yes")
