"""`Simulator.set_params` / `Batch.set_params`: a change of gait (and of dt and material) in
mid-run, as the slow-then-fast runs of Fig. 4E need (benchmarks/fig4_untangling.py)."""
import math

import numpy as np
import pytest

from wormenv.params import preset
from wormenv.sim import Batch, Simulator
from wormenv.sim.drive import flip_probability


def _quiet_drive_sim(**changes):
    # no rotational noise and (practically) no flips: the heading turns at exactly sign * alpha
    return Simulator.from_preset("paper-slow", ic="8_worms", seed=1, gamma=1e4,
                                 drive__rotational_noise=0.0, **changes)


def _headings(sim, n):
    out = [sim.head_state["theta"]]
    for _ in range(n):
        sim.step(1)
        out.append(sim.head_state["theta"])
    return np.array(out)


def test_drive_switch_changes_the_turning_rate_and_flip_rate_at_the_stated_step():
    sim = _quiet_drive_sim()
    alpha, dt = sim.params.drive.alpha, sim.dt
    sign = sim.head_state["sign"]
    before = np.diff(_headings(sim, 10), axis=0)
    np.testing.assert_allclose(before, np.broadcast_to(sign * alpha * dt, before.shape),
                               rtol=0, atol=1e-12)
    switch_step = sim.steps
    sim.set_params(drive__alpha=3.0 * alpha, drive__gamma=0.5, drive__force=40.0)
    assert sim.steps == switch_step
    after = np.diff(_headings(sim, 10), axis=0)
    # the first step after the switch already turns at 3 alpha; headings and signs carry over
    np.testing.assert_allclose(after, np.broadcast_to(sign * 3.0 * alpha * dt, after.shape),
                               rtol=0, atol=1e-12)
    c = sim.consts
    assert c.alpha == pytest.approx(3.0 * alpha)
    assert c.flip_prob == pytest.approx(flip_probability(3.0 * alpha / (2 * math.pi * 0.5), dt))
    assert c.head_force == 40.0
    assert np.all(sim.head_state["force"] == 40.0)
    assert sim.params.drive.gamma == 0.5


def test_set_params_with_the_same_params_continues_bit_identically():
    a = Simulator.from_preset("paper-slow", ic="8_worms", seed=4)
    b = Simulator.from_preset("paper-slow", ic="8_worms", seed=4)
    a.step(40)
    a.set_params(a.params)
    a.step(40)
    b.step(80)
    assert np.array_equal(a.positions, b.positions)
    assert a.time == b.time


def test_slow_to_fast_switch_keeps_time_continuous_speeds_the_heads_up_and_checkpoints(tmp_path):
    sim = Simulator.from_preset("paper-s10", ic="8_worms", seed=2, gamma=1.0)
    dt_slow = sim.dt
    traj_slow = sim.run(200 * dt_slow, every_steps=10)
    t_switch = sim.time
    sim.set_params(preset("paper-fast", drive__gamma=0.2))
    dt_fast = sim.dt
    assert dt_fast == pytest.approx(dt_slow / 10)
    assert "vertex_contact" in sim.active_terms
    traj_fast = sim.run(800 * dt_fast, every_steps=10)
    assert sim.time == pytest.approx(t_switch + 800 * dt_fast, rel=1e-12)
    assert traj_fast.times[0] == pytest.approx(t_switch)
    # the fast drive (q x 20) moves the heads several times faster than the slow one
    v_slow = traj_slow.mean_head_speed()
    v_fast = traj_fast.mean_head_speed(start=len(traj_fast) // 2)
    assert v_fast > 3.0 * v_slow
    # the switched model is what a checkpoint keeps, clock included
    path = sim.save(tmp_path / "switched")
    again = Simulator.load(path)
    assert again.time == sim.time and again.dt == sim.dt
    assert again.params == sim.params
    sim.step(30)
    again.step(30)
    assert np.array_equal(sim.positions, again.positions)
    assert again.time == pytest.approx(t_switch + 830 * dt_fast, rel=1e-12)


def test_bad_params_are_refused_and_leave_the_batch_unchanged():
    batch = Batch.from_preset("paper-slow", ic="8_worms", worlds=2, seed=0)
    dt, params = batch.dt, batch.params
    with pytest.raises(ValueError, match="params must be"):
        batch.set_params({"dt": 1e-5})
    with pytest.raises(ValueError, match="length"):
        batch.set_params(params.replace(worm__length=30.0))
    with pytest.raises(ValueError, match="stability bound"):
        batch.set_params(params.replace(dt=1000 * dt))
    assert batch.dt == dt and batch.params == params
    batch.step(5)
    np.testing.assert_allclose(batch.times, 5 * dt)
    # a reset world starts its clock afresh
    batch.set_params(params.replace(dt=dt / 2))
    batch.step(4)
    np.testing.assert_allclose(batch.times, 5 * dt + 2 * dt)
    batch.reset_world(1, seed=3)
    assert batch.times[1] == 0.0 and batch.times[0] == pytest.approx(7 * dt)
