"""The tangling index (eq. 13) and the phase diagram: the supplement's gait points and T* = 2."""
from __future__ import annotations

import math

import numpy as np
import pytest

from wormenv.meanfield.tangling import (CRITICAL_TANGLING_INDEX, GAIT_POINTS,
                                        default_time_step, phase_diagram, tangled_counts,
                                        tangling_index)


@pytest.mark.parametrize("gamma,loop,tangles", GAIT_POINTS)
def test_eight_gait_points_fall_on_the_right_side_of_t_star(gamma, loop, tangles):
    """Sec. 2.5 / Fig. S10A: the simulated tangling gaits have T > 2, the untangling ones
    T < 2, each by more than 3 standard errors."""
    mean, sem = tangling_index(gamma, loop, n_traj=8000, seed=2023)
    margin = (mean - CRITICAL_TANGLING_INDEX) * (1 if tangles else -1)
    assert margin > 3 * sem, (gamma, loop, mean, sem)


@pytest.mark.parametrize("loop", [1.0, 2.0, 3.0])
def test_t_star_line_crosses_between_gamma_0p3_and_0p75(loop):
    """Sec. 2.4 / DESIGN: for R in 1-3 the T = 2 line lies at gamma ~ 0.3-0.75."""
    low = tangling_index(0.3, loop, n_traj=12000, seed=1)
    high = tangling_index(0.75, loop, n_traj=12000, seed=2)
    assert low.mean + 3 * low.sem < CRITICAL_TANGLING_INDEX < high.mean - 3 * high.sem


def test_square_and_triangular_lattices_give_the_same_structure():
    """Fig. S7A,B: same tangled / untangled split at gaits away from the line, T rising with
    gamma on both, and critical gammas within a factor 2. Both lattices have nearest-neighbour
    spacing l, so the triangular one is 2/sqrt(3) denser and its line sits at lower gamma."""
    gammas = [0.05, 0.15, 0.45, 1.35, 4.0]
    loops = [1.5, 3.0]
    sq = phase_diagram(gammas, loops, n_traj=600, seed=4, jobs=1)
    tri = phase_diagram(gammas, loops, n_traj=600, seed=4, jobs=1, lattice="triangular")
    for d in (sq, tri):
        assert np.all(np.diff(d.mean, axis=1) > 0)               # more chirality, more tangle
        assert np.all(d.mean[:, 0] < 2) and np.all(d.mean[:, -1] > 2)
    ratio = sq.critical_gamma().gamma / tri.critical_gamma().gamma
    assert np.all(np.isfinite(ratio)) and np.all((ratio > 1.0) & (ratio < 2.0)), ratio


@pytest.mark.parametrize("noise,contact", [(0.2, 1 / 3), (0.8, 1 / 3), (0.4, 0.25),
                                           (0.4, 0.45)])
def test_noise_and_contact_change_the_diagram_weakly(noise, contact):
    """Fig. S6: halving or doubling D_R / alpha, or moving r / l to 1/4 or 0.45, keeps the
    gaits far from the line on their side and the critical gamma at R = 2 in [0.15, 1.5]."""
    d = phase_diagram([0.05, 0.15, 0.45, 1.35, 4.0], [2.0], noise=noise, contact=contact,
                      n_traj=600, seed=8, jobs=1)
    assert d.mean[0, 0] < 2 < d.mean[0, -1]
    assert 0.15 < d.critical_gamma().gamma[0] < 1.5


def test_larger_contact_never_lowers_the_count():
    """Same seed and dt (r >= 1/3 keeps dt): a larger r adds contacts, never removes windings."""
    a = tangled_counts(0.6, 1.5, contact=1 / 3, n_traj=400, seed=3)
    b = tangled_counts(0.6, 1.5, contact=0.45, n_traj=400, seed=3)
    assert np.all(b >= a) and b.sum() > a.sum()


def test_noise_free_straight_motion_never_tangles():
    """R = 50: in t = L / v the head turns by 0.5 rad and cannot wind about any point."""
    assert tangling_index(1e4, 50.0, noise=0.0, n_traj=50, seed=0).mean == 0.0


def test_converged_in_dt():
    """Halving dt moves T by less than 4 combined standard errors (the default is converged)."""
    for gamma, loop in ((2.0, 1.0), (0.5, 1.5)):
        a = tangling_index(gamma, loop, n_traj=3000, seed=6)
        b = tangling_index(gamma, loop, n_traj=3000, seed=7,
                           dt=default_time_step(loop) / 2)
        assert abs(a.mean - b.mean) < 4 * math.hypot(a.sem, b.sem)


def test_one_seed_one_diagram_for_any_number_of_workers():
    g, r = [0.2, 1.0, 3.0], [1.0, 2.5]
    one = phase_diagram(g, r, n_traj=300, seed=77, jobs=1)
    two = phase_diagram(g, r, n_traj=300, seed=77, jobs=2)
    np.testing.assert_array_equal(one.mean, two.mean)
    np.testing.assert_array_equal(one.sem, two.sem)
    child = np.random.SeedSequence(77).spawn(6)[1 * 3 + 2]
    assert tangling_index(3.0, 2.5, n_traj=300, seed=child).mean == one.mean[1, 2]
    other = phase_diagram(g, r, n_traj=300, seed=78, jobs=1)
    assert not np.array_equal(one.mean, other.mean)
    assert np.all(np.isfinite(one.mean)) and np.all(one.sem > 0)


