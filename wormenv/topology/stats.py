"""Tangle measures of N curves: T_c, <d>, T_f, clusters (sec. 2.1.3, 3) and T_L, T_sW, T_W (4.1).

``tangle_stats`` computes the contact part eagerly (broadphase, then Lk only for touching
pairs: that is all T_c, <d>, T_f and the clusters need) and the parts that need every pair's Lk
or every curve's writhe lazily, on first access, so that a controller calling it every step
pays only for what it reads.
"""
from __future__ import annotations

from functools import cached_property

import numpy as np
from numba import njit, prange
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

from wormenv._validate import as_real_array, check_int, check_positive
from wormenv.params import WormParams
from wormenv.topology.contact import (DISTANCES, check_distance, close_curve_pairs,
                                      contact_link_from_pairs, touching_pairs)
from wormenv.topology.curves import pack_curves
from wormenv.topology.linking import _link_pairs

#: C_ij at or above this is an edge of the tangle graph (A_ij = 1).
ADJACENCY_THRESHOLD = 0.5
#: Components of the tangle graph with at least this many worms count as tangled (eq. 19).
TANGLED_CLUSTER_SIZE = 3


_DEFAULT_RADIUS = WormParams().link_contact_radius


def default_radius() -> float:
    """Tube radius r for worms: h_eff = 1.25 h of the link-link contact (0.625 mm)."""
    return _DEFAULT_RADIUS


def tangle_graph_components(n: int, edges: np.ndarray) -> np.ndarray:
    """Component label of each of n nodes of the undirected graph with the (E, 2) ``edges``."""
    if len(edges) == 0:
        return np.arange(n)
    rows = edges[:, 0]
    indptr = np.zeros(n + 1, dtype=np.int32)
    np.cumsum(np.bincount(rows, minlength=n), out=indptr[1:])
    order = np.argsort(rows, kind="stable")
    graph = csr_matrix((np.ones(len(edges)), edges[order, 1].astype(np.int32), indptr),
                       shape=(n, n))
    return connected_components(graph, directed=False)[1]


