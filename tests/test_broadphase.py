"""The broadphase shared by the simulator and the topology (wormenv.broadphase): identical to a
brute-force search, neighbours excluded, sane edge cases; ragged groups with a reach per point
(the topology's segments) and the curve-box sweep."""
from __future__ import annotations

import numpy as np
import pytest

from tests.sim.test_elastic import random_worms
from wormenv.broadphase import (box_gap_sq, close_pairs, curve_boxes, curves_near_others,
                                link_cutoff, link_pairs, vertex_pairs)


def brute_force(points, cutoff, exclude, box=None):
    """All pairs of an (N, m, 3) point array closer than cutoff, as a set of tuples; with a
    ``box``, distances are to the nearest image along the axes whose side is > 0."""
    n_worms, m = points.shape[:2]
    flat = points.reshape(-1, 3)
    periodic = np.zeros(3, bool) if box is None else box > 0
    found = set()
    for a in range(flat.shape[0]):
        r = flat[a + 1:] - flat[a]
        if periodic.any():
            r[:, periodic] -= box[periodic] * np.round(r[:, periodic] / box[periodic])
        for off in np.nonzero(np.linalg.norm(r, axis=1) < cutoff)[0]:
            b = a + 1 + off
            wa, ka, wb, kb = a // m, a % m, b // m, b % m
            if wa == wb and kb - ka <= exclude:
                continue
            found.add((wa, ka, wb, kb))
    return found


def as_set(pairs):
    rows = [tuple(int(v) for v in row) for row in pairs]
    assert len(rows) == len(set(rows)), "a pair is listed twice"
    return set(rows)


@pytest.mark.parametrize("seed", range(4))
def test_pairs_match_brute_force(seed):
    rng = np.random.default_rng(seed)
    # dense and tangled: strongly bent worms crammed into a small region, self-contact included
    x = random_worms(rng, n_worms=6, n_vertices=20, l0=1.0, bend=1.2, spacing=2.0)
    mid = 0.5 * (x[:, 1:] + x[:, :-1])
    for cutoff, cell, exclude in ((1.25, 0.0, 1), (2.5, 3.1, 1), (1.7, 1.0, 3)):
        got = link_pairs(x, cutoff, cell, exclude)
        assert got.dtype == np.int64 and got.shape[1] == 4
        assert as_set(got) == brute_force(mid, cutoff, exclude)
        got = vertex_pairs(x, cutoff, cell, exclude)
        assert as_set(got) == brute_force(x, cutoff, exclude)


def test_pairs_are_ordered_and_skip_neighbours():
    rng = np.random.default_rng(11)
    x = random_worms(rng, n_worms=5, n_vertices=30, l0=1.0, bend=1.5, spacing=1.5)
    pairs = link_pairs(x, 2.5, 0.0)
    assert len(pairs) > 0
    a = pairs[:, 0] * 1000 + pairs[:, 1]
    b = pairs[:, 2] * 1000 + pairs[:, 3]
    assert np.all(a < b)
    same = pairs[:, 0] == pairs[:, 2]
    assert np.any(same), "the crumpled worms should touch themselves"
    assert np.all(np.abs(pairs[same, 1] - pairs[same, 3]) >= 2)


def test_far_apart_worms_and_edge_cases():
    rng = np.random.default_rng(3)
    x = random_worms(rng, n_worms=4, n_vertices=10, spacing=1.0)
    x[2] += 1e7                     # one worm far away: the hash grid does not care
    mid = 0.5 * (x[:, 1:] + x[:, :-1])
    assert as_set(link_pairs(x, 2.0, 0.0)) == brute_force(mid, 2.0, 1)
    assert link_pairs(x, 0.0, 0.0).shape == (0, 4)
    assert vertex_pairs(x[:1, :2], 5.0, 0.0).shape == (0, 4)   # two vertices, neighbours
    # every point in one cell: still exact
    y = np.zeros((3, 4, 3)) + rng.normal(size=(3, 4, 3)) * 1e-3
    assert as_set(vertex_pairs(y, 1.0, 0.0)) == brute_force(y, 1.0, 1)


def test_link_cutoff_covers_segment_contact():
    assert link_cutoff(0.625, 1.0, "paper") == pytest.approx(1.25)
    assert link_cutoff(0.625, 1.0, "segment", skin=0.1) == pytest.approx(2.35)
    with pytest.raises(ValueError, match="model"):
        link_cutoff(0.625, 1.0, "bogus")