@pytest.mark.parametrize("kwargs,name", [
    (dict(gamma=0.0), "gamma"), (dict(gamma=-2.0), "gamma"), (dict(gamma=math.nan), "gamma"),
    (dict(loop_number=0.0), "loop_number"), (dict(noise=-1.0), "noise"),
    (dict(contact=0.0), "contact"), (dict(length=-1.0), "length"),
    (dict(lattice="hex"), "lattice"), (dict(n_traj=1), "n_traj"), (dict(dt=100.0), "dt"),
    (dict(seed=1.5), "seed"), (dict(loop_number=1e-6), "steps"),
])
def test_bad_input_raises(kwargs, name):
    args = dict(gamma=1.0, loop_number=1.0, n_traj=10, seed=0)
    args.update(kwargs)
    with pytest.raises(ValueError, match=name):
        tangling_index(args.pop("gamma"), args.pop("loop_number"), **args)


def test_phase_diagram_bad_axes():
    with pytest.raises(ValueError, match="gammas"):
        phase_diagram([], [1.0], n_traj=10)
    with pytest.raises(ValueError, match="gammas"):
        phase_diagram([0.0, 1.0], [1.0], n_traj=10)
    with pytest.raises(ValueError, match="loop_numbers"):
        phase_diagram([1.0], [np.nan], n_traj=10)
    with pytest.raises(ValueError, match="gammas must be strictly increasing"):
        phase_diagram([2.0, 0.5], [1.0], n_traj=10)
    with pytest.raises(ValueError, match="loop_numbers must be strictly increasing"):
        phase_diagram([1.0], [1.0, 1.0], n_traj=10)
    with pytest.raises(ValueError, match="jobs"):
        phase_diagram([1.0], [1.0], n_traj=10, jobs=0)


def test_longer_worms_tangle_more():
    """Sec. 2.4.1: a larger L / l gives the head more time to wind about points."""
    values = [tangling_index(0.8, 2.0, length=L, n_traj=2000, seed=12) for L in (12, 25, 50)]
    for shorter, longer in zip(values, values[1:]):
        assert longer.mean - shorter.mean > 4 * math.hypot(shorter.sem, longer.sem)


def test_critical_gamma_interpolates_in_log_gamma():
    from wormenv.meanfield.tangling import PhaseDiagram
    g = np.array([0.1, 1.0, 10.0])
    mean = np.array([[1.0, 3.0, 4.0],      # crosses halfway between 0.1 and 1 in log
                     [2.5, 3.0, 3.5],      # above at the first gamma
                     [0.5, 1.0, 1.5]])     # never
    d = PhaseDiagram(gammas=g, loop_numbers=np.array([1.0, 2.0, 3.0]), mean=mean,
                     sem=np.zeros_like(mean), noise=0.4, contact=1 / 3, length=25.0,
                     lattice="square", n_traj=2, entropy=0)
    crit = d.critical_gamma()
    assert crit.gamma[0] == pytest.approx(math.sqrt(0.1))
    assert list(crit.side) == [0, -1, 1]
    assert crit.gamma[1] == 0.1 and crit.gamma[2] == 10.0      # the bounds the grid gives
    assert np.all(np.isfinite(crit.gamma))
    np.testing.assert_array_equal(d.tangles(), mean > 2)


def test_progress_bar_path(capsys):
    d = phase_diagram([1.0, 2.0], [2.0], n_traj=20, seed=0, jobs=2, progress=True)
    assert d.mean.shape == (1, 2)
    assert "phase diagram" in capsys.readouterr().err


def test_kernel_releases_the_gil_so_threads_run_in_parallel():
    """phase_diagram's threads use separate cores only if the compiled kernel drops the GIL.
    While another thread runs it, a pure-Python loop here must keep running: held, the GIL
    would stop the loop for the whole call (one gap as long as the call)."""
    import threading
    import time

    from wormenv.meanfield.heads import draw_heading_noise, draw_turning_flips
    from wormenv.meanfield.tangling import _tangled_counts_kernel

    rng = np.random.default_rng(0)
    n, n_steps, dt = 64, 40_000, 0.05
    offsets, flips = draw_turning_flips(rng, 1.0, n_steps * dt, n)
    args = (rng.random((n, 2)), rng.uniform(0, 2 * math.pi, n), np.ones(n), offsets, flips,
            draw_heading_noise(rng, n, n_steps), dt, 1.0, math.sqrt(0.8 * dt), 1.0, 0.0,
            1 / 3, np.empty(n, dtype=np.int64))
    _tangled_counts_kernel(*args)                    # compiled (or loaded) before timing
    done, span = threading.Event(), []

    def work():
        t = time.perf_counter()
        _tangled_counts_kernel(*args)
        span.append(time.perf_counter() - t)
        done.set()

    worker = threading.Thread(target=work)
    # timed from before start(): with the GIL held, this thread would wait in start() or at
    # its next bytecode until the call returned
    longest, last = 0.0, time.perf_counter()
    worker.start()
    while not done.is_set():
        now = time.perf_counter()
        longest, last = max(longest, now - last), now
    worker.join()
    assert longest < 0.5 * span[0], (longest, span)
