"""Contact test (eq. 2), the broadphase against brute force, and the tangle measures (eqs. 3, 4,
19, sec. 4.1) on configurations whose answers are known."""
from __future__ import annotations

import itertools

import numpy as np
import pytest

from wormenv.topology import (contact_link_matrix, head_distances, linking_matrix,
                              linking_number, minimum_distance, pair_distances,
                              segment_distance_sq, tangle_spacing, tangle_stats, writhe)
from wormenv.topology.stats import default_radius


def sampled_distance(p0, p1, q0, q1, k=401):
    s = np.linspace(0.0, 1.0, k)[:, None]
    p = p0 + s * (p1 - p0)
    q = q0 + s * (q1 - q0)
    return np.sqrt(((p[:, None, :] - q[None, :, :]) ** 2).sum(-1)).min()


def test_segment_distance_matches_dense_sampling():
    rng = np.random.default_rng(20)
    cases = [rng.normal(size=(4, 3)) for _ in range(150)]
    base = rng.normal(size=(2, 3))
    d = base[1] - base[0]
    cases += [np.array([base[0], base[1], base[0] + [0, 1, 0], base[1] + [0, 1, 0]]),   # parallel
              np.array([base[0], base[1], base[1] + d, base[1] + 2 * d]),             # collinear
              np.array([base[0], base[0], base[1], base[1] + [1, 0, 0]]),             # point
              np.array([base[0], base[0], base[1], base[1]]),                         # two points
              np.array([[0, 0, 0], [1, 0, 0], [0.5, -1, 0], [0.5, 1, 0]], float)]     # crossing
    for p0, p1, q0, q1 in cases:
        exact = np.sqrt(segment_distance_sq(p0, p1, q0, q1))
        sampled = sampled_distance(p0, p1, q0, q1)
        # sampling can only overestimate, by at most half a sample step
        step = max(np.linalg.norm(p1 - p0), np.linalg.norm(q1 - q0)) / 400
        assert exact <= sampled + 1e-12
        assert sampled - exact <= step + 1e-12


def random_scene(rng, n_worms=25, n_vertices=30, box=12.0):
    starts = rng.uniform(-box / 2, box / 2, size=(n_worms, 1, 3))
    steps = rng.normal(size=(n_worms, n_vertices, 3))
    steps /= np.linalg.norm(steps, axis=-1, keepdims=True)
    return starts + np.cumsum(steps, axis=1) * 0.9


def brute_min_distances(curves):
    n = len(curves)
    out = np.full((n, n), np.inf)
    for i, j in itertools.combinations(range(n), 2):
        a, b = curves[i], curves[j]
        best = min(segment_distance_sq(a[s], a[s + 1], b[t], b[t + 1])
                   for s in range(len(a) - 1) for t in range(len(b) - 1))
        out[i, j] = out[j, i] = np.sqrt(best)
    return out


@pytest.fixture(scope="module")
def scene():
    rng = np.random.default_rng(21)
    curves = list(random_scene(rng))
    curves[3] = curves[3][:7]                     # curves of different lengths
    curves[5] = curves[5][:2]
    return curves, brute_min_distances(curves)


@pytest.mark.parametrize("r", [0.2, 0.625, 1.5])
def test_broadphase_finds_exactly_the_touching_pairs(scene, r):
    curves, dist = scene
    c = contact_link_matrix(curves, r)
    lk = linking_matrix(curves)
    touching = dist < 2 * r
    np.fill_diagonal(touching, False)
    expected = np.where(touching, np.abs(lk), 0.0)
    np.fill_diagonal(expected, 0.0)
    assert np.count_nonzero(touching) > 0 and np.count_nonzero(~touching) > len(curves)
    np.testing.assert_allclose(c, expected, atol=1e-14)
    pairs, d = pair_distances(curves, 2 * r)
    assert {tuple(p) for p in pairs} == set(zip(*np.nonzero(np.triu(touching))))
    np.testing.assert_allclose(d, dist[pairs[:, 0], pairs[:, 1]], atol=1e-12)
    assert minimum_distance(curves[0], curves[1]) == pytest.approx(dist[0, 1], abs=1e-12)


