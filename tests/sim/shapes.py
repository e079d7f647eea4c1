"""Small worm layouts that several simulator tests start from."""
from __future__ import annotations

import numpy as np

from wormenv.params import preset


def crossing_pair(gap: float = 1.6) -> np.ndarray:
    """Worm 0 along x, worm 1 along y just above it (z gap ``gap`` mm), pressed together:
    (2, n, 3) mm, paper-slow worms."""
    worm = preset("paper-slow").worm
    s = np.linspace(-0.5 * worm.length, 0.5 * worm.length, worm.n_vertices)
    x = np.zeros((2, worm.n_vertices, 3))
    x[0, :, 0] = s
    x[0, :, 2] = 3.0
    x[1, :, 0] = 0.3
    x[1, :, 1] = s
    x[1, :, 2] = 3.0 + gap
    return x