class TangleStats:
    """The tangle measures of one configuration of N curves at tube radius r, with the contact
    test ``distance`` ("segment", "vertex" or "midpoint"; wormenv.topology.contact).

    Eager: ``contact_link`` (C, eq. 2), ``adjacency`` (A), ``total_contact_link`` (T_c,
    eq. 3), ``mean_degree`` (<d>, eq. 4), ``tangled_fraction`` (T_f, eq. 19 with its 1/N),
    ``labels`` (component of each worm in the tangle graph), ``touching`` (the (P, 2) pairs
    whose tubes touch) and ``touching_links`` (their Lk).
    Lazy: ``clusters`` (the components, largest first), ``linking`` (every Lk, writhe on the
    diagonal), ``absolute_link_per_worm`` (T_L),
    ``writhe`` (per curve), ``writhe_per_worm`` (T_sW) and ``absolute_writhe_per_worm`` (T_W).
    """

    def __init__(self, flat: np.ndarray, offsets: np.ndarray, radius: float,
                 distance: str = "segment"):
        self._flat = flat
        self._offsets = offsets
        self.radius = radius
        self.distance = DISTANCES[check_distance(distance)]
        self.n_worms = n = len(offsets) - 1
        self.touching = touching_pairs(flat, offsets, radius, self.distance)
        self.touching_links = np.empty(len(self.touching))
        _link_pairs(flat, offsets, self.touching, self.touching_links)
        self.contact_link = contact_link_from_pairs(n, self.touching, self.touching_links)
        self.adjacency = (self.contact_link >= ADJACENCY_THRESHOLD).astype(np.int8)
        self.total_contact_link = float(self.contact_link.sum() / n)
        self.mean_degree = float(self.adjacency.sum() / n)
        edges = self.touching[np.abs(self.touching_links) >= ADJACENCY_THRESHOLD]
        self.labels = tangle_graph_components(n, edges)
        self._sizes = np.bincount(self.labels)
        self.tangled_fraction = float(
            self._sizes[self._sizes >= TANGLED_CLUSTER_SIZE].sum() / n)

    @cached_property
    def clusters(self) -> list[np.ndarray]:
        """The tangle graph's connected components (worm indices), largest first."""
        by_label = np.argsort(self.labels, kind="stable")
        groups = np.split(by_label, np.cumsum(self._sizes)[:-1])
        order = np.argsort(-self._sizes, kind="stable")
        return [groups[c] for c in order]

    @cached_property
    def linking(self) -> np.ndarray:
        """N x N: Lk_ij off the diagonal, Wr_i on it (every pair, not only touching ones)."""
        n = self.n_worms
        iu, ju = np.triu_indices(n)
        pairs = np.ascontiguousarray(np.stack([iu, ju], axis=1), dtype=np.int64)
        values = np.empty(len(pairs))
        _link_pairs(self._flat, self._offsets, pairs, values)
        lk = np.zeros((n, n))
        lk[iu, ju] = values
        lk[ju, iu] = values
        return lk

    @cached_property
    def writhe(self) -> np.ndarray:
        """Wr of each curve (sec. 4.1)."""
        if "linking" in self.__dict__:
            return np.diag(self.linking).copy()
        n = self.n_worms
        pairs = np.repeat(np.arange(n, dtype=np.int64)[:, None], 2, axis=1)
        values = np.empty(n)
        _link_pairs(self._flat, self._offsets, pairs, values)
        return values

    @property
    def absolute_link_per_worm(self) -> float:
        """T_L = (1/N) sum_{i != j} |Lk_ij| (sec. 4.1)."""
        lk = np.abs(self.linking)
        return float((lk.sum() - np.trace(lk)) / self.n_worms)

    @property
    def writhe_per_worm(self) -> float:
        """T_sW = (1/N) sum_i Wr_i (signed)."""
        return float(self.writhe.mean())

    @property
    def absolute_writhe_per_worm(self) -> float:
        """T_W = (1/N) sum_i |Wr_i|."""
        return float(np.abs(self.writhe).mean())

    @property
    def largest_cluster(self) -> int:
        """Size of the largest connected component of the tangle graph."""
        return int(self._sizes.max())

    def as_dict(self, *, full: bool = False) -> dict:
        """The scalar measures (with ``full`` also T_L, T_sW, T_W, which cost every pair's Lk)."""
        out = {"n_worms": self.n_worms, "radius": self.radius, "distance": self.distance,
               "total_contact_link": self.total_contact_link, "mean_degree": self.mean_degree,
               "tangled_fraction": self.tangled_fraction, "largest_cluster": self.largest_cluster,
               "touching_pairs": int(len(self.touching))}
        if full:
            out.update(absolute_link_per_worm=self.absolute_link_per_worm,
                       writhe_per_worm=self.writhe_per_worm,
                       absolute_writhe_per_worm=self.absolute_writhe_per_worm)
        return out

    def __repr__(self) -> str:
        return (f"TangleStats(N={self.n_worms}, r={self.radius:g}, {self.distance} distance, "
                f"T_c={self.total_contact_link:.4g}, "
                f"<d>={self.mean_degree:.4g}, T_f={self.tangled_fraction:.4g}, "
                f"largest cluster={self.largest_cluster})")


def tangle_stats(curves, r: float | None = None, *, distance: str = "segment") -> TangleStats:
    """Tangle measures of N curves (a list of (n_i, 3) arrays or one (N, n, 3) array) at tube
    radius r (default: ``default_radius()``, 1.25 h = 0.625 mm for worms).

    ``distance`` is the contact test inside C (eq. 2): "segment" (default: the continuous
    polylines), "vertex" (vertex-vertex, as the authors' T_c = 4.8 of Fig. S9C) or "midpoint"
    (link midpoints).

    >>> import numpy as np
    >>> worms = np.zeros((3, 42, 3))
    >>> worms[:, :, 0] = np.arange(42)
    >>> worms[:, :, 1] = [[0], [3], [6]]
    >>> tangle_stats(worms).total_contact_link
    0.0
    """
    mode = check_distance(distance)
    r = default_radius() if r is None else check_positive("r", r)
    flat, offsets = pack_curves("curves", curves)
    return TangleStats(flat, offsets, r, DISTANCES[mode])


#: T_c^e averages over alpha t > 200 (eq. 18) ...
EQUILIBRIUM_START = 200.0
#: ... and needs this much of it (alpha t_end >= 300, as the issue's runs): shorter windows
#: are dominated by a single run's slow drift (T_c still rises at alpha t = 126 in the
#: authors' stored run).
EQUILIBRIUM_MIN_WINDOW = 100.0


