"""benchmarks/fig_s10_s11.py: the Fig. S10/S11 analysis of a sweep folder. Synthetic results
with known answers check each of the supplement's three claims as the script counts them, and
the script's own command writes the table, CSV and plot."""
from __future__ import annotations

import csv
import json
import math

import pytest

from benchmarks import fig_s10_s11 as fig

# (ic, gamma, seed, T_c^e, T_f): one run in the supplement's gap (30 worms, gamma 0.5, seed 1)
# and one that breaks eq. 20 (100 worms, gamma 1, seed 0: T_c^e > 2 with T_f < 1/2).
RUNS = [("30_worms", 0.1, 0, 0.2, 0.0), ("30_worms", 0.1, 1, 0.3, 0.1),
        ("30_worms", 0.5, 0, 1.0, 0.2), ("30_worms", 0.5, 1, 1.8, 0.4),
        ("30_worms", 1.0, 0, 3.0, 0.8), ("30_worms", 1.0, 1, 3.4, 0.9),
        ("100_worms", 0.1, 0, 0.1, 0.0), ("100_worms", 1.0, 0, 2.6, 0.3)]


@pytest.fixture
def sweep(tmp_path):
    (tmp_path / "results").mkdir()
    for i, (ic, g, seed, tce, tf) in enumerate(RUNS):
        m = {"tc_e": tce, "tf": tf, "head_speed": 150.0, "spacing": 6.0, "alpha": 8.4,
             "loop_number": 150.0 / (8.4 * 6.0), "unstable": None}
        payload = {"key": f"k{i}", "status": "ok", "label": {"ic": ic, "gamma": g, "seed": seed},
                   "config": {"ic": ic, "gamma": g, "seed": seed}, "measures": m,
                   "timing": {"simulate_s": 1.0}}
        (tmp_path / "results" / f"k{i}.json").write_text(json.dumps(payload))
    (tmp_path / "results" / "k9.json").write_text(json.dumps({"key": "k9", "status": "failed"}))
    return tmp_path


def test_claims_are_counted_as_the_supplement_states_them(sweep):
    runs = fig.load_runs(sweep)
    assert len(runs) == len(RUNS)                      # the failed point is not a run
    claims = fig.check_claims(runs)
    assert [(r["ic"], r["gamma"], r["seed"]) for r in claims["in_gap"]] == [("30_worms", 0.5, 1)]
    assert [(r["ic"], r["gamma"], r["seed"]) for r in claims["tf_disagree"]] == [
        ("100_worms", 1.0, 0)]
    # 30 worms: seed means 0.25, 1.4, 3.2; T_c^e = 2 is crossed between 0.5 and 1 in log gamma
    expected = math.exp(math.log(0.5) + (2 - 1.4) / (3.2 - 1.4) * math.log(2.0))
    assert claims["gamma_c"]["30_worms"] == pytest.approx(expected, rel=1e-12)
    assert claims["gamma_c"]["100_worms"] == pytest.approx(
        math.exp(math.log(0.1) + (2 - 0.1) / (2.6 - 0.1) * math.log(10.0)), rel=1e-12)
    assert fig.crossing_gamma([0.1, 1.0], [0.1, 0.5]) is None     # never tangles


def test_the_command_writes_table_csv_and_plot(sweep, tmp_path, capsys):
    out = tmp_path / "out"
    assert fig.main([str(sweep), "--out", str(out), "--n-traj", "20"]) == 0
    text = capsys.readouterr().out
    assert "1 of 8 runs fall in [1.3, 2.3]" in text and "1 of 8 runs disagree" in text
    with open(out / "fig_s10_s11.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(RUNS)
    assert all(float(r["mf_index"]) >= 0 for r in rows)    # the mean field ran at each (gamma, R)
    assert (out / "fig_s10_s11.png").stat().st_size > 10_000
    assert "| 30 | 0.5 | 2 | 1.40 +- 0.57 | 1.00, 1.80 |" in (out / "fig_s10_s11_table.md").read_text()
