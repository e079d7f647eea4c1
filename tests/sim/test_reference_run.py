"""The reference run, statistically: paper-slow, 8_worms, gamma = 2, 40 000 steps of 0.373 ms.

The full validation over sixteen seeds is ``benchmarks/validate_reference.py`` (numbers in
docs/sim.md); here the first two seeds (0 and 1) run the whole 40 000 steps (alpha t = 126) and
are held to the reference README's numbers and to the statistics of the authors' stored run of
the same setup. Single runs scatter widely in T_c (0.0 to 5.1 at the end over sixteen seeds,
mean 1.97 +- 0.43; the authors' two runs 2.45 and 4.98), so the tangling bar here is on the
two-seed mean over the last quarter of the run.
"""
from __future__ import annotations

import numpy as np
import pytest

from wormenv.io import read_centrelines
from wormenv.params import preset
from wormenv.sim import Simulator

STEPS = 40_000
FRAME_STEPS = 200            # 75 ms between frames, as the stored run (201 frames)
REFERENCE_SPEED = 111.0      # mm/s, reference README


@pytest.fixture(scope="module")
def runs():
    out = []
    for seed in (0, 1):
        sim = Simulator.from_preset("paper-slow", ic="8_worms", gamma=2.0, seed=seed,
                                    fidelity="paper")
        assert sim.dt == pytest.approx(3.7268e-4, rel=1e-4)
        out.append((sim, sim.run(STEPS * sim.dt, every_steps=FRAME_STEPS)))
    return out


@pytest.fixture(scope="module")
def stored(reference_dir):
    data = read_centrelines(reference_dir / "results" / "worm_sim_output.mat")
    frame_dt = STEPS * preset("paper-slow").dt / (data.n_frames - 1)
    return data.positions, frame_dt


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1])
def test_head_speed_strain_and_dish(runs, seed):
    sim, traj = runs[seed]
    assert len(traj) == STEPS // FRAME_STEPS + 1
    speed = traj.mean_head_speed()
    assert abs(speed - REFERENCE_SPEED) < 0.15 * REFERENCE_SPEED, speed
    strain = traj.edge_strain()
    assert 0.005 < strain[len(strain) // 2:].mean() < 0.02
    r = np.hypot(traj.positions[..., 0], traj.positions[..., 1])
    h = sim.params.worm.radius
    assert r.max() < sim.scene.dish_radius + 0.2 * h
    if "floor:projection" in sim.active_terms:
        # the authors' floor pushes a point up by a tenth of its depth per step: their stored
        # run reaches z = -0.085 mm = -0.17 h, with 5 % of its vertices below z = h
        assert traj.positions[..., 2].min() > -0.5 * h
        assert (traj.positions[..., 2] < h).mean() < 0.15
    else:
        assert traj.positions[..., 2].min() > 0.5 * h
    assert np.all(np.isfinite(sim.velocities))


@pytest.mark.slow
def test_worms_tangle(runs):
    """T_c at r = 1.25 h starts at 0 and rises above 1 on average over the last quarter of the
    two runs (sixteen seeds in the benchmark: mean 1.97 at the end, above 2 in 7 of 16)."""
    late = []
    for _, traj in runs:
        stats = traj.tangle_stats(frames=10)           # every 0.75 s
        assert stats["T_c"][0] == 0.0
        assert stats["T_f"].max() > 0.0                # every run forms a cluster of >= 3
        late.append(stats["T_c"][3 * len(stats["T_c"]) // 4:].mean())
    assert np.mean(late) > 1.0, late


@pytest.mark.slow
@pytest.mark.reference
def test_statistics_match_the_stored_run(runs, stored):
    _, traj = runs[0]
    positions, frame_dt = stored
    assert positions.shape == traj.positions.shape
    assert frame_dt == pytest.approx(traj.times[1] - traj.times[0], rel=1e-3)
    stored_speed = np.linalg.norm(np.diff(positions[:, :, -1], axis=0), axis=-1).mean() / frame_dt
    assert traj.mean_head_speed() == pytest.approx(stored_speed, rel=0.15)
    edges = np.linalg.norm(np.diff(positions, axis=2), axis=-1).mean()
    ours = traj.edge_lengths().mean()
    assert abs(ours - edges) < 0.005 * edges            # within half a percent of strain
    # the worms pile up: the stored run's mean height rises from 1.0 to 7.6 mm
    z_stored = positions[-1, ..., 2].mean()
    z_ours = traj.positions[-1, ..., 2].mean()
    assert traj.positions[0, ..., 2].mean() == pytest.approx(positions[0, ..., 2].mean(), abs=0.3)
    assert 0.6 * z_stored < z_ours < 1.4 * z_stored, (z_ours, z_stored)
