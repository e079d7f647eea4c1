"""The paper's verdict carries into WormTangle-v0: gamma = 2 tangles, gamma = 0.1 does not."""
from __future__ import annotations

import numpy as np
import pytest

from benchmarks.bench_envs import late_contact_link
from wormenv.params import preset

UNTANGLED_BAND = 1.3     # the paper's untangled runs have T_c^e < 1.3, tangled ones > 2.3


@pytest.mark.slow
def test_chirality_gait_verdict_over_five_seeds():
    # every worm (the agent through its actions) runs the scripted gait; default kwargs:
    # 8_worms dish, paper-slow, episode alpha t = 100. The paper: gamma = 2 tangles (T_c
    # above 2 by alpha t ~ 100 in the reference run), gamma = 0.1 stays untangled.
    # The agent acts every 64 dt (24 ms, alpha dt_c = 0.2) instead of 16 dt to keep the test
    # short: the simulator's gait for the other worms is unchanged, the agent's flips are
    # quantised to 24 ms (the mean time between flips, 2 pi gamma / alpha, is >= 75 ms). The default control
    # interval: `python -m benchmarks.bench_envs --verdict` (docs/envs.md).
    seeds = range(5)
    control_dt = 64 * preset("paper-slow").dt
    high = [late_contact_link(2.0, s, control_dt=control_dt) for s in seeds]
    low = [late_contact_link(0.1, s, control_dt=control_dt) for s in seeds]
    assert all(r["start"] == 0.0 for r in high + low)          # straight, separate worms
    t_high = np.array([r["late"] for r in high])
    t_low = np.array([r["late"] for r in low])
    # sec. 4 / Fig. S10: untangled runs stay at T_c^e < 1.3, tangled ones rise above it
    assert t_high.mean() > UNTANGLED_BAND > t_low.mean()
    assert t_high.mean() > 2.0 * t_low.mean()
    assert np.count_nonzero(t_high > t_low) >= 4                 # paired, seed by seed
