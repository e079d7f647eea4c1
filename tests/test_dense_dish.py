"""benchmarks/dense_dish.py: the dense 100-worm dish's start and its report of the runs."""
from __future__ import annotations

import json

import numpy as np
import pytest

from benchmarks import dense_dish
from benchmarks.calibrate_speed import worms_in_dish
from wormenv.params import preset


def test_worms_in_dish_packs_columns_inside_the_dish():
    worm = preset("paper-s10").worm
    ic = worms_in_dish(88.0, 100, 3)(worm, np.random.default_rng(0))
    x = ic.positions
    assert x.shape == (100, worm.n_vertices, 3)
    assert np.hypot(x[..., 0], x[..., 1]).max() <= 88.0
    # three blocks of worms side by side in x; inside each, neighbours 2.5 mm apart in y
    mid_y = np.sort(x[:34, worm.n_vertices // 2, 1])
    np.testing.assert_allclose(np.diff(mid_y), 2.5, atol=0.05)   # up to the files' jitter
    with pytest.raises(ValueError):
        worms_in_dish(60.0, 100, 3)(worm, np.random.default_rng(0))    # does not fit


def _record(tmp_path, kind, gamma, seed, **values):
    rec = {"kind": kind, "n_worms": 100, "columns": 3, "dish_radius_mm": 88.0, "q_uN": 48.0,
           "walls": "projection-inelastic", "gamma": gamma, "seed": seed, **values}
    (tmp_path / f"{kind}_{gamma}_{seed}.json").write_text(json.dumps(rec))


def test_report_counts_tangled_runs_and_marks_blow_ups(tmp_path):
    _record(tmp_path, "calibrate", 1.0, 0, head_speed=150.4, spacing=5.21, loop_number=3.42)
    _record(tmp_path, "verdict", 0.5, 0, tce=3.1, tf200=0.4, head_speed=150.0)
    _record(tmp_path, "verdict", 0.5, 1, tce=0.2, tf200=0.0, head_speed=152.0)
    _record(tmp_path, "verdict", 0.5, 2, unstable="at t = 1 s ...")
    text = dense_dish.report(tmp_path)
    assert "| 100 | 88 | 48 | projection-inelastic | 0 | 150.4 | 5.21 | 3.42 |" in text
    row = next(line for line in text.splitlines() if "| 0.5 |" in line)
    assert "3.10, 0.20, U" in row and "| 1/2 |" in row and "| 151.0 |" in row


def test_bad_layout_is_refused(tmp_path):
    with pytest.raises(ValueError, match="--worms"):
        dense_dish.main(["--worms", "0", "--out", str(tmp_path)])
    with pytest.raises(ValueError, match="--dish-radius"):
        dense_dish.main(["--dish-radius", "-3", "--out", str(tmp_path)])
