"""Sweep files, point keys, atomic writes, the thread rule, serial runs, report and CLI (no Ray)."""
from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from wormenv.cli import main
from wormenv.sweep import SweepDir, load_spec, parse_spec, point_key, run_sweep
from wormenv.sweep.runner import atomic_write_json, limit_threads
from wormenv.sweep.report import write_report

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = REPO / "wormenv" / "sweep" / "examples"
TINY = {"fidelity": "fast", "t_alpha": 30, "equilibrium_alpha_t": 20,
        "equilibrium_min_window": 5}


def test_grid_is_the_product_of_its_lists_and_a_union_of_blocks():
    spec = parse_spec({"kind": "simulate", "fixed": TINY,
                       "grid": [{"gamma": [0.125, 1.0], "seed": [0, 1, 2]}, {"gamma": 2.0}]})
    labels = [p.label for p in spec.points()]
    assert len(labels) == 7 and labels[0] == {"gamma": 0.125, "seed": 0}
    assert labels[-1] == {"gamma": 2.0}
    assert len({p.key for p in spec.points()}) == 7
    assert all(p.config["fidelity"] == "fast" and p.config["t_alpha"] == 30.0
               for p in spec.points())


def test_point_keys_ignore_order_and_int_float_spelling_and_survive_a_new_process():
    a = parse_spec({"kind": "simulate", "fixed": TINY, "grid": {"gamma": [1], "seed": [0]}})
    b = parse_spec({"kind": "simulate", "fixed": dict(reversed(list(TINY.items()))),
                    "grid": {"seed": [0], "gamma": [1.0]}})
    assert a.points()[0].key == b.points()[0].key
    c = parse_spec({"kind": "simulate", "fixed": TINY, "grid": {"gamma": [1.0], "seed": [1]}})
    assert c.points()[0].key != a.points()[0].key
    config = a.points()[0].config
    code = ("import json, sys; from wormenv.sweep import point_key; "
            "print(point_key('simulate', json.loads(sys.argv[1])))")
    env = {**os.environ, "PYTHONHASHSEED": "12345",
           "PYTHONPATH": os.pathsep.join([str(REPO)] + sys.path)}
    other = subprocess.run([sys.executable, "-c", code, json.dumps(config)], env=env,
                           capture_output=True, text=True, check=True).stdout.strip()
    assert other == point_key("simulate", config) == a.points()[0].key


@pytest.mark.parametrize("data, match", [
    ({"kind": "dance"}, "kind"),
    ({"kind": "simulate", "gird": {}}, "unknown keys"),
    ({"kind": "simulate", "grid": {"gamma": []}}, "at least one"),
    ({"kind": "simulate", "fixed": {"seed": 0}, "grid": {"seed": [1]}}, "both fixed"),
    ({"kind": "simulate", "grid": {"colour": ["red"]}}, "unknown settings"),
    ({"kind": "simulate", "grid": {"gamma": [-1.0]}}, "gamma"),
    ({"kind": "simulate", "grid": {"fidelity": ["sloppy"]}}, "fidelity"),
    ({"kind": "simulate", "grid": {"ic": ["9_worms"]}}, "ic"),
    ({"kind": "simulate", "grid": {"ic": ["random:x"]}}, "random"),
    ({"kind": "simulate", "grid": {"measures": [["tc_e", "knots"]]}}, "measures"),
    ({"kind": "simulate", "fixed": {"t_alpha": 150}}, "t_alpha must be >= 300"),
    ({"kind": "simulate", "fixed": {"set": {"worm__colour": 1}}}, "colour"),
    ({"kind": "simulate", "retries": -1}, "retries"),
    ({"kind": "train", "grid": {"ppo.learning_rat": [1e-3]}}, "learning_rat"),
    ({"kind": "train", "grid": {"optimizer": ["adam"]}}, "optimizer"),
    ({"kind": "train", "fixed": {"env": "CartPole-v1"}}, "env"),
    ({"kind": "evaluate", "fixed": {"policy": "no/such/run"}}, "policy"),
    ({"kind": "evaluate", "fixed": {"policy": "gait:2"}}, "env"),
])
def test_bad_sweep_files_raise_value_errors_naming_the_setting(data, match):
    with pytest.raises(ValueError, match=match):
        parse_spec(data).points()


def test_example_sweep_files_parse():
    fig = load_spec(EXAMPLES / "fig_s11_30worms.yaml")
    assert fig.kind == "simulate" and len(fig.points()) == 10
    assert {p.config["ic"] for p in fig.points()} == {"30_worms"}
    train = load_spec(EXAMPLES / "train_meanfield.yaml")
    points = train.points()
    assert len(points) == 6 and {p.config["seed"] for p in points} == {0, 1, 2}
    assert {p.config["resolved"]["learning_rate"] for p in points} == {3e-4, 1e-3}
    assert {p.config["resolved"]["final_eval_episodes"] for p in points} == {100}


