"""Neighbour search of the simulator: Verlet pair lists from the broadphase (`wormenv.broadphase`,
the cell list the topology shares).

A list holds every pair within the contact range plus a skin (``Consts.skin``). It stays valid
while no distance between two pieces of worm can have shrunk by more than the skin since it was
built, which the sum of the two largest vertex displacements bounds (`needs_rebuild`). The same
compiled `rebuild` builds the lists at the start and inside the step.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from wormenv import broadphase as bp


@njit(cache=True)
def longest_edge(x):
    worst = 0.0
    for w in range(x.shape[0]):
        for k in range(x.shape[1] - 1):
            d2 = 0.0
            for c in range(3):
                d = x[w, k + 1, c] - x[w, k, c]
                d2 += d * d
            worst = max(worst, d2)
    return math.sqrt(worst)


@njit(cache=True)
def two_largest_moves(x, y):
    """The sum of the two largest vertex displacements from ``y`` to ``x``: no distance between
    two vertices (or two link midpoints, or two segments) can have shrunk by more."""
    first = 0.0
    second = 0.0
    for w in range(x.shape[0]):
        for k in range(x.shape[1]):
            d2 = ((x[w, k, 0] - y[w, k, 0]) ** 2 + (x[w, k, 1] - y[w, k, 1]) ** 2
                  + (x[w, k, 2] - y[w, k, 2]) ** 2)
            if d2 > first:
                second = first
                first = d2
            elif d2 > second:
                second = d2
    return math.sqrt(first) + math.sqrt(second)


@njit(cache=True)
def needs_rebuild(x, x_ref, C):
    return two_largest_moves(x, x_ref) > C.skin


@njit(cache=True)
def rebuild(x, C):
    """(link pairs, vertex pairs) at ``x``: midpoints within 2 h_eff + skin (plus the longest
    edge for closest-point contact, whose closest points may sit at link ends, and at least the
    friction range 2 h_friction + skin), vertices within 2 h_eff,v + skin."""
    if C.link_model != 0:
        cutoff = 2.0 * C.h_link + C.skin
        if C.link_model == 2:
            cutoff += longest_edge(x)
        if C.friction_on and 2.0 * C.h_friction + C.skin > cutoff:
            cutoff = 2.0 * C.h_friction + C.skin
        link = bp.link_pairs(x, cutoff, 0.0, C.link_exclude, C.box)
    else:
        link = np.zeros((0, 4), dtype=np.int64)
    if C.vertex_on:
        vertex = bp.vertex_pairs(x, 2.0 * C.h_vertex + C.skin, 0.0, C.vertex_exclude, C.box)
    else:
        vertex = np.zeros((0, 4), dtype=np.int64)
    return link, vertex
