"""benchmarks/fig4_untangling.py (Fig. 4D/E, S14) on its ``--quick`` budget, through ``main``:
the series have the documented columns, the link/writhe measures obey the inequalities that
must hold, the switch cases really change the drive at alpha_slow t = t_slow_alpha, results
resume. No timing is asserted (speed belongs to benchmarks)."""
import csv
import json
import math

import numpy as np
import pytest

from benchmarks import fig4_untangling as fig4
from wormenv.params import preset


@pytest.fixture(scope="module")
def quick(tmp_path_factory, reference_dir):
    out = tmp_path_factory.mktemp("fig4")
    assert fig4.main(["--quick", "--out", str(out), "--no-progress"]) == 0
    with open(out / "fig4_untangling_series.csv") as fh:
        reader = csv.DictReader(fh)
        header = reader.fieldnames
        rows = list(reader)
    return out, header, rows


def _num(rows, key):
    return np.array([float(r[key]) for r in rows], dtype=float)


def test_series_have_the_documented_columns_for_every_case(quick):
    out, header, rows = quick
    assert tuple(header) == fig4.COLUMNS
    assert {r["case"] for r in rows} == set(fig4.CASES)
    assert {r["seed"] for r in rows} == {"0"}
    for name in ("fig4_untangling_tc.png", "fig4_untangling_link_writhe.png",
                 "fig4_untangling_paths.png"):
        assert 0 < (out / name).stat().st_size < 300_000
    def refuse(name):
        raise ValueError(f"not standard JSON: {name}")

    text = (out / "fig4_untangling_summary.json").read_text()
    summary = json.loads(text, parse_constant=refuse)["summary"]   # no NaN / Infinity in it
    assert {s["case"] for s in summary} == set(fig4.CASES)


def test_link_and_writhe_measures_obey_their_inequalities(quick):
    _, _, rows = quick
    t_sw, t_w, t_l = _num(rows, "T_sW"), _num(rows, "T_W"), _num(rows, "T_L")
    assert np.all(np.isfinite(t_sw)) and np.all(np.isfinite(t_l))
    assert np.all(np.abs(t_sw) <= t_w + 1e-12)        # |mean Wr| <= mean |Wr|
    assert np.all(t_l >= 0) and np.all(_num(rows, "T_c") >= 0)
    t_f = _num(rows, "T_f")
    assert np.all((t_f >= 0) & (t_f <= 1))
    # the 21-worm tangle starts tangled (T_c 5.8 at r = 1.25 h; Fig. S9C's 4.8 by vertices)
    start = [r for r in rows if r["case"] == "fast-g0.2"][0]
    assert float(start["T_c"]) > 2 and float(start["alpha_t"]) == fig4.SWITCH_ALPHA_T
    assert float(start["T_c_vertex"]) == pytest.approx(4.8, abs=0.05)


@pytest.mark.parametrize("case", ["switch-g0.2", "switch-g2"])
def test_the_switch_changes_the_drive_at_the_stated_time(quick, case):
    out, _, csv_rows = quick
    assert len([r for r in csv_rows if r["case"] == case]) > 4
    result = json.loads((out / f"{case}_s0.json").read_text())
    rows = result["rows"]                       # full precision (the CSV keeps 5 digits)
    slow, fast = preset("paper-s10"), preset("paper-fast")
    phases = [r["phase"] for r in rows]
    k = phases.index("fast")
    assert set(phases[:k]) == {"slow"} and set(phases[k:]) == {"fast"}
    assert all(float(r["alpha"]) == slow.drive.alpha for r in rows[:k])
    assert all(float(r["alpha"]) == pytest.approx(fast.drive.alpha) for r in rows[k:])
    assert all(float(r["gamma"]) == fig4.SLOW_GAMMA_TANGLE for r in rows[:k])
    assert all(float(r["gamma"]) == fig4.CASES[case]["gamma"] for r in rows[k:])
    t_switch = result["switch_time_s"]
    steps = int(math.ceil(1.0 / (slow.drive.alpha * slow.dt * fig4.SLOW_HEAD_STRIDE) - 1e-9))
    assert t_switch == pytest.approx(steps * fig4.SLOW_HEAD_STRIDE * slow.dt, rel=1e-12)
    assert float(rows[k - 1]["t_s"]) == pytest.approx(t_switch, rel=1e-12)   # last slow row
    assert float(rows[k]["t_s"]) > t_switch
    # on Fig. 4E's axis: alpha_slow t up to the switch, then alpha_fast (t - t_switch) on top
    a = _num(rows, "alpha_t")
    t = _num(rows, "t_s")
    np.testing.assert_allclose(a[:k], slow.drive.alpha * t[:k], rtol=1e-9)
    np.testing.assert_allclose(a[k:] - a[k - 1], fast.drive.alpha * (t[k:] - t_switch), rtol=1e-9)
    # the fast drive really drives: heads move several times faster after the switch
    v = _num(rows, "head_speed")
    assert np.nanmean(v[k:]) > 2.5 * np.nanmean(v[1:k])
    assert result["dt_fast"] == pytest.approx(fast.dt)


