"""Segment geometry shared by the simulator and the topology: closest points of two segments.

(Which pairs of segments to test at all is the broadphase's question: `wormenv.broadphase`.)

One routine, one convention, below both `wormenv.sim` (closest-point contact, the start check)
and `wormenv.topology` (the contact test of T_c, eq. 2: the minimum distance of two links):

- the closest points p0 + s d1 and q0 + t d2 minimise the distance over [0, 1]^2;
- parallel segments, whose closest points are not unique, take the middle of their overlap (so a
  contact force along the line between them has no spurious torque; the distance is the same
  for any choice);
- a zero-length segment takes its midpoint parameter 1/2.

Everything takes plain floats, so compiled inner loops make no array views.
"""
from __future__ import annotations

from numba import njit

# Squared lengths below this are zero-length segments.
_TINY = 1e-300


@njit(cache=True, inline="always")
def _clamp01(v):
    return min(1.0, max(0.0, v))


@njit(cache=True)
def closest_parameters(r0, r1, r2, d10, d11, d12, d20, d21, d22):
    """Parameters (s, t) in [0, 1]^2 of the closest points p0 + s d1 and q0 + t d2 of two
    segments, with ``r = p0 - q0`` (module docstring for the parallel and degenerate cases)."""
    a = d10 * d10 + d11 * d11 + d12 * d12
    e = d20 * d20 + d21 * d21 + d22 * d22
    b = d10 * d20 + d11 * d21 + d12 * d22
    c = d10 * r0 + d11 * r1 + d12 * r2
    f = d20 * r0 + d21 * r1 + d22 * r2
    if a <= _TINY and e <= _TINY:
        return 0.5, 0.5
    if a <= _TINY:
        return 0.5, _clamp01(f / e)
    if e <= _TINY:
        return _clamp01(-c / a), 0.5
    denom = a * e - b * b
    if denom > 1e-12 * a * e:
        s = _clamp01((b * f - c * e) / denom)
        t = (b * s + f) / e
        if t < 0.0:
            t = 0.0
            s = _clamp01(-c / a)
        elif t > 1.0:
            t = 1.0
            s = _clamp01((b - c) / a)
        return s, t
    # parallel: where q0 and q1 project onto segment 1
    s_q0 = -c / a
    s_q1 = (b - c) / a
    lo = max(0.0, min(s_q0, s_q1))
    hi = min(1.0, max(s_q0, s_q1))
    if lo <= hi:
        s = 0.5 * (lo + hi)
    elif hi < 0.0:
        s = 0.0
    else:
        s = 1.0
    return s, _clamp01((f + s * b) / e)


@njit(cache=True)
def segment_distance_sq(ax, ay, az, bx, by, bz, cx, cy, cz, ex, ey, ez):
    """Squared minimum distance between the segments a-b and c-e (12 coordinates)."""
    r0, r1, r2 = ax - cx, ay - cy, az - cz
    d10, d11, d12 = bx - ax, by - ay, bz - az
    d20, d21, d22 = ex - cx, ey - cy, ez - cz
    s, t = closest_parameters(r0, r1, r2, d10, d11, d12, d20, d21, d22)
    dx = r0 + s * d10 - t * d20
    dy = r1 + s * d11 - t * d21
    dz = r2 + s * d12 - t * d22
    return dx * dx + dy * dy + dz * dz


@njit(cache=True)
def segment_distance_sq_at(x, a, b):
    """Squared minimum distance between the segments x[a]-x[a+1] and x[b]-x[b+1] of a packed
    (m, 3) vertex array."""
    return segment_distance_sq(x[a, 0], x[a, 1], x[a, 2], x[a + 1, 0], x[a + 1, 1], x[a + 1, 2],
                               x[b, 0], x[b, 1], x[b, 2], x[b + 1, 0], x[b + 1, 1], x[b + 1, 2])


@njit(cache=True)
def point_segment_distance_sq(px, py, pz, x, s):
    """Squared distance from the point p to the segment x[s]-x[s+1] of a packed (m, 3) vertex
    array (a zero-length segment: the distance to its start)."""
    dx = x[s + 1, 0] - x[s, 0]
    dy = x[s + 1, 1] - x[s, 1]
    dz = x[s + 1, 2] - x[s, 2]
    rx = px - x[s, 0]
    ry = py - x[s, 1]
    rz = pz - x[s, 2]
    e = dx * dx + dy * dy + dz * dz
    t = (rx * dx + ry * dy + rz * dz) / e if e > 0.0 else 0.0
    t = min(max(t, 0.0), 1.0)
    ex = rx - t * dx
    ey = ry - t * dy
    ez = rz - t * dz
    return ex * ex + ey * ey + ez * ez