def equilibrium_contact_link(times, tc, alpha: float, start: float = EQUILIBRIUM_START, *,
                             min_window: float = EQUILIBRIUM_MIN_WINDOW) -> float:
    """T_c^e = <T_c(t)> over alpha t > ``start`` (eq. 18; the run is tangled if T_c^e > 2).

    ``times`` (s, increasing) and ``tc`` are the T_c(t) series, ``alpha`` the turning rate
    (1/s). Raises ValueError, saying how long the run must be, when alpha t_end < start +
    ``min_window`` or fewer than two frames lie in the window.

    >>> import numpy as np
    >>> t = np.linspace(0.0, 40.0, 401)                 # alpha = 10/s: alpha t up to 400
    >>> equilibrium_contact_link(t, np.where(10 * t > 200, 3.0, 0.0), alpha=10.0)
    3.0
    """
    alpha = check_positive("alpha", alpha)
    start = check_positive("start", start, allow_zero=True)
    min_window = check_positive("min_window", min_window, allow_zero=True)
    t = np.asarray(times, dtype=np.float64)
    y = np.asarray(tc, dtype=np.float64)
    if t.ndim != 1 or y.shape != t.shape or t.size == 0:
        raise ValueError(f"times and tc must be 1-D arrays of one length, got shapes "
                         f"{t.shape} and {y.shape}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
        raise ValueError("times and tc must be finite (no NaN or inf)")
    if t.size > 1 and not np.all(np.diff(t) > 0):
        raise ValueError("times must be strictly increasing")
    end = alpha * t[-1]
    if end < start + min_window:
        raise ValueError(f"run too short for T_c^e: alpha t_end = {end:.4g}, but eq. 18 "
                         f"averages over alpha t > {start:g} and needs alpha t_end >= "
                         f"{start + min_window:g} (a run of t >= {(start + min_window) / alpha:.4g}"
                         f" s at alpha = {alpha:.4g}/s)")
    window = alpha * t > start
    if np.count_nonzero(window) < 2:
        raise ValueError(f"only {np.count_nonzero(window)} frame(s) after alpha t = {start:g}: "
                         f"record T_c more often")
    return float(y[window].mean())


# ---------------------------------------------------------------------- K worlds in one call
@njit(cache=True)
def _find(parent, i):
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


@njit(cache=True)
def _world_contact(flat, offsets, radius, mode, contact_link, labels):
    """One world's contact link C (into ``contact_link``, zeroed here) and tangle-graph labels
    (numbered in order of each component's lowest worm, as scipy's connected_components);
    returns the number of touching pairs. The same kernels as `TangleStats`."""
    n = offsets.shape[0] - 1
    pairs, _ = close_curve_pairs(flat, offsets, 2.0 * radius, True, mode)
    links = np.empty(pairs.shape[0])
    _link_pairs(flat, offsets, pairs, links)
    contact_link[:, :] = 0.0
    parent = np.arange(n)
    for p in range(pairs.shape[0]):
        i, j = pairs[p, 0], pairs[p, 1]
        c = abs(links[p])
        contact_link[i, j] = c
        contact_link[j, i] = c
        if c >= ADJACENCY_THRESHOLD:
            ri, rj = _find(parent, i), _find(parent, j)
            if ri != rj:
                parent[max(ri, rj)] = min(ri, rj)
    label_of_root = np.full(n, -1)
    next_label = 0
    for i in range(n):
        r = _find(parent, i)
        if label_of_root[r] < 0:
            label_of_root[r] = next_label
            next_label += 1
        labels[i] = label_of_root[r]
    return pairs.shape[0]


@njit(cache=True)
def _worlds_contact(flat, offsets, radius, mode, contact_link, labels, touching):
    for k in range(flat.shape[0]):
        touching[k] = _world_contact(flat[k], offsets, radius, mode, contact_link[k], labels[k])


@njit(cache=True, parallel=True)
def _worlds_contact_parallel(flat, offsets, radius, mode, contact_link, labels, touching):
    for k in prange(flat.shape[0]):
        touching[k] = _world_contact(flat[k], offsets, radius, mode, contact_link[k], labels[k])


class WorldTangleStats:
    """World k of a `BatchTangleStats`: the eager measures of `TangleStats` (``contact_link``,
    ``adjacency``, ``total_contact_link``, ``mean_degree``, ``tangled_fraction``, ``labels``,
    ``largest_cluster``, ``n_worms``) as views into the batch's arrays."""

    def __init__(self, batch: "BatchTangleStats", k: int):
        self.n_worms = batch.n_worms
        self.radius = batch.radius
        self.distance = batch.distance
        self.contact_link = batch.contact_link[k]
        self.adjacency = batch.adjacency[k]
        self.labels = batch.labels[k]
        self.total_contact_link = float(batch.total_contact_link[k])
        self.mean_degree = float(batch.mean_degree[k])
        self.tangled_fraction = float(batch.tangled_fraction[k])
        self.largest_cluster = int(batch.largest_cluster[k])
        self.touching_pairs = int(batch.touching_pairs[k])

    def __repr__(self) -> str:
        return (f"WorldTangleStats(N={self.n_worms}, T_c={self.total_contact_link:.4g}, "
                f"<d>={self.mean_degree:.4g}, T_f={self.tangled_fraction:.4g})")


class BatchTangleStats:
    """The eager measures of `TangleStats` for K configurations of N curves of n points each,
    as arrays with a leading axis of K: ``contact_link`` (K, N, N), ``adjacency`` (K, N, N)
    int8, ``total_contact_link``, ``mean_degree``, ``tangled_fraction``, ``largest_cluster``
    and ``touching_pairs`` (K,), ``labels`` (K, N). ``world(k)`` is world k's view; each world
    equals ``tangle_stats(curves[k], r, distance=...)`` exactly."""

    def __init__(self, contact_link, labels, touching, radius, distance):
        K, n = contact_link.shape[0], contact_link.shape[1]
        self.n_worlds, self.n_worms = K, n
        self.radius, self.distance = radius, distance
        self.contact_link = contact_link
        self.labels = labels
        self.touching_pairs = touching
        self.adjacency = (contact_link >= ADJACENCY_THRESHOLD).astype(np.int8)
        # each world's sum over its contiguous N*N block, as TangleStats' .sum() adds it
        self.total_contact_link = contact_link.reshape(K, -1).sum(axis=1) / n
        self.mean_degree = self.adjacency.reshape(K, -1).sum(axis=1) / n
        sizes = np.zeros((K, n), dtype=np.int64)
        np.add.at(sizes, (np.repeat(np.arange(K), n), labels.ravel()), 1)
        self.largest_cluster = sizes.max(axis=1)
        self.tangled_fraction = np.where(sizes >= TANGLED_CLUSTER_SIZE, sizes, 0).sum(axis=1) / n

    def world(self, k: int) -> WorldTangleStats:
        return WorldTangleStats(self, k)

    def __len__(self) -> int:
        return self.n_worlds


def batch_tangle_stats(curves, r: float | None = None, *, distance: str = "segment",
                       threads: int | None = None) -> BatchTangleStats:
    """`tangle_stats` of K configurations in one compiled call, parallel over configurations.

    ``curves`` is a (K, N, n, 3) array (K worlds of N curves of n points); ``r`` and
    ``distance`` as in `tangle_stats`. ``threads``: numba threads (None: numba's current
    number; 1 runs the worlds one after another in the calling thread). Only the eager measures
    (C, A, T_c, <d>, T_f, the tangle-graph labels) are computed; world k's values equal
    ``tangle_stats(curves[k], r, distance=distance)``'s.

    >>> import numpy as np
    >>> worms = np.zeros((2, 3, 42, 3))
    >>> worms[..., 0] = np.arange(42)
    >>> worms[:, :, :, 1] = np.array([0.0, 3.0, 6.0])[:, None]
    >>> batch_tangle_stats(worms).total_contact_link
    array([0., 0.])
    """
    import numba

    mode = check_distance(distance)
    r = default_radius() if r is None else check_positive("r", r)
    x = as_real_array("curves", curves, shape=(None, None, None, 3), finite=False,
                      what="a (K, N, n, 3) numeric array")
    K, N, n = x.shape[:3]
    if K < 1 or N < 1 or n < 2:
        raise ValueError(f"curves needs K >= 1 worlds, N >= 1 curves and n >= 2 points, "
                         f"got shape {x.shape}")
    flat = np.ascontiguousarray(x, dtype=np.float64).reshape(K, N * n, 3)
    if not np.isfinite(flat).all():
        bad = np.argwhere(~np.isfinite(flat))[0]
        raise ValueError(f"curves[{bad[0]}, {bad[1] // n}] contains NaN or inf")
    offsets = np.arange(N + 1, dtype=np.int64) * n
    contact_link = np.empty((K, N, N))
    labels = np.empty((K, N), dtype=np.int64)
    touching = np.empty(K, dtype=np.int64)
    if threads is not None:
        threads = check_int("threads", threads, lo=1, hi=numba.config.NUMBA_NUM_THREADS)
    if K == 1 or threads == 1:
        _worlds_contact(flat, offsets, r, mode, contact_link, labels, touching)
    else:
        previous = numba.get_num_threads()
        if threads is not None:
            numba.set_num_threads(threads)
        try:
            _worlds_contact_parallel(flat, offsets, r, mode, contact_link, labels, touching)
        finally:
            numba.set_num_threads(previous)
    return BatchTangleStats(contact_link, labels, touching, r, DISTANCES[mode])
