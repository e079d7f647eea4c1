"""wormenv sweep on a real local Ray with 2 CPUs (one session for the module; no mocks).

The module's tests share one Ray session (starting one takes ~7 s); under pytest-xdist they stay
on one worker (``--dist loadgroup`` in the Makefile).
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from wormenv.sweep import SweepDir, parse_spec, run_sweep
from wormenv.sweep.tasks import run_task

ray = pytest.importorskip("ray", reason="Ray is the optional extra 'cluster' (make test has it)")
pytestmark = pytest.mark.xdist_group("ray")

REPO = Path(__file__).resolve().parents[2]
# 8 worms, fast fidelity, alpha t = 30 (~10 000 steps, ~0.5 s); T_c^e over alpha t > 20 (a
# window of at least 5) here so that a test point is short, T_f read at alpha t = 20.
TINY = {"preset": "paper-slow", "ic": "8_worms", "fidelity": "fast", "t_alpha": 30,
        "equilibrium_alpha_t": 20, "equilibrium_min_window": 5, "sample_alpha_t": 0.5,
        "save_npz": True}


def _spec(grid, fixed=TINY, **extra):
    return parse_spec({"kind": "simulate", "name": "tiny", "fixed": dict(fixed), "grid": grid,
                       **extra})


@pytest.fixture(scope="module")
def ray_session():
    ray.init(num_cpus=2, include_dashboard=False, object_store_memory=100 * 2**20,
             log_to_driver=False)
    yield ray.get_runtime_context().gcs_address
    ray.shutdown()


def _results(out) -> dict:
    return {r["key"]: r for r in SweepDir(out).results()}


def test_ray_results_equal_serial_and_a_changed_grid_runs_only_new_points(tmp_path, ray_session):
    spec = _spec({"gamma": [0.125, 2.0], "seed": [0, 1]})
    serial = run_sweep(spec, tmp_path / "serial", serial=True, progress=False)
    assert len(serial.ran) == 4 and not serial.failed
    summary = run_sweep(spec, tmp_path / "ray", progress=False)
    assert sorted(summary.ran) == sorted(serial.ran) and summary.skipped == 0
    a, b = _results(tmp_path / "serial"), _results(tmp_path / "ray")
    assert set(a) == set(b) and len(a) == 4
    for key in a:
        assert a[key]["measures"] == b[key]["measures"]          # bit for bit, through JSON
        assert b[key]["attempts"] == 1 and b[key]["threads"] == 1 and b[key]["code"]["wormenv"]
        assert b[key]["timing"]["elapsed_s"] > 0 and b[key]["timing"]["cpu_s"] > 0
        with np.load(tmp_path / "serial" / a[key]["files"][0]) as x, \
                np.load(tmp_path / "ray" / b[key]["files"][0]) as y:
            assert np.array_equal(x["positions"], y["positions"])
        m = b[key]["measures"]
        series = m["series"]
        late = np.array(series["alpha_t"]) > 20
        assert m["n_worms"] == 8 and m["tc_e_frames"] == late.sum() >= 19   # every ~0.5 / alpha
        assert abs(m["tf_alpha_t"] - 20) <= 0.5
        assert m["tc_e"] == pytest.approx(np.mean(np.array(series["total_contact_link"])[late]))
    # the two chiralities differ the way the paper says they should, even this early
    gamma_of = {k: r["label"]["gamma"] for k, r in b.items()}
    assert (max(b[k]["measures"]["tc_e"] for k in b if gamma_of[k] == 2.0)
            > max(b[k]["measures"]["tc_e"] for k in b if gamma_of[k] == 0.125))
    assert not list((tmp_path / "ray" / "running").glob("*.json"))
    before = {k: (tmp_path / "ray" / "results" / f"{k}.json").read_bytes() for k in b}
    grown = _spec({"gamma": [0.125, 2.0], "seed": [0, 1, 2]})
    again = run_sweep(grown, tmp_path / "ray", progress=False)
    assert again.skipped == 4 and len(again.ran) == 2
    assert {r["label"]["seed"] for k, r in _results(tmp_path / "ray").items() if k in again.ran} == {2}
    for k, data in before.items():
        assert (tmp_path / "ray" / "results" / f"{k}.json").read_bytes() == data


def _wait_for(predicate, timeout=120.0, every=0.05):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        value = predicate()
        if value:
            return value
        time.sleep(every)
    raise AssertionError("timed out")


def test_a_killed_task_is_retried_and_a_failing_point_is_reported(tmp_path, ray_session):
    # two ordinary points and one whose dt breaks the stability bound: it fails on every try
    spec = _spec([{"gamma": [2.0], "seed": [3, 4]}, {"set": [{"dt": 1.0}]}],
                 fixed={**TINY, "t_alpha": 120, "save_npz": False}, retries=1)
    out = tmp_path / "kill"
    box = {}
    thread = threading.Thread(target=lambda: box.update(s=run_sweep(spec, out, progress=False)))
    thread.start()
    try:
        running = out / "running"

        def an_ordinary_marker():
            for p in running.glob("[!.]*.json"):
                m = json.loads(p.read_text())
                if m["key"] in ordinary:
                    return m
            return None
        ordinary = {p.key for p in spec.points() if "set" not in p.label}
        marker = _wait_for(an_ordinary_marker)
        assert marker["pid"] != os.getpid() and marker["attempt"] == 1
        time.sleep(0.5)                                  # mid-way through its run
        os.kill(marker["pid"], signal.SIGKILL)
    finally:
        thread.join(timeout=300)
    summary = box["s"]
    assert len(summary.ran) == 2 and len(summary.failed) == 1
    results = _results(out)
    killed = results[marker["key"]]
    assert killed["attempts"] == 2 and len(killed["errors"]) == 1
    assert killed["errors"][0]["attempt"] == 1
    other = [r for k, r in results.items() if k != marker["key"]]
    assert [r["attempts"] for r in other] == [1]
    # the retry computes what an undisturbed run computes
    point = next(p for p in spec.points() if p.key == marker["key"])
    assert killed["measures"] == run_task("simulate", point.config).measures
    failure = json.loads((out / "failed" / f"{summary.failed[0]}.json").read_text())
    assert failure["attempts"] == 2 and len(failure["errors"]) == 2
    assert all("dt" in e["message"] for e in failure["errors"])


def test_an_interrupted_sweep_reruns_only_what_is_missing(tmp_path, ray_session):
    # 24 points of ~0.5 CPU s on 2 workers: seconds of work left when the second result lands
    seeds = list(range(10, 22))
    n_points = 2 * len(seeds)
    spec_path = tmp_path / "tiny.yaml"
    spec_path.write_text(yaml.safe_dump({"kind": "simulate", "name": "tiny", "fixed": TINY,
                                         "grid": {"gamma": [0.125, 2.0], "seed": seeds}}))
    out = tmp_path / "int"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(REPO)] + sys.path)}
    # The child gets SIGINT's default action back: a suite started in the background of a
    # non-interactive shell (`make test &`) runs with SIGINT ignored, and the child would
    # inherit that and never see the interrupt (the CI failures of 08:38 and 08:55 UTC).
    proc = subprocess.Popen([sys.executable, "-m", "wormenv.cli", "sweep", str(spec_path),
                             "--out", str(out), "--address", ray_session, "--quiet"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        _wait_for(lambda: len(list((out / "results").glob("[!.]*.json"))) >= 2
                  or proc.poll() is not None, timeout=180)
        proc.send_signal(signal.SIGINT)
        code = proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    log = proc.stdout.read().decode(errors="replace")
    assert code == 130, log                              # the CLI's "interrupted" status
    assert "interrupted" in log
    files = sorted((out / "results").glob("[!.]*.json"))
    assert 2 <= len(files) < n_points, log
    before = {p.name: p.read_bytes() for p in files}
    for data in before.values():
        assert json.loads(data)["status"] == "ok"         # whole files only
    spec = parse_spec(yaml.safe_load(spec_path.read_text()))
    summary = run_sweep(spec, out, progress=False)
    assert summary.skipped == len(before) and len(summary.ran) == n_points - len(before)
    assert len(_results(out)) == n_points
    for name, data in before.items():
        assert (out / "results" / name).read_bytes() == data
    assert not list((out / "running").glob("*.json"))


def test_train_and_evaluate_kinds_run_through_ray(tmp_path, ray_session):
    from wormenv.sweep.report import write_report

    train = parse_spec({"kind": "train", "name": "t", "retries": 0,
                        "fixed": {"env": "MeanFieldTangle-v0", "timesteps": 512,
                                  "eval_episodes": 3, "gammas": [2.0], "n_envs": 2,
                                  "n_steps": 256, "batch_size": 128, "ppo.n_epochs": 1},
                        "grid": {"seed": [0, 1]}})
    s = run_sweep(train, tmp_path / "train", progress=False)
    assert len(s.ran) == 2 and not s.failed
    runs = _results(tmp_path / "train")
    for r in runs.values():
        m = r["measures"]
        assert m["timesteps"] >= 512
        assert m["advantage_vs_gait_gamma_2"] == pytest.approx(
            m["return_ppo"] - m["return_gait_gamma_2"])
        assert any(f.endswith("model.zip") for f in r["files"])
        assert r["config"]["resolved"]["n_epochs"] == 1              # the nested spelling too
        saved = json.loads((tmp_path / "train" / "artifacts" / r["key"] / "results.json")
                           .read_text())
        assert saved["evaluation"]["ppo"]["n_episodes"] == 3
        assert r["timing"]["train_time_s"] > 0
    written = write_report(tmp_path / "train")
    md = (tmp_path / "train" / "report" / "results.md").read_text()
    assert "(2) |" in md and any(p.name == "returns.png" for p in written)
    folders = sorted(str(tmp_path / "train" / "artifacts" / k) for k in runs)
    evaluate = parse_spec({"kind": "evaluate", "name": "e", "retries": 0,
                           "fixed": {"episodes": 2, "gammas": [2.0]},
                           "grid": {"policy": folders}})
    s = run_sweep(evaluate, tmp_path / "eval", progress=False)
    assert len(s.ran) == 2 and not s.failed
    for r in _results(tmp_path / "eval").values():
        assert r["config"]["env"] == "MeanFieldTangle-v0" and len(r["config"]["policy_sha256"]) == 64
        assert r["measures"]["advantage_vs_gait_gamma_2"] == pytest.approx(
            r["measures"]["return_policy"] - r["measures"]["return_gait_gamma_2"])
