"""The Fig. S12 (OU head force) and Fig. S9 (l_0(t), T_c(r)) benchmarks at a tiny budget,
through their production code (benchmarks/fig_s12_ou.py, benchmarks/fig_s9.py)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from benchmarks import fig_s9, fig_s12_ou as s12
from wormenv.topology import tangle_spacing, tangle_stats


def test_cases_are_the_supplements_panels(reference_dir):
    # the fast cases start from the authors' 21-worm tangle (../shared/reference)
    # Fig. S12D: slow worms, phi / alpha = 1.6; E: fast worms, 0.05; sigma / (q sqrt(2 phi)) = 0.1
    assert {c.phi_over_alpha for c in s12.CASES.values() if c.panel == "D"} == {1.6}
    assert {c.phi_over_alpha for c in s12.CASES.values() if c.panel == "E"} == {0.05}
    sim = s12.make_simulator(s12.CASES["fast_untangling"], "ou", seed=0)
    d = sim.params.drive
    assert d.ou_rate == pytest.approx(0.05 * d.alpha)
    assert d.ou_sigma / (d.force * np.sqrt(2 * d.ou_rate)) == pytest.approx(0.1)
    assert d.gamma == 0.2 and sim.n_worms == 21
    assert s12.make_simulator(s12.CASES["slow_tangling"], "const", seed=0).params.drive.ou_rate == 0
    with pytest.raises(ValueError, match="drive"):
        s12.make_simulator(s12.CASES["slow_tangling"], "lognormal", seed=0)


def test_ou_force_reaches_its_stationary_spread():
    """Eq. 21b: std(Q) / <Q> -> sigma / (q sqrt(2 phi)) = 0.1 at stationarity; with the
    constant drive Q stays exactly q. 8 worms, alpha t 10..40 = 48 OU correlation times."""
    case = s12.Case("test", "paper-s10", "8_worms", 1.0, 1.6, "D", "tangling")
    ou, _ = s12.simulate(case, "ou", seed=0, alpha_t=40.0)
    const, _ = s12.simulate(case, "const", seed=0, alpha_t=12.0)
    q = ou["Q"]["q"]
    assert ou["status"] == "ok"
    assert ou["Q"]["mean"] == pytest.approx(q, rel=0.02)
    assert ou["Q"]["std"] / ou["Q"]["mean"] == pytest.approx(0.1, abs=0.015)
    assert const["Q"]["std"] == 0.0 and const["Q"]["mean"] == q
    # head speeds: positive, finite, std/mean neither 0 nor absurd; histogram holds every sample
    for res in (ou, const):
        sp = res["speed"]
        assert sp["mean"] > 0 and 0.05 < sp["std"] / sp["mean"] < 3.0
        assert sum(sp["hist"]) + sp["over_4"] == sp["n"]
        assert sp["n"] > 0 and sp["n"] % 8 == 0                    # whole samples of 8 heads


def test_fig_s12_main_resumes_and_reports(tmp_path, reference_dir):
    argv = ["--seeds", "0", "--alpha-t", "12", "--cases", "fast_tangling", "--out",
            str(tmp_path), "--no-progress"]
    assert s12.main(argv) == 0
    runs = sorted((tmp_path / "runs").glob("*.json"))
    assert len(runs) == 2
    stamps = [p.stat().st_mtime_ns for p in runs]
    assert s12.main(argv) == 0                                   # resumes: nothing rerun
    assert [p.stat().st_mtime_ns for p in sorted((tmp_path / "runs").glob("*.json"))] == stamps
    summary = json.loads((tmp_path / "summary.json").read_text())
    (row,) = summary["rows"]
    assert row["case"] == "fast_tangling" and row["T_c_e"]["seeds"] == [0]
    const, ou = row["T_c_e"]["const_values"][0], row["T_c_e"]["ou_values"][0]
    assert np.isfinite(const) and np.isfinite(ou)
    assert row["T_c_e"]["diff"][0] == pytest.approx(ou - const)
    assert row["Q_std_over_mean"]["const"][0] < 1e-12 and row["Q_std_over_mean"]["ou"][0] > 0
    # the 21-worm tangle starts tangled and stays so over alpha t = 12 under either drive
    assert const > 2 and ou > 2
    for png in (tmp_path / "img").glob("*.png"):
        assert png.stat().st_size < 300_000
    assert len(list((tmp_path / "img").glob("*.png"))) == 2
    with pytest.raises(ValueError, match="alpha_t"):
        s12.main(["--alpha-t", "5", "--out", str(tmp_path)])


def test_paired_difference_and_its_standard_error():
    def rec(seed, drive, tc):
        return {"config": {"case": {"name": "slow_tangling"}, "drive": drive, "seed": seed},
                "result": {"status": "ok", "value": tc}}
    recs = [rec(0, "const", 1.0), rec(0, "ou", 1.5), rec(1, "const", 2.0), rec(1, "ou", 3.5),
            rec(2, "const", 9.0)]                                    # seed 2 has no OU twin
    p = s12.paired(recs, "slow_tangling", lambda r: r["result"]["value"])
    assert p["seeds"] == [0, 1]
    assert p["diff"][0] == pytest.approx(1.0)
    assert p["diff"][1] == pytest.approx(np.std([0.5, 1.5], ddof=1) / np.sqrt(2))


def test_fig_s9_quick(tmp_path, reference_dir):
    assert fig_s9.main(["--seeds", "0", "--alpha-t", "12", "--out", str(tmp_path),
                        "--cases", "fast_tangling", "slow_tangling", "--no-progress"]) == 0
    summary = json.loads((tmp_path / "fig_s9.json").read_text())
    assert [r["case"] for r in summary["ours"]] == ["slow_tangling", "fast_tangling"]
    for row in summary["ours"]:
        l0 = np.asarray(row["l_0"])
        assert l0.size >= 6 and np.all(np.isfinite(l0)) and np.all(l0 > 0)
        # l_0 is at least the contact distance and below the dish size
        assert np.all(l0 > 0.5) and np.all(l0 < 100.0)
        config = s12.plan([row["case"]], ["const"], [0], 12.0, "paper")[0]
        x = s12.end_state(tmp_path, s12.load_run(tmp_path, config))
        assert l0[-1] == pytest.approx(tangle_spacing(x))
        cluster = fig_s9.touching_cluster(x)
        assert row["cluster_size"] == len(cluster) and 1 <= len(cluster) <= len(x)
        for label, curves in (("all", x), ("cluster", x[cluster])):
            for d in fig_s9.DISTANCES:
                tc = row[f"{label}_{d}"]
                t, radii = np.asarray(tc["t_c"]), np.asarray(tc["radii"])
                assert np.all(np.diff(t) >= 0) and np.all(np.diff(radii) >= 0)  # non-decreasing
                for f in (1.0, 1.25, 2.0):                   # the staircase is T_c at each r
                    want = tangle_stats(curves, f * fig_s9.H, distance=d).total_contact_link
                    assert tc["at"][str(f)] == pytest.approx(want, abs=1e-9)
    fast = summary["ours"][1]
    # the fast gait starts from the authors' tangle: its l_0 starts at eq. 17 of that tangle
    assert fast["l_0"][0] == pytest.approx(3.94, abs=0.01)
    assert fast["all_vertex"]["at"]["1.25"] > 2.0            # and it is still tangled
    ref = summary["authors"]
    if ref is not None:                                      # the authors' stored run
        assert ref["tangle"]["vertex"]["at"]["1.25"] == pytest.approx(4.775, abs=0.005)
        at = ref["tangle"]["vertex"]["at"]
        assert at["1.0"] < 1.0 < 4.0 < at["1.25"]            # Fig. S9E's jump at 1 -> 1.25 h
        assert 2.0 < ref["tangle"]["l_0"] < 5.0              # sec. 2.5: l = 3.3 mm (fast runs)
    for png in ("fig_s9a_l0.png", "fig_s9e_tc_of_r.png"):
        assert (tmp_path / "img" / png).stat().st_size < 300_000
