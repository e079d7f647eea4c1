"""The dimensionless worm-head SDE of supplement eq. 15 (from eqs. 8-9, sec. 2.3.1, 2.4.1).

In units of the tangle spacing l (length) and 1/alpha (time), the head moves at the loop number
R = v / (alpha l) along n_theta, and its heading turns at +-1 plus white noise of strength
D_R / alpha (``noise``); the turning sign (-1)^S flips as a Poisson process of rate
1 / (2 pi gamma), with a fair random initial sign (sec. 2.3.1).

The time stepping is exact for the heading and second order for the position:
- the drift of theta over a step is integrated exactly from the pre-drawn flip times, so
  theta at the grid times has exactly the law of eq. 15b for any dt (which is what makes the
  eq. 10 check independent of dt);
- within a step theta is taken to change linearly, and x advances by the exact integral of
  R n_theta along that arc (a chord of length R dt sinc(dtheta / 2) at the mid-angle).

All randomness is drawn up front from a ``numpy.random.Generator`` (``draw_turning_flips``,
``draw_heading_noise``), so one seed gives one trajectory whatever runs the kernels.

The small kernels (``turning_integral``, ``head_step``) are public so that a step-by-step
environment can drive one head with its own turning command.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from wormenv._validate import check_int, check_positive, check_range
from wormenv.params import flip_rate

TWO_PI = 2.0 * math.pi


def turning_flip_rate(gamma: float) -> float:
    """Dimensionless flip rate lambda / alpha = 1 / (2 pi gamma) of the turning sign (eq. 15)."""
    return flip_rate(1.0, check_gamma(gamma))


def check_gamma(gamma) -> float:
    """The chirality number: finite and in [1e-4, 1e4] (as HeadDriveParams allows)."""
    return check_range("gamma", check_positive("gamma", gamma), 1e-4, 1e4)


def check_loop_number(loop_number) -> float:
    """The loop number R = v / (alpha l): finite and in (0, 1e3]."""
    return check_range("loop_number", check_positive("loop_number", loop_number), 0.0, 1e3)


def check_noise(noise) -> float:
    """D_R / alpha: finite, in [0, 100]."""
    return check_range("noise", check_positive("noise", noise, allow_zero=True), 0.0, 100.0)


# --- random input, drawn once per batch of trajectories ------------------------------------
def draw_turning_flips(rng: np.random.Generator, gamma: float, t_end: float, n: int):
    """Flip times of n independent turning processes on [0, t_end) (sec. 2.3.1).

    The number of flips is Poisson(t_end / (2 pi gamma)) and, given that number, the flip
    times are independent uniforms: exact, with no time grid. Returns ``(offsets, times)``:
    trajectory k's sorted flip times are ``times[offsets[k]:offsets[k + 1]]``.
    """
    rate = turning_flip_rate(gamma)
    counts = rng.poisson(rate * t_end, size=n)
    offsets = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(counts, out=offsets[1:])
    times = rng.uniform(0.0, t_end, size=int(offsets[-1]))
    owner = np.repeat(np.arange(n), counts)
    times = times[np.lexsort((times, owner))]
    return offsets, np.ascontiguousarray(times)


def draw_initial_turning(rng: np.random.Generator, n: int) -> np.ndarray:
    """(-1)^{S_0} with S_0 ~ Bernoulli(1/2): the random initial turning sign of sec. 2.3.1."""
    return np.where(rng.random(n) < 0.5, 1.0, -1.0)


def draw_heading_noise(rng: np.random.Generator, n: int, n_steps: int) -> np.ndarray:
    """Standard normals (n, n_steps) for the Brownian increments of theta."""
    return rng.standard_normal((n, n_steps))


# --- kernels -------------------------------------------------------------------------------
@njit(cache=True, nogil=True)
def turning_integral(t0, t1, sign, flip_times, next_flip):
    """The exact integral of the turning sign (-1)^S over [t0, t1] (eq. 15b drift).

    ``flip_times`` are one trajectory's sorted flip times and ``next_flip`` the index of the
    first one not yet passed. Returns (integral, sign at t1, new next_flip).
    """
    acc = 0.0
    t = t0
    n = flip_times.shape[0]
    while next_flip < n and flip_times[next_flip] < t1:
        acc += sign * (flip_times[next_flip] - t)
        t = flip_times[next_flip]
        sign = -sign
        next_flip += 1
    acc += sign * (t1 - t)
    return acc, sign, next_flip


@njit(cache=True, nogil=True)
def head_step(x, y, theta, dtheta, loop_number, dt):
    """One step of eq. 15a: x moves by the integral of R n_theta while theta turns by dtheta.

    Taking theta linear in the step, the displacement is a chord of length
    R dt sin(dtheta/2) / (dtheta/2) along the mid-angle. Returns (x, y, theta) at the end.
    """
    half = 0.5 * dtheta
    h2 = half * half
    if h2 < 0.0625:     # |half| < 1/4: Taylor series of sin(h)/h, error < 5e-10, no sin call
        shrink = 1.0 - h2 / 6.0 * (1.0 - h2 / 20.0 * (1.0 - h2 / 42.0))
    else:
        shrink = math.sin(half) / half
    mid = theta + half
    step = loop_number * dt * shrink
    return x + step * math.cos(mid), y + step * math.sin(mid), theta + dtheta


@njit(cache=True, nogil=True)
def fill_head_path(path, theta_out, turning_out, x0, y0, theta0, sign0, flip_times, normals,
                   dt, loop_number, noise_amplitude):
    """Integrate eq. 15 for ``normals.shape[0]`` steps of ``dt`` into preallocated arrays.

    ``path`` is (n_steps + 1, 2), ``theta_out`` and ``turning_out`` (n_steps + 1,);
    ``noise_amplitude`` = sqrt(2 (D_R / alpha) dt) multiplies the standard normals.
    """
    x = x0
    y = y0
    theta = theta0
    sign = sign0
    nxt = 0
    path[0, 0] = x
    path[0, 1] = y
    theta_out[0] = theta
    turning_out[0] = sign
    for k in range(normals.shape[0]):
        drift, sign, nxt = turning_integral(k * dt, (k + 1) * dt, sign, flip_times, nxt)
        x, y, theta = head_step(x, y, theta, drift + noise_amplitude * normals[k],
                                loop_number, dt)
        path[k + 1, 0] = x
        path[k + 1, 1] = y
        theta_out[k + 1] = theta
        turning_out[k + 1] = sign


@njit(cache=True, nogil=True)
def _simulate_batch(x0, theta0, sign0, flip_offsets, flip_times, normals, dt, loop_number,
                    noise_amplitude, stride, positions, thetas, turnings):
    n, n_steps = normals.shape
    path = np.empty((n_steps + 1, 2))
    th = np.empty(n_steps + 1)
    tu = np.empty(n_steps + 1)
    for k in range(n):
        fill_head_path(path, th, tu, x0[k, 0], x0[k, 1], theta0[k], sign0[k],
                       flip_times[flip_offsets[k]:flip_offsets[k + 1]], normals[k],
                       dt, loop_number, noise_amplitude)
        m = 0
        for s in range(0, n_steps + 1, stride):
            positions[k, m, 0] = path[s, 0]
            positions[k, m, 1] = path[s, 1]
            thetas[k, m] = th[s]
            turnings[k, m] = tu[s]
            m += 1


# --- the user-facing simulator -------------------------------------------------------------
@dataclass(frozen=True)
class HeadTrajectories:
    """Trajectories of eq. 15, in units of l (position) and 1/alpha (time).

    ``position`` (n, m, 2), ``theta`` (n, m) unwrapped (so (theta - theta[:, :1]) / 2 pi is
    the rotation index I_R of sec. 2.3.2), ``turning`` (n, m) the sign (-1)^S, ``time`` (m,).
    """

    time: np.ndarray
    position: np.ndarray
    theta: np.ndarray
    turning: np.ndarray
    gamma: float
    loop_number: float
    noise: float

    @property
    def rotation_index(self) -> np.ndarray:
        """I_R(t) = (theta(t) - theta(0)) / 2 pi, shape (n, m)."""
        return (self.theta - self.theta[:, :1]) / TWO_PI


def simulate_heads(gamma: float, loop_number: float, *, noise: float = 0.4, t: float,
                   n: int = 1, dt: float = 0.01, seed=None, theta0: float | None = 0.0,
                   record_every: int = 1) -> HeadTrajectories:
    """Simulate n independent heads of eq. 15 up to dimensionless time t = alpha t_phys.

    Each head starts at the origin with heading ``theta0`` (None: uniform random), a fair random
    turning sign and Poisson flips of rate 1/(2 pi gamma). ``dt`` is rounded down so that an
    integer number of steps reaches ``t``; every ``record_every``-th step is returned.
    ``seed``: an int, a ``numpy.random.SeedSequence`` or a ``Generator``.

    >>> h = simulate_heads(2.0, 1.5, t=10.0, n=3, seed=1)
    >>> h.position.shape, float(h.time[-1])
    ((3, 1001, 2), 10.0)
    """
    gamma = check_gamma(gamma)
    loop_number = check_loop_number(loop_number)
    noise = check_noise(noise)
    t = check_range("t", check_positive("t", t), 0.0, 1e6)
    n = check_int("n", n, lo=1, hi=10_000_000)
    dt = check_range("dt", check_positive("dt", dt), 0.0, t)
    record_every = check_int("record_every", record_every, lo=1)
    n_steps = int(math.ceil(t / dt - 1e-9))
    if n_steps * n > 5e7:       # the pre-drawn increments alone take 8 bytes a step
        raise ValueError(f"n * t / dt must be <= 5e7 steps, got {n} * {n_steps}; "
                         f"raise dt or lower n")
    dt = t / n_steps
    rng = as_generator(seed)
    if theta0 is None:
        th0 = rng.uniform(0.0, TWO_PI, size=n)
    else:
        th0 = np.full(n, check_range("theta0", theta0, -1e6, 1e6))
    sign0 = draw_initial_turning(rng, n)
    offsets, flips = draw_turning_flips(rng, gamma, t, n)
    normals = draw_heading_noise(rng, n, n_steps)
    m = n_steps // record_every + 1
    positions = np.empty((n, m, 2))
    thetas = np.empty((n, m))
    turnings = np.empty((n, m))
    _simulate_batch(np.zeros((n, 2)), th0, sign0, offsets, flips, normals, dt, loop_number,
                    math.sqrt(2.0 * noise * dt), record_every, positions, thetas, turnings)
    time = np.arange(m) * (record_every * dt)
    return HeadTrajectories(time=time, position=positions, theta=thetas,
                            turning=turnings.astype(np.int8), gamma=gamma,
                            loop_number=loop_number, noise=noise)


def as_seed_sequence(seed) -> np.random.SeedSequence:
    """A SeedSequence from a non-negative int, a SeedSequence (used as is) or None (fresh)."""
    if isinstance(seed, np.random.SeedSequence):
        return seed
    if seed is None:
        return np.random.SeedSequence()
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative int, a SeedSequence, a Generator or "
                         f"None, got {seed!r}")
    return np.random.SeedSequence(int(seed))


def as_generator(seed) -> np.random.Generator:
    """A Generator from an int, a SeedSequence, a Generator (used as is) or None (fresh)."""
    if isinstance(seed, np.random.Generator):
        return seed
    return np.random.default_rng(as_seed_sequence(seed))
