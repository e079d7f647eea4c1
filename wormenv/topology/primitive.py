"""Primitive path analysis of a tangle (supplement sec. 4.2; Everaers et al., Science 2004).

Every worm keeps its two end points and is pulled taut, while no two worms may pass through
each other: the result is the primitive path network, straight stretches joined at kinks where
one worm is wrapped around another. N_e is the number of kinks per worm and L_pp the mean
contour length of the primitive paths.

The relaxation is damped and noise free. Each iteration

1. moves every free vertex half way to the midpoint of its neighbours (a damped Jacobi step on
   the zero-rest-length spring energy sum |x_{i+1} - x_i|^2, whose minimum under the contact
   constraints is the shortest path with evenly spaced vertices: tension);
2. pushes apart every pair of segments of different worms closer than the contact distance
   d_c = 2 r, along the line between their closest points (`wormenv.geometry`'s, the
   simulator's: parallel segments take the middle of their overlap), the push shared by the
   four end vertices in proportion to the closest-point parameters (position-based contact, a
   few Gauss-Seidel sweeps; fixed vertices stay, and no vertex is pushed further than the
   overlap, which next to a fixed end would otherwise swing the free vertex arbitrarily far);
3. limits every vertex's move to ``step`` d_c and to 0.4 times the distance of every segment
   pair of different worms it belongs to. Two straight segments whose end points all move by
   less than half their distance cannot meet while they move, so no worm ever passes through
   another: the topology of the tangle is kept exactly, not just discouraged.

A worm may pass through itself (as in the standard analysis, intra-chain contacts are off),
so a worm's own knot is pulled tight and disappears. Segment pairs come from the broadphase the
simulator and the contact test share (`wormenv.broadphase`), listed with a margin that covers
the largest motion until the next rebuild (a Verlet list), so the cost grows with the number of
worms, not its square.

Nothing here imports the simulator.
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass

import numpy as np
from numba import njit

from wormenv import broadphase as bp
from wormenv._validate import check_int, check_positive, check_range
from wormenv.geometry import closest_parameters, segment_distance_sq_at
from wormenv.periodic import open_box
from wormenv.topology.curves import pack_curves
from wormenv.topology.stats import default_radius

_OK, _TOUCHING = 0, 1
_OMEGA = 0.5         # damped Jacobi: below 1, so that the zigzag mode decays too


@njit(cache=True)
def _segment_pairs(x, seg, worm, cutoff):
    """Pairs (p, q) of segments of different worms closer than ``cutoff`` (segment k starts at
    vertex seg[k]; the segments of one worm are consecutive in ``seg``), in the order of the
    contact sweeps.

    The pairs come from the broadphase shared with the simulator and the contact test
    (`wormenv.broadphase.close_pairs`, each segment a midpoint with its half length as reach)
    and pass the closest-point test of `wormenv.geometry`. The Gauss-Seidel pushes depend on
    their order (the 21-worm tangle's N_e moves by 0.2 under another order), so it is kept
    fixed as the sweep of a grid of cells of side cutoff + the longest segment from the lowest
    midpoint: by the first segment, then by the offset of the second one's cell (its own cell,
    then the 13 neighbours after it in x, y, z order), then by the second segment; each pair
    is oriented so that the second segment's cell is one of those.
    """
    n = seg.shape[0]
    mid = np.empty((n, 3))
    half = np.empty(n)
    longest = 0.0
    n_worms = 1
    for k in range(1, n):
        if worm[seg[k]] != worm[seg[k - 1]]:
            n_worms += 1
    groups = np.empty(n_worms + 1, dtype=np.int64)
    groups[0] = 0
    g = 0
    for k in range(n):
        if k > 0 and worm[seg[k]] != worm[seg[k - 1]]:
            g += 1
            groups[g] = k
        v = seg[k]
        length_sq = 0.0
        for d in range(3):
            mid[k, d] = 0.5 * (x[v, d] + x[v + 1, d])
            length_sq += (x[v + 1, d] - x[v, d]) ** 2
        half[k] = 0.5 * math.sqrt(length_sq)
        longest = max(longest, 2.0 * half[k])
    groups[n_worms] = n
    # exclude = n: no pair within one worm (a worm may pass through itself)
    rows = bp.close_pairs(mid, groups, cutoff, 0.0, np.int64(n), open_box(), half)
    # the sweep's cells: only their offsets matter, for the order
    size = cutoff + longest
    lo = np.empty(3)
    for d in range(3):
        lo[d] = mid[:, d].min()
    cell = np.empty((n, 3), dtype=np.int64)
    for k in range(n):
        for d in range(3):
            cell[k, d] = np.int64(min((mid[k, d] - lo[d]) / size, 2.0 ** 40))
    cutoff_sq = cutoff * cutoff
    first = np.empty(rows.shape[0], dtype=np.int64)
    second = np.empty(rows.shape[0], dtype=np.int64)
    key = np.empty(rows.shape[0], dtype=np.int64)
    count = 0
    for r in range(rows.shape[0]):
        k = groups[rows[r, 0]] + rows[r, 1]
        m = groups[rows[r, 2]] + rows[r, 3]
        # the offset's place in a 3 x 3 x 3 block, 13 at its centre; 14 ... 26 come after
        dx = cell[m, 0] - cell[k, 0]
        dy = cell[m, 1] - cell[k, 1]
        dz = cell[m, 2] - cell[k, 2]
        if abs(dx) > 1 or abs(dy) > 1 or abs(dz) > 1:
            continue                        # out of the sweep's reach (a rounding edge case)
        place = (dx + 1) * 9 + (dy + 1) * 3 + (dz + 1)
        if place < 13:
            k, m = m, k
            place = 26 - place
        if segment_distance_sq_at(x, seg[k], seg[m]) < cutoff_sq:
            first[count] = seg[k]
            second[count] = seg[m]
            key[count] = (k * 14 + place - 13) * n + m
            count += 1
    order = np.argsort(key[:count], kind="mergesort")
    p = np.empty(count, dtype=np.int64)
    q = np.empty(count, dtype=np.int64)
    for c in range(count):
        p[c] = first[order[c]]
        q[c] = second[order[c]]
    return p, q


@njit(cache=True)
def _push_apart(y, a, b, movable, contact, gap, weight, verts):
    """Move segments a and b of different worms (in y) apart to the contact distance, along
    the line between their closest points, each end vertex in proportion to its closest-point
    weight (position-based contact; fixed vertices stay)."""
    s, t = closest_parameters(y[a, 0] - y[b, 0], y[a, 1] - y[b, 1], y[a, 2] - y[b, 2],
                              y[a + 1, 0] - y[a, 0], y[a + 1, 1] - y[a, 1], y[a + 1, 2] - y[a, 2],
                              y[b + 1, 0] - y[b, 0], y[b + 1, 1] - y[b, 1], y[b + 1, 2] - y[b, 2])
    dist_sq = 0.0
    for d in range(3):
        gap[d] = (y[a, d] + s * (y[a + 1, d] - y[a, d])) - (y[b, d] + t * (y[b + 1, d] - y[b, d]))
        dist_sq += gap[d] * gap[d]
    dist = math.sqrt(dist_sq)
    if dist >= contact or dist <= 1e-12 * contact:
        return
    weight[0] = 1.0 - s
    weight[1] = s
    weight[2] = -(1.0 - t)          # the other segment is pushed the other way
    weight[3] = -t
    verts[0] = a
    verts[1] = a + 1
    verts[2] = b
    verts[3] = b + 1
    norm = 0.0
    for i in range(4):
        if movable[verts[i]]:
            norm += weight[i] * weight[i]
    if norm == 0.0:
        return
    lam = (contact - dist) / (norm * dist)
    for i in range(4):
        v = verts[i]
        if movable[v]:
            # no vertex moves further than the overlap: next to a fixed end (weight ~ 0 on
            # the free vertex) the exact push would swing the free vertex arbitrarily far
            share = min(lam * abs(weight[i]) * dist, contact - dist)
            sgn = 1.0 if weight[i] >= 0.0 else -1.0
            for d in range(3):
                y[v, d] += sgn * share * gap[d] / dist


@njit(cache=True)
def _relax(x, seg, worm, movable, contact, step, n_iter, tol, sweeps, skin):
    """``n_iter`` iterations of the primitive path relaxation on x (in place).

    Segment pairs closer than contact + skin are listed and the list is rebuilt once some
    vertex has moved skin / 2 since: a pair off the list is then still further apart than the
    contact distance. The listed distances at the start of the iteration limit the moves; the
    contact sweeps after the tension step see only the pairs that were near contact. Returns (iterations done, whether
    no vertex moved more than ``tol``, status, smallest distance seen); status _TOUCHING when
    two worms' segments (nearly) touch, where no move would be safe.
    """
    n_v = x.shape[0]
    y = np.empty_like(x)
    gap = np.empty(3)
    weight = np.empty(4)
    verts = np.empty(4, dtype=np.int64)
    limit = np.empty(n_v)
    anchor = x.copy()                 # positions when the pair list was built
    p, q = _segment_pairs(x, seg, worm, contact + skin)
    near = np.empty(p.shape[0], dtype=np.int64)
    smallest = np.inf
    for it in range(n_iter):
        moved = 0.0
        for v in range(n_v):
            dx = x[v, 0] - anchor[v, 0]
            dy = x[v, 1] - anchor[v, 1]
            dz = x[v, 2] - anchor[v, 2]
            moved = max(moved, dx * dx + dy * dy + dz * dz)
        if moved > 0.25 * skin * skin:
            p, q = _segment_pairs(x, seg, worm, contact + skin)
            near = np.empty(p.shape[0], dtype=np.int64)
            anchor[:] = x
        # each vertex may move at most 0.4 times the distance of any listed pair it is in
        # (pairs off the list are further apart than the contact distance)
        d_min = contact
        n_near = 0
        for v in range(n_v):
            limit[v] = step * contact
        for k in range(p.shape[0]):
            a = p[k]
            b = q[k]
            dist = math.sqrt(segment_distance_sq_at(x, a, b))
            d_min = min(d_min, dist)
            if dist < (1.0 + 2.0 * step) * contact:
                near[n_near] = k
                n_near += 1
            cap = 0.4 * dist
            limit[a] = min(limit[a], cap)
            limit[a + 1] = min(limit[a + 1], cap)
            limit[b] = min(limit[b], cap)
            limit[b + 1] = min(limit[b + 1], cap)
        smallest = min(smallest, d_min)
        if d_min < 1e-9 * contact:
            return it, False, _TOUCHING, smallest
        # tension: most of the way to the neighbours' midpoint
        for v in range(n_v):
            for d in range(3):
                y[v, d] = x[v, d]
            if movable[v]:
                for d in range(3):
                    y[v, d] += _OMEGA * (0.5 * (x[v - 1, d] + x[v + 1, d]) - x[v, d])
        # contact: Gauss-Seidel sweeps, each push applied at once, so that a segment pressed
        # from several sides is still pushed out (averaged pushes would cancel there)
        for _ in range(sweeps):
            for k in near[:n_near]:
                _push_apart(y, p[k], q[k], movable, contact, gap, weight, verts)
        # apply, each vertex's move limited so that no two worms can cross
        largest = 0.0
        for v in range(n_v):
            dx = y[v, 0] - x[v, 0]
            dy = y[v, 1] - x[v, 1]
            dz = y[v, 2] - x[v, 2]
            move = math.sqrt(dx * dx + dy * dy + dz * dz)
            scale = limit[v] / move if move > limit[v] else 1.0
            x[v, 0] += scale * dx
            x[v, 1] += scale * dy
            x[v, 2] += scale * dz
            largest = max(largest, min(move, limit[v]))
        if largest < tol:
            return it + 1, True, _OK, smallest
    return n_iter, False, _OK, smallest


@njit(cache=True)
def _turning_angles(x, offsets):
    """The turning angle at every interior vertex (0 at the ends and at repeated points)."""
    angle = np.zeros(x.shape[0])
    for w in range(offsets.shape[0] - 1):
        for v in range(offsets[w] + 1, offsets[w + 1] - 1):
            a = x[v] - x[v - 1]
            b = x[v + 1] - x[v]
            na = math.sqrt(a @ a)
            nb = math.sqrt(b @ b)
            if na > 0.0 and nb > 0.0:
                c = (a @ b) / (na * nb)
                angle[v] = math.acos(min(max(c, -1.0), 1.0))
    return angle


@dataclass(frozen=True)
class PrimitivePaths:
    """The primitive path network of a tangle.

    ``paths`` has the input's layout ((N, n, 3) array or a list of (n_i, 3) arrays);
    ``kinks[w]`` the vertex at the middle of each kink of worm w and ``kink_partners[w]`` the
    worm it is bent around there; ``n_kinks`` (N,) the kinks per worm; ``contour_lengths`` and
    ``initial_lengths`` (N,) the lengths after and before; ``entanglements`` the N x N count of
    kinks of worm i around worm j; ``converged`` whether the contour length had stopped changing; ``smallest_distance`` the closest two worms ever came (never 0: no worm
    passed through another).
    """

    paths: object
    kinks: tuple
    kink_partners: tuple
    n_kinks: np.ndarray
    contour_lengths: np.ndarray
    initial_lengths: np.ndarray
    entanglements: np.ndarray
    radius: float
    iterations: int
    converged: bool
    smallest_distance: float
    history: tuple = ()

    @property
    def mean_kinks(self) -> float:
        """N_e: the mean number of kinks per worm."""
        return float(np.mean(self.n_kinks))

    @property
    def mean_contour_length(self) -> float:
        """L_pp: the mean contour length of the primitive paths."""
        return float(np.mean(self.contour_lengths))


def _lengths(x, offsets) -> np.ndarray:
    seg = np.linalg.norm(np.diff(x, axis=0), axis=1)
    same = np.ones(len(seg), dtype=bool)
    same[offsets[1:-1] - 1] = False
    csum = np.concatenate([[0.0], np.cumsum(np.where(same, seg, 0.0))])
    return csum[offsets[1:] - 1] - csum[offsets[:-1]]


def _kinks(x, offsets, worm, contact, kink_angle):
    """Kinks: runs of bent vertices (turning > kink_angle / 10, gaps of one vertex bridged) that
    touch another worm and turn by at least ``kink_angle`` in all."""
    angle = _turning_angles(x, offsets)
    seg = np.array([v for w in range(len(offsets) - 1)
                    for v in range(offsets[w], offsets[w + 1] - 1)], dtype=np.int64)
    p, q = _segment_pairs(x, seg, worm, 1.05 * contact)
    near = [dict() for _ in range(len(x))]         # vertex -> {partner worm: distance}
    for a, b in zip(p, q):
        d = math.sqrt(segment_distance_sq_at(x, a, b))
        for u, other in ((a, worm[b]), (a + 1, worm[b]), (b, worm[a]), (b + 1, worm[a])):
            near[u][other] = min(near[u].get(other, np.inf), d)
    kinks, partners = [], []
    for w in range(len(offsets) - 1):
        lo, hi = offsets[w] + 1, offsets[w + 1] - 1
        bent = [v for v in range(lo, hi) if angle[v] > 0.1 * kink_angle]
        runs = []
        for v in bent:
            if runs and v - runs[-1][-1] <= 2:
                runs[-1].append(v)
            else:
                runs.append([v])
        mid, who = [], []
        for run in runs:
            touching = {}
            for v in range(run[0], run[-1] + 1):
                for other, d in near[v].items():
                    touching[other] = min(touching.get(other, np.inf), d)
            if not touching or sum(angle[v] for v in run) < kink_angle:
                continue
            mid.append(run[len(run) // 2] - offsets[w])
            who.append(min(touching, key=touching.get))
        kinks.append(np.array(mid, dtype=np.int64))
        partners.append(np.array(who, dtype=np.int64))
    return tuple(kinks), tuple(partners)


def primitive_paths(curves, radius: float | None = None, *, kink_angle: float = 0.2,
                    fixed=None, step: float = 0.1, tol: float = 1e-5, check_every: int = 1000,
                    max_iter: int = 50_000, sweeps: int = 4, record_every: int = 0,
                    progress: bool | None = None) -> PrimitivePaths:
    """The primitive path network of ``curves`` (a list of (n_i, 3) polylines or an (N, n, 3)
    array), worms of tube radius ``radius`` (default ``default_radius()`` = 1.25 h, mm).

    Each worm's end points stay fixed (and every vertex of the worms listed in ``fixed``) while
    the worms are pulled taut without passing through each other (module docstring). A kink is
    a stretch of a worm in contact with another (within 2 r) that turns by at least
    ``kink_angle`` rad in all. ``step`` caps each vertex's move per iteration, in units of the
    contact distance 2 r. The relaxation has converged when the mean total contour length over
    ``check_every`` iterations differs by less than ``tol`` (relative) from the previous such
    mean (vertices may still slide along a contact, and the contact push leaves a chatter of
    about 1e-5 in the length), or when nothing moves; it stops anyway after
    ``max_iter`` iterations (``converged`` says which). ``record_every`` > 0 keeps a copy of the
    paths every that many iterations in ``history``. A tqdm bar shows unless ``progress=False``.

    Raises ValueError when two worms touch (closer than 1e-9 of 2 r): the contraction cannot
    tell which side of each other they are on.
    """
    flat, offsets = pack_curves("curves", curves)
    radius = default_radius() if radius is None else check_positive("radius", radius)
    kink_angle = check_range("kink_angle", kink_angle, 0.0, np.pi, lo_open=True)
    step = check_range("step", step, 0.0, 0.4, lo_open=True)
    tol = check_positive("tol", tol)
    check_every = check_int("check_every", check_every, lo=1)
    max_iter = check_int("max_iter", max_iter, lo=1)
    sweeps = check_int("sweeps", sweeps, lo=1, hi=100)
    record_every = check_int("record_every", record_every, lo=0)
    n_worms = len(offsets) - 1
    worm = np.repeat(np.arange(n_worms), np.diff(offsets))
    movable = np.ones(len(flat), dtype=bool)
    movable[offsets[:-1]] = False
    movable[offsets[1:] - 1] = False
    for w in ([] if fixed is None else list(fixed)):
        w = check_int("fixed", w, lo=-n_worms, hi=n_worms - 1) % n_worms
        movable[offsets[w]:offsets[w + 1]] = False
    seg = np.concatenate([np.arange(offsets[w], offsets[w + 1] - 1) for w in range(n_worms)])
    seg = np.ascontiguousarray(seg, dtype=np.int64)
    contact = 2.0 * radius
    x = flat.copy()
    initial = _lengths(flat, offsets)

    from tqdm import tqdm

    # run in chunks; the mean total length over each window of check_every iterations is
    # compared with the previous window's (the contact leaves a chatter of ~1e-5 in the length)
    chunk = max(1, min(check_every // 10, record_every or check_every))
    history = [x.copy()] if record_every else []
    done, converged, smallest = 0, False, np.inf
    window, previous, since_check = [], None, 0
    show = progress if progress is not None else True
    with tqdm(total=max_iter, disable=not show, file=sys.stderr, desc="primitive paths",
              leave=False) as bar:
        while done < max_iter and not converged:
            n = min(chunk, max_iter - done)
            if record_every:
                n = min(n, record_every - done % record_every)
            it, still, status, low = _relax(x, seg, worm, movable, contact, step, n,
                                            1e-12 * contact, sweeps, 0.5 * contact)
            smallest = min(smallest, low)
            if status == _TOUCHING:
                raise ValueError(f"curves: two worms touch (closer than {1e-9 * contact:.3g}); "
                                 f"the primitive paths need them apart")
            done += it
            since_check += it
            bar.update(it)
            if record_every and done % record_every == 0:
                history.append(x.copy())
            window.append(float(_lengths(x, offsets).sum()))
            converged = still
            if since_check >= check_every:
                mean = float(np.mean(window))
                if previous is not None and abs(mean - previous) <= tol * mean:
                    converged = True
                previous, window, since_check = mean, [], 0
    kinks, partners = _kinks(x, offsets, worm, contact, kink_angle)
    n_kinks = np.array([len(k) for k in kinks], dtype=np.int64)
    ent = np.zeros((n_worms, n_worms), dtype=np.int64)
    for w, who in enumerate(partners):
        for other in who:
            ent[w, other] += 1
    if isinstance(curves, np.ndarray) and curves.ndim == 3:
        paths = x.reshape(curves.shape).copy()
        hist = tuple(h.reshape(curves.shape) for h in history)
    else:
        paths = [x[offsets[w]:offsets[w + 1]].copy() for w in range(n_worms)]
        hist = tuple([h[offsets[w]:offsets[w + 1]] for w in range(n_worms)] for h in history)
    return PrimitivePaths(paths=paths, kinks=kinks, kink_partners=partners, n_kinks=n_kinks,
                          contour_lengths=_lengths(x, offsets), initial_lengths=initial,
                          entanglements=ent, radius=radius, iterations=done,
                          converged=bool(converged), smallest_distance=float(smallest),
                          history=hist)
