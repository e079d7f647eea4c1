"""Brute-force references for the topology tests: Gauss-Legendre quadrature of eq. 1.

Independent of the solid-angle kernels: the Gauss integrand is evaluated directly on a tensor
grid of nodes, every segment split into ``pieces`` sub-intervals of ``nodes`` points.
"""
from __future__ import annotations

import numpy as np


def _nodes(curve: np.ndarray, nodes: int, pieces: int):
    x, w = np.polynomial.legendre.leggauss(nodes)
    t = (np.arange(pieces)[:, None] + (x[None, :] + 1.0) / 2.0).ravel() / pieces   # in [0, 1]
    wt = np.tile(w / 2.0, pieces) / pieces
    p0, d = curve[:-1], np.diff(curve, axis=0)
    points = p0[:, None, :] + t[None, :, None] * d[:, None, :]          # (segments, q, 3)
    tangents = np.broadcast_to(d[:, None, :], points.shape)             # dg/dt per segment
    return points.reshape(-1, 3), tangents.reshape(-1, 3), np.tile(wt, len(d)), \
        np.repeat(np.arange(len(d)), len(t))


def gauss_integral(a, b, nodes=40, pieces=1, skip=None):
    """(1/4 pi) sum w w' (x - y) . (x' x y') / |x - y|^3 over the node grid.

    ``skip(i, j)`` -> bool array masks segment pairs (used for the writhe's neighbours).
    """
    pa, ta, wa, sa = _nodes(np.asarray(a, float), nodes, pieces)
    pb, tb, wb, sb = _nodes(np.asarray(b, float), nodes, pieces)
    total = 0.0
    for k in range(0, len(pa), 512):            # blocks keep memory small
        r = pa[k:k + 512, None, :] - pb[None, :, :]
        cross = np.cross(ta[k:k + 512, None, :], tb[None, :, :])
        dist = np.linalg.norm(r, axis=-1)
        ww = wa[k:k + 512, None] * wb[None, :]
        if skip is not None:
            keep = ~skip(sa[k:k + 512, None], sb[None, :])
            ww = np.where(keep, ww, 0.0)
            dist = np.where(keep, dist, 1.0)    # skipped pairs may coincide
        f = np.einsum("ijk,ijk->ij", r, cross) / dist ** 3
        total += np.sum(ww * f)
    return total / (4.0 * np.pi)


def gauss_writhe(a, nodes=40, pieces=1):
    """Writhe by quadrature over segment pairs that are neither equal nor neighbours."""
    return gauss_integral(a, a, nodes, pieces, skip=lambda i, j: np.abs(i - j) <= 1)
