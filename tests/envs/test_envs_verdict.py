"""The paper's verdict carries into WormTangle-v0: gamma = 2 tangles, gamma = 0.1 does not."""
from __future__ import annotations

import numpy as np
import pytest

from benchmarks.bench_envs import late_contact_link
from wormenv.params import preset

UNTANGLED_BAND = 1.3     # the paper's untangled runs have T_c^e < 1.3, tangled ones > 2.3


@pytest.mark.slow
def test_chirality_gait_verdict_over_eight_seeds():
    # every worm (the agent through its actions) runs the scripted gait; 8_worms dish,
    # paper-slow, the env's default fidelity. Episodes run to alpha t = 300 and T_c is averaged
    # over their last quarter, alpha t = 225-300: eq. 18 takes the equilibrium T_c^e over
    # alpha t > 200, and at alpha t ~ 100 the 8-worm scene still sits at the threshold
    # (docs/sim.md), so the env's default alpha t = 100 is too short for the verdict.
    # The agent acts every 64 dt (24 ms, alpha dt_c = 0.2) instead of 16 dt to keep the test
    # short: the simulator's gait for the other worms is unchanged, the agent's flips are
    # quantised to 24 ms (the mean time between flips, 2 pi gamma / alpha, is >= 75 ms).
    # The 10-seed numbers: `python -m benchmarks.bench_envs --verdict-only` (docs/envs.md).
    seeds = range(8)
    control_dt = 64 * preset("paper-slow").dt
    high = [late_contact_link(2.0, s, alpha_t=300.0, control_dt=control_dt) for s in seeds]
    low = [late_contact_link(0.1, s, alpha_t=300.0, control_dt=control_dt) for s in seeds]
    assert all(r["start"] == 0.0 for r in high + low)          # straight, separate worms
    t_high = np.array([r["late"] for r in high])
    t_low = np.array([r["late"] for r in low])
    # sec. 4 / Fig. S10: untangled runs stay at T_c^e < 1.3, tangled ones rise above it
    assert t_high.mean() > UNTANGLED_BAND > t_low.mean()
    assert t_high.mean() > 2.0 * t_low.mean()
    # paired by seed: single 8-worm runs scatter widely (sd ~1.8 at gamma = 2), so the claim
    # is on the mean difference (> 2 standard errors) and on most pairs, not on every one
    diff = t_high - t_low
    assert diff.mean() > 2.0 * diff.std(ddof=1) / np.sqrt(len(diff))
    assert np.count_nonzero(diff > 0) >= 6


def test_alpha_t_sets_the_episode_length():
    p = preset("paper-slow")
    control_dt = 64 * p.dt
    r = late_contact_link(2.0, 0, alpha_t=3.0, control_dt=control_dt)
    assert abs(r["steps"] - 3.0 / p.drive.alpha / control_dt) <= 1.0
    with pytest.raises(ValueError, match="alpha_t"):
        late_contact_link(2.0, 0, alpha_t=-1.0)
    with pytest.raises(ValueError, match="alpha_t and duration"):
        late_contact_link(2.0, 0, alpha_t=10.0, duration=1.0)