def test_results_resume_and_a_new_budget_reruns(quick):
    out, _, _ = quick
    path = out / "fast-g2_s0.json"
    before = path.stat().st_mtime_ns
    assert fig4.main(["--quick", "--out", str(out), "--no-progress", "--cases", "fast-g2"]) == 0
    assert path.stat().st_mtime_ns == before
    assert fig4.main(["--quick", "--out", str(out), "--no-progress", "--cases", "fast-g2",
                      "--t-alpha", "1"]) == 0
    assert json.loads(path.read_text())["budget"]["t_alpha"] == 1.0


def test_head_speed_of_a_circling_head_matches_the_chord_formula():
    # a head on a circle at speed v turning at alpha: frames lag L apart see the chord,
    # 2 sin(alpha L / 2) / (alpha L) of the arc; the velocities see v exactly
    v, alpha, dt = 900.0, 250.0, 2e-4
    t = np.arange(4000) * dt
    radius = v / alpha
    heads = np.stack([radius * np.cos(alpha * t), radius * np.sin(alpha * t), 0 * t], -1)
    record = {"heads": heads[:, None, :], "speed": np.full((len(t), 1), v), "dt": dt,
              "alpha": alpha, "skip": 0.0}
    out = fig4.head_speeds(record, lags=(1, 5, 40))
    assert out["v_velocity"] == pytest.approx(v)
    for lag in (1, 5, 40):
        x = alpha * lag * dt
        assert out[f"v_{lag * dt * 1e3:.3g}ms"] == pytest.approx(v * 2 * math.sin(x / 2) / x,
                                                                 rel=1e-9)
    assert out["v_8ms"] < 0.99 * v          # coarse frames bias a turning head's speed low


def test_bad_budgets_are_refused():
    with pytest.raises(ValueError, match="t-alpha"):
        fig4.main(["--quick", "--t-alpha", "0", "--out", "unused"])


def test_a_run_that_blows_up_is_recorded_and_the_others_go_on(tmp_path, monkeypatch,
                                                             reference_dir):
    from wormenv.errors import SimulationUnstable

    real = fig4.run_phase

    def run_phase(sim, *a, **k):
        if sim.params.drive.gamma == 2.0:
            raise SimulationUnstable("at t = 0 s a vertex would move too far (test)")
        return real(sim, *a, **k)

    monkeypatch.setattr(fig4, "run_phase", run_phase)
    assert fig4.main(["--quick", "--out", str(tmp_path), "--no-progress",
                      "--cases", "fast-g2", "fast-g0.2"]) == 0
    bad = json.loads((tmp_path / "fast-g2_s0.json").read_text())
    assert "test" in bad["unstable"] and bad["rows"] == []
    good = json.loads((tmp_path / "fast-g0.2_s0.json").read_text())
    assert "unstable" not in good and len(good["rows"]) > 2
    summary = json.loads((tmp_path / "fig4_untangling_summary.json").read_text())["summary"]
    assert [s["case"] for s in summary] == ["fast-g0.2"]