def test_contact_threshold_is_strict_at_twice_the_radius():
    # two straight worms crossing at right angles, 1.0 apart: touching iff 1.0 < 2r
    a = np.stack([np.linspace(-5, 5, 11), np.zeros(11), np.zeros(11)], axis=1)
    b = np.stack([np.zeros(11), np.linspace(-5, 5, 11), np.ones(11)], axis=1)
    lk = abs(linking_number(a, b))
    assert lk > 0.1
    assert contact_link_matrix([a, b], 0.5 + 1e-9)[0, 1] == pytest.approx(lk)
    assert contact_link_matrix([a, b], 0.5 - 1e-9)[0, 1] == 0.0


def ring(n, radius, centre, plane):
    t = np.linspace(0.0, 2.0 * np.pi, n + 1)
    u, v, z = radius * np.cos(t), radius * np.sin(t), np.zeros_like(t)
    xyz = {"xy": (u, v, z), "xz": (u, z, v)}[plane]
    return np.stack(xyz, axis=1) + np.asarray(centre, float)


def test_chain_of_rings_has_the_counted_measures():
    # four closed rings linked in a chain, plus two lone rings far away: C_{k,k+1} = 1
    chain = [ring(24, 1.0, (1.5 * k, 0.0, 0.0), "xy" if k % 2 == 0 else "xz") for k in range(4)]
    lone = [ring(24, 1.0, (40.0, 0.0, 0.0), "xy"), ring(24, 1.0, (0.0, 40.0, 0.0), "xz")]
    curves = chain + lone
    s = tangle_stats(curves, 0.45)                # 2r = 0.9: only chain neighbours touch
    expected = np.zeros((6, 6))
    for k in range(3):
        expected[k, k + 1] = expected[k + 1, k] = 1.0
    np.testing.assert_allclose(s.contact_link, expected, atol=1e-10)
    np.testing.assert_array_equal(s.adjacency, expected.astype(int))
    assert s.total_contact_link == pytest.approx(6 / 6, abs=1e-10)      # eq. 3
    assert s.mean_degree == 1.0                                         # eq. 4
    assert s.tangled_fraction == pytest.approx(4 / 6)                   # eq. 19 with 1/N
    assert sorted(s.clusters[0]) == [0, 1, 2, 3] and s.largest_cluster == 4
    assert sorted(len(c) for c in s.clusters) == [1, 1, 4]
    assert s.absolute_link_per_worm == pytest.approx(1.0, abs=1e-10)    # T_L, sec. 4.1
    assert s.writhe_per_worm == pytest.approx(0.0, abs=1e-12)           # plane rings
    assert s.absolute_writhe_per_worm == pytest.approx(0.0, abs=1e-12)
    # a bigger radius lets chain rings two apart touch; they are unlinked, so nothing changes
    assert tangle_stats(curves, 0.55).total_contact_link == pytest.approx(1.0, abs=1e-10)


def test_stats_agree_with_their_definitions_on_a_random_scene(scene):
    curves, dist = scene
    s = tangle_stats(curves, 0.625)
    n = len(curves)
    c = contact_link_matrix(curves, 0.625)
    np.testing.assert_allclose(s.contact_link, c, atol=1e-14)
    assert s.total_contact_link == pytest.approx(c.sum() / n)
    a = (c >= 0.5).astype(int)
    np.testing.assert_array_equal(s.adjacency, a)
    assert s.mean_degree == pytest.approx(a.sum() / n)
    # components by a plain flood fill, independently of scipy
    seen, sizes = set(), []
    for start in range(n):
        if start in seen:
            continue
        stack, size = [start], 0
        seen.add(start)
        while stack:
            k = stack.pop()
            size += 1
            for m in np.flatnonzero(a[k]):
                if m not in seen:
                    seen.add(m)
                    stack.append(m)
        sizes.append(size)
    assert sorted(sizes, reverse=True) == [len(cl) for cl in s.clusters]
    assert s.tangled_fraction == pytest.approx(sum(z for z in sizes if z >= 3) / n)
    lk = linking_matrix(curves)
    np.testing.assert_allclose(s.linking, lk, atol=1e-14)
    off = np.abs(lk) - np.diag(np.abs(np.diag(lk)))
    assert s.absolute_link_per_worm == pytest.approx(off.sum() / n)
    w = np.array([writhe(x) for x in curves])
    assert s.writhe_per_worm == pytest.approx(w.mean(), abs=1e-14)
    assert s.absolute_writhe_per_worm == pytest.approx(np.abs(w).mean(), abs=1e-14)
    assert s.absolute_link_per_worm >= s.total_contact_link          # T_L > T_c (sec. 4.1)


