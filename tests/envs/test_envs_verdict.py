"""The paper's verdict carries into WormTangle-v0: gamma = 2 tangles, gamma = 0.1 does not."""
from __future__ import annotations

import numpy as np
import pytest

from benchmarks.bench_envs import late_contact_link


@pytest.mark.slow
def test_chirality_gait_verdict_over_five_seeds():
    # every worm (the agent through its actions) runs the scripted gait; default kwargs:
    # 8_worms dish, paper-slow, episode alpha t = 100. The paper: gamma = 2 tangles (T_c
    # above 2 by alpha t ~ 100 in the reference run), gamma = 0.1 stays untangled.
    seeds = range(5)
    high = [late_contact_link(2.0, s) for s in seeds]
    low = [late_contact_link(0.1, s) for s in seeds]
    assert all(r["start"] == 0.0 for r in high + low)          # straight, separate worms
    t_high = np.array([r["late"] for r in high])
    t_low = np.array([r["late"] for r in low])
    assert t_high.mean() > 1.0                                   # raised from 0
    assert t_low.mean() < 0.75                                   # not raised
    assert np.count_nonzero(t_high > t_low) >= 4                 # paired, seed by seed
