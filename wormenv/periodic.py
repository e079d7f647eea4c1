"""Periodicity, in one place: the displacement between two points of a periodic box.

As in JAX-MD, a periodic scene is handled only where a difference of two positions is taken:
every kernel that measures a distance between two pieces of worm (the simulator's contact and
friction, the broadphase `wormenv.broadphase`) calls :func:`wrap` on each coordinate difference
with the box side of that axis. It lives below the simulator, next to `wormenv.geometry`, so
that the broadphase, which the topology shares, takes a box without importing the simulator.
Worms are never cut or moved into the box: each stays one continuous curve, so stretching,
bending and twist need no change, and a worm may drift through any number of periods.

``box`` is a float64 array (Lx, Ly, Lz) in mm; a side <= 0 leaves that axis open, so
``open_box()`` (zeros) is free space and a slab periodic in x and y alone is (Lx, Ly, 0). The
minimum image is the right distance only while every contact range (with the Verlet skin) is
below half a side; ``min_periodic_side`` says how long a side must be (the broadphase needs
three cells per side).
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def open_box():
    """The box of a scene without periodic axes (a fresh array: one compiled type for all)."""
    return np.zeros(3)


@njit(cache=True)
def wrap(r, length):
    """Minimum image of a coordinate difference along an axis of period ``length`` (0: none)."""
    if length > 0.0:
        return r - length * math.floor(r / length + 0.5)
    return r


def min_periodic_side(cutoff: float) -> float:
    """The shortest periodic side (mm) for which pair search with ``cutoff`` stays exact."""
    return 3.0 * float(cutoff)