def test_stats_of_an_array_equal_those_of_a_list_and_ignore_later_edits():
    rng = np.random.default_rng(22)
    worms = random_scene(rng, 12, 42, box=8.0)
    s_arr = tangle_stats(worms)
    s_list = tangle_stats(list(worms))
    assert s_arr.radius == default_radius() == pytest.approx(0.625)
    np.testing.assert_array_equal(s_arr.contact_link, s_list.contact_link)
    before = tangle_stats(worms).writhe_per_worm
    lazy = tangle_stats(worms)
    worms[:] = 0.0                               # the caller reuses its buffer
    assert lazy.writhe_per_worm == before
    assert s_arr.as_dict()["total_contact_link"] == s_arr.total_contact_link
    assert "T_c=" in repr(s_arr)


def test_tangle_spacing_by_hand():
    # worm 0 along x, head at x = 10; worm 1 parallel 2 above, shifted so that worm 0's head
    # sits over the middle of one of worm 1's long segments, worm 1's head 3 past worm 0's end
    w0 = np.stack([np.linspace(0, 10, 11), np.zeros(11), np.zeros(11)], axis=1)
    w1 = np.array([[5.0, 2.0, 0.0], [13.0, 2.0, 0.0]])
    np.testing.assert_allclose(head_distances([w0, w1]), [2.0, np.hypot(3.0, 2.0)])
    np.testing.assert_allclose(head_distances([w0, w1], tails=True), [np.hypot(5.0, 2.0), 2.0])
    assert tangle_spacing([w0, w1]) == pytest.approx((2.0 + np.hypot(3, 2)) / 2)     # eq. 17
    assert tangle_spacing([w0, w1], symmetric=True) == pytest.approx(
        (2.0 + np.hypot(3, 2) + np.hypot(5, 2) + 2.0) / 4)


def test_tangle_spacing_matches_brute_force(scene):
    curves, _ = scene
    heads = []
    for i, c in enumerate(curves):
        best = np.inf
        for j, other in enumerate(curves):
            if j != i:
                for t in range(len(other) - 1):
                    best = min(best, segment_distance_sq(c[-1], c[-1], other[t], other[t + 1]))
        heads.append(np.sqrt(best))
    assert tangle_spacing(curves) == pytest.approx(np.mean(heads), abs=1e-12)


def test_broadphase_handles_far_apart_groups_and_huge_coordinates():
    # two linked rings near the origin, two more 1e9 away, one lone ring 1e15 away: the hashed
    # grid's cells span a huge range and clip, and must still find exactly the touching pairs
    def pair(centre):
        return [ring(16, 1.0, centre, "xy"), ring(16, 1.0, np.add(centre, (1.0, 0.0, 0.0)), "xz")]
    curves = pair((0.0, 0.0, 0.0)) + pair((1e9, -1e9, 3e9)) + [ring(16, 1.0, (1e15, 0, 0), "xy")]
    s = tangle_stats(curves, 0.6)                # the linked rings are 0.96 apart
    assert {tuple(p) for p in s.touching} == {(0, 1), (2, 3)}
    assert s.contact_link[0, 1] == pytest.approx(1.0, abs=1e-9)
    assert s.contact_link[2, 3] == pytest.approx(1.0, abs=1e-6)     # rounding at 1e9 offsets
    assert s.total_contact_link == pytest.approx(4 / 5, abs=1e-6)
    assert np.isfinite(tangle_spacing(curves))