def test_atomic_write_keeps_the_old_file_when_the_new_one_cannot_be_written(tmp_path):
    path = atomic_write_json(tmp_path / "r.json", {"a": 1})
    with pytest.raises(ValueError):
        atomic_write_json(path, {"a": float("nan")})     # JSON has no NaN: refused whole
    assert json.loads(path.read_text()) == {"a": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["r.json"]   # no temp file left


def test_thread_rule_sets_numba_threads_to_the_task_cpus():
    import numba

    before, omp = numba.get_num_threads(), os.environ.get("OMP_NUM_THREADS")
    try:
        assert limit_threads(1) == 1 and numba.get_num_threads() == 1
        assert os.environ["OMP_NUM_THREADS"] == "1"
        n = limit_threads(64)
        assert n == numba.config.NUMBA_NUM_THREADS == numba.get_num_threads()
    finally:
        numba.set_num_threads(before)
        if omp is None:
            os.environ.pop("OMP_NUM_THREADS", None)
        else:
            os.environ["OMP_NUM_THREADS"] = omp


def test_serial_cli_run_status_and_report(tmp_path, capsys):
    spec = tmp_path / "s.yaml"
    spec.write_text(json.dumps({"kind": "simulate", "name": "s", "fixed": TINY,
                                "grid": {"gamma": [0.125, 2.0], "seed": [0]}}))
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out), "--serial", "--quiet"]) == 0
    assert "2 computed" in capsys.readouterr().out
    assert main(["sweep", str(spec), "--out", str(out), "--serial", "--quiet"]) == 0
    assert "2 already done, 0 computed" in capsys.readouterr().out
    assert main(["sweep", "status", str(out)]) == 0
    assert "2 done, 0 failed, 0 running, 0 to do" in capsys.readouterr().out
    assert main(["sweep", str(spec), "--out", str(out), "--dry-run"]) == 0
    assert capsys.readouterr().out.count(" done {") == 2
    assert main(["sweep", "report", str(out)]) == 0
    report = out / "report"
    rows = list(csv.DictReader((report / "results.csv").open()))
    assert [float(r["gamma"]) for r in rows] == [0.125, 2.0]
    results = {r["key"]: r for r in SweepDir(out).results()}
    for row in rows:
        assert float(row["tc_e"]) == results[row["key"]]["measures"]["tc_e"]
    md = (report / "results.md").read_text()
    assert "| gamma | n_worms | n | T_c^e |" in md and md.count("| ok |") == 2
    for name in ("tc_e_tf_vs_gamma.png", "tc_t.png"):
        assert (report / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_errors_exit_2_with_a_message(tmp_path, capsys):
    assert main(["sweep", str(tmp_path / "missing.yaml")]) == 2
    assert "spec" in capsys.readouterr().err
    assert main(["sweep", "report", str(tmp_path)]) == 2
    assert "no results" in capsys.readouterr().err
    assert main(["sweep", "report"]) == 2
    (tmp_path / "s.yaml").write_text("kind: train\n")
    out = tmp_path / "o"
    out.mkdir()
    (out / "sweep.yaml").write_text("kind: simulate\n")
    assert main(["sweep", str(tmp_path / "s.yaml"), "--out", str(out), "--serial"]) == 2
    assert "holds a 'simulate' sweep" in capsys.readouterr().err


def test_a_blow_up_is_a_finished_point_with_a_flag(tmp_path):
    # a head force a million times q throws the head vertex past the guard in the first step:
    # the point is finished (a blow-up is deterministic for its seed) and says so, no NaN
    spec = parse_spec({"kind": "simulate", "fixed": {"fidelity": "fast", "t_alpha": 1,
                                                      "measures": ["tc_t", "head_speed"],
                                                      "set": {"drive__force": 1e9}}})
    summary = run_sweep(spec, tmp_path, serial=True, progress=False)
    (result,) = SweepDir(tmp_path).results()
    assert summary.ran == [result["key"]] and not summary.failed
    m = result["measures"]
    assert isinstance(m["unstable"], str) and "step" in m["unstable"]
    assert m["head_speed"] is None and len(m["series"]["alpha_t"]) == 1
    assert m["alpha_t_end"] < 1


def test_a_run_reports_its_spacing_and_loop_number(tmp_path, monkeypatch):
    # eq. 17's l = <l_0> over alpha t in [50, 100] and R = v / (alpha l) (eq. 15); the window
    # is moved to the start so that a short run has one, and l is checked against
    # tangle_spacing of the recorded frames, R against its definition
    import wormenv.sweep.tasks as tasks
    from wormenv.sim import Simulator
    from wormenv.topology import tangle_spacing

    monkeypatch.setattr(tasks, "SPACING_WINDOW", (0.0, 1.0))
    spec = parse_spec({"kind": "simulate", "fixed": {"fidelity": "fast", "t_alpha": 2,
                                                      "sample_alpha_t": 0.25,
                                                      "measures": ["tc_t", "head_speed"]}})
    run_sweep(spec, tmp_path, serial=True, progress=False)
    (result,) = SweepDir(tmp_path).results()
    m = result["measures"]
    alpha_t = np.asarray(m["series"]["alpha_t"])
    spacing = np.asarray(m["series"]["spacing"])
    assert spacing.shape == alpha_t.shape and np.all(spacing > 0)
    sim = Simulator.from_preset("paper-slow", ic="8_worms", seed=0, fidelity="fast")
    assert spacing[0] == pytest.approx(tangle_spacing(sim.positions), rel=1e-12)
    assert m["spacing"] == pytest.approx(spacing[alpha_t <= 1.0].mean(), rel=1e-12)
    assert m["loop_number"] == pytest.approx(m["head_speed"] / (m["alpha"] * m["spacing"]),
                                             rel=1e-12)
    monkeypatch.setattr(tasks, "SPACING_WINDOW", (50.0, 100.0))    # a run too short for it
    run_sweep(parse_spec({"kind": "simulate", "fixed": {"fidelity": "fast", "t_alpha": 1,
                                                        "measures": ["head_speed"]}}),
              tmp_path / "short", serial=True, progress=False)
    (short,) = SweepDir(tmp_path / "short").results()
    assert short["measures"]["spacing"] is None and short["measures"]["loop_number"] is None
