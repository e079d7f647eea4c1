"""The head SDE (eq. 15) and the rotation-index moment of eq. 10."""
from __future__ import annotations

import math

import numpy as np
import pytest

from wormenv.meanfield.heads import (draw_turning_flips, head_step, simulate_heads,
                                     turning_flip_rate, turning_integral)
from wormenv.meanfield.rotation import rotation_index_moment, rotation_index_moment_simulated


@pytest.mark.parametrize("gamma", [0.01, 0.3, 2.0, 100.0])
@pytest.mark.parametrize("noise", [0.0, 0.4, 2.0])
def test_eq10_matches_simulation(gamma, noise):
    """E[I_R^2] from simulated heads agrees with eq. 10 within 4 standard errors at three times.

    At gamma = 100 a flip by t = 0.5 is a rare event (p = 8e-4), and the sample standard error
    is only trustworthy once some tens of trajectories have flipped: hence more heads there.
    """
    times = np.array([0.5, 4.0, 20.0])
    n = 60_000 if gamma > 10 else 3000
    mean, sem = rotation_index_moment_simulated(gamma, times, noise, n=n, dt=0.5, seed=11)
    theory = rotation_index_moment(gamma, times, noise)
    z = (mean - theory) / sem
    assert np.all(np.abs(z) < 4.0), (gamma, noise, mean, theory, z)


def test_eq10_limits():
    """Eq. 10's limits: ballistic t^2 / 4 pi^2 at large gamma (no noise), diffusive
    (D_R/pi alpha + gamma) t / 2 pi at large t, and increasing in gamma."""
    t = 3.0
    assert rotation_index_moment(1e4, t, 0.0) == pytest.approx(t * t / (4 * math.pi ** 2),
                                                               rel=1e-3)
    big = 1e4
    assert rotation_index_moment(0.5, big, 0.4) == pytest.approx(
        (0.4 / math.pi + 0.5) * big / (2 * math.pi) - 0.125, rel=1e-9)
    g = np.geomspace(0.01, 100, 30)
    values = [rotation_index_moment(x, 10.0, 0.4) for x in g]
    assert np.all(np.diff(values) > 0)


def test_turning_integral_is_exact():
    flips = np.array([0.25, 0.5, 2.0])
    # sign +1 on [0, .25), -1 on [.25, .5), +1 on [.5, 2), -1 after
    acc, sign, nxt = turning_integral(0.0, 1.0, 1.0, flips, 0)
    assert acc == pytest.approx(0.25 - 0.25 + 0.5) and sign == 1.0 and nxt == 2
    acc, sign, nxt = turning_integral(1.0, 3.0, sign, flips, nxt)
    assert acc == pytest.approx(1.0 - 1.0) and sign == -1.0 and nxt == 3


def test_flips_are_poisson_with_rate_one_over_two_pi_gamma():
    gamma, t_end, n = 0.5, 40.0, 4000
    offsets, times = draw_turning_flips(np.random.default_rng(3), gamma, t_end, n)
    counts = np.diff(offsets)
    expected = t_end * turning_flip_rate(gamma)
    assert expected == pytest.approx(t_end / (2 * math.pi * gamma))
    assert abs(counts.mean() - expected) < 4 * math.sqrt(expected / n)
    assert counts.var() == pytest.approx(expected, rel=0.1)         # Poisson: var = mean
    for k in range(20):
        seg = times[offsets[k]:offsets[k + 1]]
        assert np.all(np.diff(seg) >= 0) and np.all((seg >= 0) & (seg < t_end))


def test_noise_free_path_without_flips_is_a_circle_of_radius_r():
    """No noise and no flips: eq. 15 traces a circle of radius R (the chord step is exact)."""
    r = 1.7
    h = simulate_heads(1e4, r, noise=0.0, t=30.0, n=4, dt=0.3, seed=0)
    assert np.all(h.turning == h.turning[:, :1])        # no flip in t = 30 at gamma = 1e4
    for k in range(4):
        s = h.turning[k, 0]
        center = np.array([-s * r * math.sin(0.0), s * r * math.cos(0.0)])
        rad = np.linalg.norm(h.position[k] - center, axis=1)
        np.testing.assert_allclose(rad, r, rtol=0, atol=1e-9)
        np.testing.assert_allclose(h.theta[k], s * h.time, atol=1e-9)


def test_head_step_matches_fine_integration():
    x, y, th = head_step(0.0, 0.0, 0.3, 0.8, 2.0, 0.5)
    m = 20000
    s = (np.arange(m) + 0.5) / m * 0.5
    ref = 2.0 * np.array([np.cos(0.3 + 1.6 * s).sum(), np.sin(0.3 + 1.6 * s).sum()]) * 0.5 / m
    np.testing.assert_allclose([x, y], ref, atol=1e-8)
    assert th == pytest.approx(1.1)


def test_same_seed_same_trajectories():
    a = simulate_heads(0.7, 1.2, t=5.0, n=3, dt=0.05, seed=42)
    b = simulate_heads(0.7, 1.2, t=5.0, n=3, dt=0.05, seed=42)
    c = simulate_heads(0.7, 1.2, t=5.0, n=3, dt=0.05, seed=43)
    np.testing.assert_array_equal(a.position, b.position)
    assert not np.array_equal(a.position, c.position)
    assert np.all(np.isfinite(a.position)) and set(np.unique(a.turning)) <= {-1, 1}


@pytest.mark.parametrize("kwargs", [
    dict(gamma=0.0), dict(gamma=-1.0), dict(gamma=float("nan")), dict(loop_number=0.0),
    dict(noise=-0.1), dict(t=0.0), dict(t=float("inf")), dict(n=0), dict(dt=0.0),
    dict(dt=10.0), dict(seed=-1), dict(seed="a"),
])
def test_bad_input_raises_value_error(kwargs):
    args = dict(gamma=1.0, loop_number=1.0, noise=0.4, t=1.0, n=2, dt=0.1, seed=0)
    args.update(kwargs)
    name = next(iter(kwargs))
    with pytest.raises(ValueError, match=name):
        simulate_heads(args.pop("gamma"), args.pop("loop_number"), **args)


def test_rotation_moment_bad_input():
    with pytest.raises(ValueError, match="gamma"):
        rotation_index_moment(0.0, 1.0)
    with pytest.raises(ValueError, match="t must"):
        rotation_index_moment(1.0, -1.0)
    with pytest.raises(ValueError, match="noise"):
        rotation_index_moment(1.0, 1.0, noise=float("nan"))


def test_initial_turning_sign_is_fair_so_the_mean_heading_stays_zero():
    """Sec. 2.3.1-2.3.2: S(0) is a fair coin, so E[theta(t)] = alpha int E[(-1)^S] = 0. With
    gamma = 5 a head rarely flips by t = 5, so a biased start would show as a mean turn of
    about t times the bias."""
    h = simulate_heads(5.0, 1.0, noise=0.4, t=5.0, n=8000, dt=0.5, seed=21)
    start = h.turning[:, 0].astype(float)
    assert abs(start.mean()) < 4 / math.sqrt(start.size)
    theta = h.theta[:, -1]
    assert abs(theta.mean()) < 4 * theta.std(ddof=1) / math.sqrt(theta.size)
    # and the turning really follows the sign: heads starting with +1 turned left on average
    assert theta[start > 0].mean() > 3.0 and theta[start < 0].mean() < -3.0
