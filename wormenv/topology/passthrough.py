"""Pass-through events: two worms (or one worm and itself) crossing through one another.

Worms that move around each other change their linking number Lk (eq. 1) continuously; a worm
that passes through another changes a crossing's sign in every projection that shows it, so
their Lk jumps by about 1 (by less when the crossing is seen from few directions) between two
frames close in time. The same for one worm: its writhe Wr changes by about 2 when it passes
through itself. `pass_through_events` counts the jumps of |dLk| > ``jump`` and |dWr| > 2 jump
between consecutive frames. Frames must be close enough that ordinary motion moves Lk by far
less than ``jump`` between them: at 10 steps of paper-slow (3.7 ms) a head at 110 mm/s moves
0.4 mm, far less than it takes to wind once around a worm.
"""
from __future__ import annotations

import numpy as np

from wormenv._validate import as_real_array, check_positive, check_range
from wormenv.topology.contact import pair_distances
from wormenv.topology.curves import pack_curves
from wormenv.topology.linking import _link_pairs, linking_matrix

# |dLk| between consecutive frames that counts as a pass-through (half a crossing change).
PASS_THROUGH_JUMP = 0.5


def pass_through_events(frames, jump: float = PASS_THROUGH_JUMP,
                        within: float | None = None) -> np.ndarray:
    """Rows (frame, a, b), int64, of the pass-throughs between frame - 1 and frame.

    ``frames``: (T, N, n, 3) positions (a `Trajectory`'s ``positions``). A row with a < b is a
    jump |dLk(a, b)| > ``jump``; a row with a == b a jump |dWr(a)| > 2 ``jump`` (worm a through
    itself). ``within`` (mm, optional): compare only the pairs closer than this in one of the
    two frames (two worms must touch to pass through each other; give at least twice the
    largest displacement between frames), which saves the Lk of distant pairs in large scenes.
    Raises ValueError if the frames are not finite or not (T, N, n, 3) with T >= 1.
    """
    jump = check_range("jump", jump, 0.0, 1.0, lo_open=True, hi_open=True)
    if within is not None:
        within = check_positive("within", within)
    x = as_real_array("frames", frames, shape=(None, None, None, 3),
                      what="(T, N, n, 3) positions")
    if x.shape[0] < 1:
        raise ValueError(f"frames must have shape (T, N, n, 3) with T >= 1, got {x.shape}")
    n = x.shape[1]
    if within is None:
        return _all_pairs(x, jump)
    events = []
    selves = np.stack([np.arange(n), np.arange(n)], axis=1)
    close = [pair_distances(x[t], within)[0] for t in range(x.shape[0])]
    for t in range(1, x.shape[0]):
        pairs = np.unique(np.concatenate([selves, close[t - 1], close[t]]).astype(np.int64),
                          axis=0)
        before, after = _pair_values(x[t - 1], pairs), _pair_values(x[t], pairs)
        limit = np.where(pairs[:, 0] == pairs[:, 1], 2.0 * jump, jump)
        for a, b in pairs[np.abs(after - before) > limit]:
            events.append((t, int(a), int(b)))
    return np.array(events, dtype=np.int64).reshape(-1, 3)


def _pair_values(curves, pairs):
    """Lk (a < b) and Wr (a == b) of the listed pairs of one frame."""
    flat, offsets = pack_curves("frames", curves)
    out = np.empty(pairs.shape[0])
    _link_pairs(flat, offsets, np.ascontiguousarray(pairs), out)
    return out


def _all_pairs(x, jump):
    n = x.shape[1]
    events = []
    previous = linking_matrix(x[0])
    limit = np.full((n, n), jump)
    np.fill_diagonal(limit, 2.0 * jump)
    iu, ju = np.triu_indices(n)
    for t in range(1, x.shape[0]):
        lk = linking_matrix(x[t])
        hit = np.abs(lk - previous)[iu, ju] > limit[iu, ju]
        for a, b in zip(iu[hit], ju[hit]):
            events.append((t, int(a), int(b)))
        previous = lk
    return np.array(events, dtype=np.int64).reshape(-1, 3)
