"""The broadphase, below the simulator and the topology: which pairs of points are close enough
to need an exact test.

Both sides ask the same question of the same kind of data: which pieces of worm (link
midpoints, vertices, segments seen as a centre and a half length) lie within a cutoff of each
other. One cell list answers it for both:

- ``wormenv.sim.neighbours`` builds the simulator's Verlet lists with :func:`link_pairs` and
  :func:`vertex_pairs` (worms of equal length, optional periodic box);
- ``wormenv.topology.contact`` finds the touching curves of eq. 2 with :func:`close_pairs` over
  the segments (or vertices, or link midpoints) of curves of any lengths, each segment given
  its half length as ``reach``; ``wormenv.topology.primitive`` lists the segment pairs of its
  contraction the same way.

:func:`close_pairs` bins the points into cubic cells of side >= the largest distance it may
list, so that every listed pair lies in the same or in adjacent cells. Cells are found through a
hash table sized from the number of points (not from the extent of the scene), so the cost is
linear in the number of points however far apart the worms drift, and no all-pairs distance
matrix is ever formed.

Points come in groups (worms, curves): rows ``offsets[g]`` .. ``offsets[g + 1] - 1`` of
``points`` belong to group g. Pair lists follow docs/sim_api.md: int64 ``(M, 4)`` rows
``[group_a, index_a, group_b, index_b]`` with ``(group_a, index_a) < (group_b, index_b)``;
pairs within one group whose indices differ by ``exclude`` or less (1 by default: neighbouring
links / vertices) are never listed. The order of the rows is a deterministic function of the
points (not sorted); the simulator's forces add up in that order.

Which cutoff to pass to :func:`link_pairs`: for the ``paper`` link model, whose test is the
midpoint distance, ``2 h_eff`` plus any Verlet skin; for the ``segment`` model two links can
touch while their midpoints are up to ``2 h_eff + (|e_i| + |e_j|) / 2`` apart, so pass
``2 h_eff + max |e|`` plus the skin (:func:`link_cutoff` does this sum).

Periodic boxes: pass ``box`` (``wormenv.periodic``) and differences are wrapped to the minimum
image along the axes whose side is positive, as in the simulator's contact and friction kernels.

Also here, for the unbounded nearest-point searches of the topology (``minimum_distance``, the
tangle spacing), where no cutoff is known in advance: bounding boxes of whole curves
(:func:`curve_boxes`, swept along x by :func:`curves_near_others`) and of chunks of
:data:`CHUNK` consecutive segments (:func:`chunk_boxes`), pruned with :func:`box_gap_sq`.

Work arrays are allocated per call (``np.empty``, about a microsecond in all), so callers keep
no buffers.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from wormenv.periodic import open_box, wrap

# Multipliers of the spatial hash (Teschner et al. 2003); any odd constants would do.
_P1 = 73856093
_P2 = 19349663
_P3 = 83492791


def link_cutoff(h_eff: float, edge_length: float, model: str = "paper", skin: float = 0.0) -> float:
    """The midpoint cutoff for :func:`link_pairs` that catches every link pair in contact.

    ``model="paper"``: 2 h_eff + skin; ``model="segment"``: 2 h_eff + edge_length + skin, where
    ``edge_length`` is the longest current edge (closest points can sit at the link ends).
    """
    if model == "paper":
        return 2.0 * h_eff + skin
    if model == "segment":
        return 2.0 * h_eff + edge_length + skin
    raise ValueError(f"model must be 'paper' or 'segment', got {model!r}")


# A cell is packed into one int64 key of three 21-bit coordinates; coordinates are clipped so
# that a runaway point cannot overflow it (it only lands in a far, shared cell).
_BITS = 21
_LOW = (1 << _BITS) - 1
_CLIP = (1 << _BITS) - 3


@njit(cache=True)
def _key(ix, iy, iz):
    return ix | (iy << _BITS) | (iz << (2 * _BITS))


@njit(cache=True)
def _hash(key, mask):
    ix = key & _LOW
    iy = (key >> _BITS) & _LOW
    iz = key >> (2 * _BITS)
    return ((ix * _P1) ^ (iy * _P2) ^ (iz * _P3)) & mask


@njit(cache=True)
def close_pairs(points, offsets, cutoff, cell_size, exclude, box, reach):
    """Pairs of rows of ``points`` closer than ``cutoff + reach[a] + reach[b]``: int64 (M, 4)
    rows ``[group_a, index_a, group_b, index_b]`` (module docstring).

    ``points`` (m, 3) float64; ``offsets`` (G + 1,) int64 with ``offsets[G] == m``: the groups.
    ``reach`` (m,) per-point radii (a segment's half length: two segments within ``cutoff`` of
    each other have their midpoints within cutoff + both half lengths), or an empty array for
    zero. Cells have side max(``cell_size``, cutoff + 2 max reach). Pairs of one group with
    ``index_b - index_a <= exclude`` are skipped (``exclude`` >= the longest group: no pair
    within a group). ``box[c] > 0`` makes axis c periodic with that period (minimum-image
    distances; each periodic side at least 3 times the largest listed distance, else ValueError).
    """
    m = points.shape[0]
    if m < 2 or not cutoff > 0.0:
        return np.empty((0, 4), dtype=np.int64)
    has_reach = reach.shape[0] > 0
    widest = 0.0
    if has_reach:
        for a in range(m):
            widest = max(widest, reach[a])
    span = cutoff + 2.0 * widest            # the largest distance a listed pair can have
    cs = max(cell_size, span)
    # per axis: cell size, origin and (periodic axes) number of cells
    size = np.empty(3)
    origin = np.empty(3)
    n_cells = np.zeros(3, dtype=np.int64)
    for c in range(3):
        if box[c] > 0.0:
            n_cells[c] = np.int64(box[c] / cs)
            if n_cells[c] < 3:
                # a large cell_size request yields to the side; the span cannot
                n_cells[c] = np.int64(box[c] / span)
            if n_cells[c] < 3:
                raise ValueError("box: a periodic side must be at least 3 times the cutoff")
            size[c] = box[c] / n_cells[c]
            origin[c] = 0.0
        else:
            size[c] = cs
            lo = points[0, c]
            for a in range(1, m):
                lo = min(lo, points[a, c])
            # one cell of margin keeps every neighbour coordinate >= 0
            origin[c] = lo - cs
    owner = np.empty(m, dtype=np.int64)
    for g in range(offsets.shape[0] - 1):
        for a in range(offsets[g], offsets[g + 1]):
            owner[a] = g
    table = 1
    while table < 4 * m:
        table *= 2
    mask = table - 1
    keys = np.empty(m, dtype=np.int64)
    bucket = np.empty(m, dtype=np.int64)
    start = np.zeros(table + 1, dtype=np.int64)
    cell = np.empty(3, dtype=np.int64)
    for a in range(m):
        for c in range(3):
            u = points[a, c] - origin[c]
            if n_cells[c] > 0:
                u -= box[c] * math.floor(u / box[c])
                cell[c] = min(np.int64(u / size[c]), n_cells[c] - 1)
            else:
                # min(): a runaway point must not overflow the integer cell index
                cell[c] = np.int64(min(u / size[c], _CLIP))
        keys[a] = _key(cell[0], cell[1], cell[2])
        bucket[a] = _hash(keys[a], mask)
        start[bucket[a] + 1] += 1
    for b in range(table):
        start[b + 1] += start[b]
    # Counting sort by bucket: points of one cell become contiguous in memory.
    fill = start[:table].copy()
    s_id = np.empty(m, dtype=np.int64)
    s_key = np.empty(m, dtype=np.int64)
    s_pt = np.empty((m, 3))
    s_reach = np.empty(m if has_reach else 0)
    for a in range(m):
        slot = fill[bucket[a]]
        fill[bucket[a]] += 1
        s_id[slot] = a
        s_key[slot] = keys[a]
        s_pt[slot, 0] = points[a, 0]
        s_pt[slot, 1] = points[a, 1]
        s_pt[slot, 2] = points[a, 2]
        if has_reach:
            s_reach[slot] = reach[a]

    # Within a bucket, order by cell key so that every occupied cell is one contiguous run of
    # slots (collisions put a few cells in one bucket; buckets hold a handful of points).
    for hsh in range(table):
        for sa in range(start[hsh] + 1, start[hsh + 1]):
            sb = sa
            while sb > start[hsh] and s_key[sb - 1] > s_key[sb]:
                _swap(s_id, s_key, s_pt, s_reach, sb - 1, sb)
                sb -= 1

    cut2 = cutoff * cutoff
    capacity = 8 * m
    out = np.empty((capacity, 4), dtype=np.int64)
    count = 0
    c0 = 0
    while c0 < m:
        key_a = s_key[c0]
        c1 = c0 + 1
        while c1 < m and s_key[c1] == key_a:
            c1 += 1
        # Half stencil: the own cell and the 13 cells "after" it, so that each pair of cells,
        # and each pair of points, is visited once.
        for nb in range(13, 27):
            if nb == 13:
                b0 = c0
                b1 = c1
            else:
                nbx = (key_a & _LOW) + nb % 3 - 1
                nby = ((key_a >> _BITS) & _LOW) + (nb // 3) % 3 - 1
                nbz = (key_a >> (2 * _BITS)) + nb // 9 - 1
                if n_cells[0] > 0:
                    nbx = (nbx + n_cells[0]) % n_cells[0]
                if n_cells[1] > 0:
                    nby = (nby + n_cells[1]) % n_cells[1]
                if n_cells[2] > 0:
                    nbz = (nbz + n_cells[2]) % n_cells[2]
                key_b = _key(nbx, nby, nbz)
                hsh = _hash(key_b, mask)
                b0 = start[hsh]
                end = start[hsh + 1]
                while b0 < end and s_key[b0] != key_b:
                    b0 += 1
                b1 = b0
                while b1 < end and s_key[b1] == key_b:
                    b1 += 1
                if b0 == b1:
                    continue
            for sa in range(c0, c1):
                p0 = s_pt[sa, 0]
                p1 = s_pt[sa, 1]
                p2 = s_pt[sa, 2]
                a = s_id[sa]
                first = sa + 1 if nb == 13 else b0
                for sb in range(first, b1):
                    r0 = wrap(p0 - s_pt[sb, 0], box[0])
                    r1 = wrap(p1 - s_pt[sb, 1], box[1])
                    r2 = wrap(p2 - s_pt[sb, 2], box[2])
                    d2 = r0 * r0 + r1 * r1 + r2 * r2
                    if has_reach:
                        # (a + b) is symmetric in the two points: the test does not depend
                        # on which of them the loop met first
                        limit = cutoff + (s_reach[sa] + s_reach[sb])
                        if d2 >= limit * limit:
                            continue
                    elif d2 >= cut2:
                        continue
                    b = s_id[sb]
                    lo = min(a, b)
                    hi = max(a, b)
                    wa = owner[lo]
                    ka = lo - offsets[wa]
                    wb = owner[hi]
                    kb = hi - offsets[wb]
                    if wa == wb and kb - ka <= exclude:
                        continue
                    if count == capacity:
                        capacity *= 2
                        grown = np.empty((capacity, 4), dtype=np.int64)
                        grown[:count] = out[:count]
                        out = grown
                    out[count, 0] = wa
                    out[count, 1] = ka
                    out[count, 2] = wb
                    out[count, 3] = kb
                    count += 1
        c0 = c1
    return out[:count]


@njit(cache=True)
def _swap(s_id, s_key, s_pt, s_reach, i, j):
    s_id[i], s_id[j] = s_id[j], s_id[i]
    s_key[i], s_key[j] = s_key[j], s_key[i]
    for c in range(3):
        s_pt[i, c], s_pt[j, c] = s_pt[j, c], s_pt[i, c]
    if s_reach.shape[0] > 0:
        s_reach[i], s_reach[j] = s_reach[j], s_reach[i]


@njit(cache=True)
def _equal_groups(n_groups, per_group):
    offsets = np.empty(n_groups + 1, dtype=np.int64)
    for g in range(n_groups + 1):
        offsets[g] = g * per_group
    return offsets


@njit(cache=True)
def _midpoints(x):
    n_worms, n_edges = x.shape[0], x.shape[1] - 1
    mid = np.empty((n_worms * n_edges, 3))
    for w in range(n_worms):
        for k in range(n_edges):
            for c in range(3):
                mid[w * n_edges + k, c] = 0.5 * (x[w, k, c] + x[w, k + 1, c])
    return mid


@njit(cache=True)
def link_pairs(x, cutoff, cell_size, exclude=1, box=None):
    """Link pairs of the worms ``x`` (N, n, 3) whose midpoints are closer than ``cutoff`` (mm);
    see the module docstring.

    ``cell_size`` <= ``cutoff`` (0 for instance) means cells of side ``cutoff``. Links ``i``, ``j``
    of one worm with ``|i - j| <= exclude`` are skipped. ``box``: a periodic box
    (``wormenv.periodic``; every periodic side at least 3 ``cutoff``, else ValueError), None
    for open space.
    """
    return close_pairs(_midpoints(x), _equal_groups(x.shape[0], x.shape[1] - 1),
                       np.float64(cutoff), np.float64(cell_size), np.int64(exclude),
                       open_box() if box is None else box, np.empty(0))


@njit(cache=True)
def vertex_pairs(x, cutoff, cell_size, exclude=1, box=None):
    """Vertex pairs of the worms ``x`` (N, n, 3) closer than ``cutoff`` (mm), vertices of one
    worm within ``exclude`` skipped; ``box`` as in :func:`link_pairs`."""
    n_worms, n_vertices = x.shape[0], x.shape[1]
    pts = np.ascontiguousarray(x).reshape(n_worms * n_vertices, 3)
    return close_pairs(pts, _equal_groups(n_worms, n_vertices), np.float64(cutoff),
                       np.float64(cell_size), np.int64(exclude),
                       open_box() if box is None else box, np.empty(0))


# ------------------------------------------------------------- bounding boxes (topology)
#: Segments per chunk box: about sqrt(41), so that both levels of a nearest-point search cost
#: alike on worms of 41 edges.
CHUNK = 8


@njit(cache=True)
def curve_boxes(flat, offsets):
    """(N, 6) bounding boxes (lo xyz, hi xyz) of the packed curves (curve k: vertices
    ``offsets[k]`` .. ``offsets[k + 1] - 1`` of ``flat``)."""
    n = offsets.shape[0] - 1
    box = np.empty((n, 6))
    for k in range(n):
        for d in range(3):
            box[k, d] = flat[offsets[k], d]
            box[k, d + 3] = flat[offsets[k], d]
        for v in range(offsets[k] + 1, offsets[k + 1]):
            for d in range(3):
                box[k, d] = min(box[k, d], flat[v, d])
                box[k, d + 3] = max(box[k, d + 3], flat[v, d])
    return box


@njit(cache=True)
def box_gap_sq(p, i, q, j):
    """Squared distance between boxes p[i] and q[j] (rows: lo xyz, hi xyz); 0 if they overlap."""
    g = 0.0
    for d in range(3):
        gap = max(p[i, d] - q[j, d + 3], q[j, d] - p[i, d + 3], 0.0)
        g += gap * gap
    return g


@njit(cache=True)
def curves_near_others(box, cutoff):
    """(N,) flags: which boxes come within ``cutoff`` of another box (sort-and-sweep along x;
    no N x N work where the boxes are apart). Only the points of flagged curves can be in a
    pair closer than ``cutoff``."""
    n = box.shape[0]
    near = np.zeros(n, dtype=np.bool_)
    order = np.argsort(box[:, 0], kind="mergesort")
    cutoff_sq = cutoff * cutoff
    for oi in range(n):
        i = order[oi]
        for oj in range(oi + 1, n):
            j = order[oj]
            if box[j, 0] - box[i, 3] >= cutoff:
                break                               # every later box starts further along x
            if box_gap_sq(box, i, box, j) < cutoff_sq:
                near[i] = True
                near[j] = True
    return near


@njit(cache=True)
def chunk_boxes(flat, offsets):
    """Boxes (lo xyz, hi xyz) over chunks of :data:`CHUNK` consecutive segments of each curve,
    and each curve's first chunk index (curve k owns chunks chunk_start[k] .. chunk_start[k+1]-1;
    chunk c of curve k holds segments ``offsets[k] + c CHUNK`` up to the curve's end)."""
    n = offsets.shape[0] - 1
    chunk_start = np.empty(n + 1, dtype=np.int64)
    chunk_start[0] = 0
    for k in range(n):
        n_seg = offsets[k + 1] - offsets[k] - 1
        chunk_start[k + 1] = chunk_start[k] + (n_seg + CHUNK - 1) // CHUNK
    chunk_box = np.empty((chunk_start[n], 6))
    for k in range(n):
        v0 = offsets[k]
        last = offsets[k + 1] - 1                   # the curve's last vertex
        for c in range(chunk_start[k + 1] - chunk_start[k]):
            lo = v0 + c * CHUNK
            hi = min(lo + CHUNK, last)              # last vertex of the chunk's segments
            row = chunk_start[k] + c
            for d in range(3):
                chunk_box[row, d] = flat[lo, d]
                chunk_box[row, d + 3] = flat[lo, d]
            for v in range(lo + 1, hi + 1):
                for d in range(3):
                    chunk_box[row, d] = min(chunk_box[row, d], flat[v, d])
                    chunk_box[row, d + 3] = max(chunk_box[row, d + 3], flat[v, d])
    return chunk_box, chunk_start