@pytest.mark.parametrize("seed", range(3))
def test_periodic_pairs_match_brute_force(seed):
    rng = np.random.default_rng(seed)
    box = np.array([9.0, 7.5, 0.0])                 # periodic in x and y, open in z
    # unwrapped worms that wander across the faces, several box lengths from the origin
    x = random_worms(rng, n_worms=5, n_vertices=20, l0=1.0, bend=1.0, spacing=10.0)
    mid = 0.5 * (x[:, 1:] + x[:, :-1])
    for cutoff, cell in ((1.5, 0.0), (2.5, 2.6)):
        got = link_pairs(x, cutoff, cell, 1, box=box)
        want = brute_force(mid, cutoff, 1, box)
        assert len(want) > 0
        assert as_set(got) == want
        assert as_set(vertex_pairs(x, cutoff, cell, 2, box=box)) == \
            brute_force(x, cutoff, 2, box)
    # shifting one worm by whole periods changes nothing
    y = x.copy()
    y[1] += [9.0 * 3, -7.5, 0.0]
    assert as_set(link_pairs(y, 2.5, 0.0, 1, box=box)) == \
        as_set(link_pairs(x, 2.5, 0.0, 1, box=box))
    # an open box is the plain search
    assert as_set(link_pairs(x, 2.5, 0.0, 1, box=np.zeros(3))) == \
        as_set(link_pairs(x, 2.5, 0.0, 1))


def test_periodic_box_must_hold_three_cells():
    x = np.zeros((2, 3, 3))
    x[1, :, 0] = 1.0
    with pytest.raises(ValueError, match="box"):
        link_pairs(x, 2.0, 0.0, 1, box=np.array([5.0, 10.0, 10.0]))


def brute_force_reach(points, offsets, cutoff, exclude, reach, box=None):
    """Rows (g_a, k_a, g_b, k_b) of ragged groups with |p_a - p_b| < cutoff + reach_a + reach_b."""
    group = np.repeat(np.arange(len(offsets) - 1), np.diff(offsets))
    found = set()
    for a in range(len(points)):
        for b in range(a + 1, len(points)):
            r = points[a] - points[b]
            if box is not None:
                on = box > 0
                r[on] -= box[on] * np.round(r[on] / box[on])
            ga, gb = group[a], group[b]
            ka, kb = a - offsets[ga], b - offsets[gb]
            if ga == gb and kb - ka <= exclude:
                continue
            if np.linalg.norm(r) < cutoff + reach[a] + reach[b]:
                found.add((ga, ka, gb, kb))
    return found


@pytest.mark.parametrize("seed", range(3))
def test_ragged_groups_with_reach_match_brute_force(seed):
    """The topology's use: curves of different lengths, each point a segment centre with its
    half length as reach, no pair within one curve (or with a periodic box, some)."""
    rng = np.random.default_rng(seed)
    sizes = rng.integers(1, 30, size=7)
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    points = rng.uniform(0.0, 12.0, size=(offsets[-1], 3))
    reach = rng.uniform(0.0, 0.8, size=offsets[-1])
    for cutoff, exclude, box in ((1.0, int(offsets[-1]), None), (0.6, 2, None),
                                 (0.7, 1, np.array([12.0, 0.0, 12.0]))):
        got = close_pairs(points, offsets, cutoff, 0.0, exclude,
                          np.zeros(3) if box is None else box, reach)
        want = brute_force_reach(points, offsets, cutoff, exclude, reach, box)
        assert len(want) > 0
        assert as_set(got) == want
    # an empty reach is a reach of zero everywhere, row for row
    got = close_pairs(points, offsets, 1.5, 0.0, 1, np.zeros(3), np.empty(0))
    same = close_pairs(points, offsets, 1.5, 0.0, 1, np.zeros(3), np.zeros(offsets[-1]))
    np.testing.assert_array_equal(got, same)
    assert as_set(got) == brute_force_reach(points, offsets, 1.5, 1, np.zeros(offsets[-1]))


def test_curves_near_others_is_the_brute_force_box_test():
    rng = np.random.default_rng(5)
    x = random_worms(rng, n_worms=12, n_vertices=8, l0=1.0, bend=0.8, spacing=9.0)
    flat = x.reshape(-1, 3)
    offsets = np.arange(13, dtype=np.int64) * 8
    box = curve_boxes(flat, offsets)
    np.testing.assert_array_equal(box[:, :3], x.min(axis=1))
    np.testing.assert_array_equal(box[:, 3:], x.max(axis=1))
    for cutoff in (0.5, 2.0, 6.0):
        near = curves_near_others(box, cutoff)
        want = [any(box_gap_sq(box, i, box, j) < cutoff ** 2 for j in range(12) if j != i)
                for i in range(12)]
        assert near.tolist() == want
        assert 0 < sum(want) < 12                   # some curves near another, some alone
