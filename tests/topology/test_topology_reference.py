"""The authors' data (../shared/reference/tangle_code): T_c of the stored run and the 21-worm
tangle (reference/README.md, supplement Fig. S9E). Skipped, with the reason, without ../shared."""
from __future__ import annotations

import numpy as np
import pytest

from wormenv.io import read_centrelines
from wormenv.params import WormParams
from wormenv.topology import pair_distances, tangle_spacing, tangle_stats

pytestmark = pytest.mark.reference
H = WormParams().radius
R = WormParams().link_contact_radius            # 1.25 h


@pytest.fixture(scope="module")
def stored_run(reference_dir):
    return read_centrelines(reference_dir / "results" / "worm_sim_output.mat").positions


def test_stored_run_tangles_from_zero_to_about_two_and_a_half(stored_run):
    assert stored_run.shape == (201, 8, 42, 3)
    t_c = np.array([tangle_stats(stored_run[k], R).total_contact_link for k in range(0, 201, 5)])
    assert t_c[0] == 0.0                         # straight, parallel worms
    assert t_c[:16].mean() < 0.6                 # untangled over the first 40 % of the run
    late = [tangle_stats(stored_run[k], R) for k in range(190, 201)]
    assert 2.2 < np.mean([s.total_contact_link for s in late]) < 2.7
    last = late[-1]
    assert last.total_contact_link == pytest.approx(2.45, abs=0.05)
    assert last.tangled_fraction == 0.75 and last.mean_degree == 2.0   # reference/README.md
    # with r = h the same frames stay near 0 (the threshold matters: sec. 2.2.1)
    assert np.mean([tangle_stats(stored_run[k], H).total_contact_link
                    for k in range(190, 201)]) < 0.5


def test_tangled_ic_jumps_between_h_and_one_and_a_quarter_h(reference_dir):
    worms = read_centrelines(reference_dir / "initial_conditions" / "21_worms_tangled_IC.mat")
    frame = worms.positions[0]
    assert frame.shape == (21, 42, 3)
    low = tangle_stats(frame, H)
    high = tangle_stats(frame, R)
    assert low.total_contact_link < 1.0 < 4.0 < high.total_contact_link
    assert high.tangled_fraction == 1.0 and low.tangled_fraction < 0.5
    # the jump is the contact distance of the simulated worms, 2 h_eff: most touching pairs sit
    # just below 2.5 h apart
    _, dist = pair_distances(frame, 2 * R)
    assert np.mean((dist > 2 * H) & (dist < 2 * R)) > 0.5
    # heads sit a few radii from the rest of the tangle (sec. 2.4.4: l of 7-10 h for the
    # equilibrated tight tangles of the paper; this cluster is tighter)
    assert 2 * H < tangle_spacing(frame) < 10 * H


def test_hundred_worm_start_is_untangled(reference_dir):
    frame = read_centrelines(reference_dir / "initial_conditions" / "100_worms.mat").positions[0]
    s = tangle_stats(frame)
    assert frame.shape[0] == 100 and s.total_contact_link == 0.0 and len(s.touching) == 0
