"""The 21-worm untangle task of train/hyperparams/ppo_untangle21.yml: the gait scan that chose it,
and its evaluation (score = time of the team's success, untangled episodes counted)."""
from __future__ import annotations

import math

import numpy as np
import pytest

import wormenv  # noqa: F401
from train import evaluate, ppo, untangle_scan

STRAIGHT = {"ic": "8_worms", "preset": "paper-slow", "n_worms": 8, "duration": 0.07}


def test_scan_of_separate_worms_succeeds_at_the_first_step_under_every_rule():
    # eight straight worms 4 mm apart: no edge and T_c = 0 from the start, so every rule
    # (no edge at all, none at the most tangled worm, T_c < 1.3) holds after one control step
    r = untangle_scan.scan_gamma(STRAIGHT, 2.0, [0, 1])
    first = r["control_dt"]
    assert r["T_c_start"] == [0.0, 0.0] and r["edges_start"] == [0, 0]
    assert r["t_all"] == pytest.approx([first, first])
    assert r["t_agent"] == pytest.approx([first, first])
    assert untangle_scan.first_time_below(r, 1.3) == pytest.approx(
        [10 * first, 10 * first])                  # the trace keeps every 10th step
    assert r["blowups"] == 0 and r["duration"] >= 0.07


def test_scan_summary_counts_never_reached_at_the_duration_and_pairs_by_seed():
    a = {"t_all": [0.5, math.nan, 0.7], "duration": 1.0}
    b = {"t_all": [math.nan, math.nan, 0.9], "duration": 1.0}
    mean, sem, reached = untangle_scan.summary(a, "t_all")
    assert mean == pytest.approx((0.5 + 1.0 + 0.7) / 3) and reached == 2
    d, d_sem, earlier = untangle_scan.paired(a, b, "t_all")
    assert d == pytest.approx((-0.5 + 0.0 - 0.2) / 3) and earlier == 2
    assert d_sem == pytest.approx(np.std([-0.5, 0.0, -0.2], ddof=1) / math.sqrt(3))


def test_the_untangle_set_is_a_multi_agent_untangle_config():
    config = ppo.make_config("worm_tangle_v0", hyperparams=ppo.HYPERPARAMS.parent
                             / "ppo_untangle21.yml")
    assert config["multi_agent"] and config["env_kwargs"]["task"] == "untangle"
    assert config["env_kwargs"]["success"] == "untangled"
    assert config["gammas"] == [0.2, 2.0]
    assert ppo.score_key_of(config) == "time"             # untangle: the episode's end time
    assert ppo.score_key_of(ppo.make_config("worm_tangle_v0")) == "total_contact_link"


def _fake(times, success, returns):
    """evaluate_policies' per-policy form for three episodes of a worm env."""
    traces = [[{"time": 0.0, "total_contact_link": 5.0, "success": False},
               {"time": t, "total_contact_link": 1.0, "success": ok}]
              for t, ok in zip(times, success)]
    r = evaluate._summarise(list(returns), [1.0] * len(times), traces)
    r["seeds"] = [0, 1, 2]
    return r


def test_a_worm_env_on_the_untangle_task_is_scored_by_its_untangle_time():
    results = {"a": _fake([0.5, 0.9, 1.2], [True, True, False], [3.0, 2.0, 1.0]),
               "b": _fake([0.8, 1.2, 1.2], [True, False, False], [2.0, 1.0, 1.0])}
    kwargs = {"task": "untangle", "success": "untangled"}
    assert evaluate.is_untangle("worm_tangle_v0", kwargs)
    assert not evaluate.is_untangle("worm_tangle_v0", {})
    rows = {r["policy"]: r for r in evaluate.table_rows(results, "worm_tangle_v0", "b", kwargs)}
    assert rows["a"]["score"] == pytest.approx((0.5 + 0.9 + 1.2) / 3)
    assert rows["a"]["diff_score_mean"] == pytest.approx((-0.3 - 0.3 + 0.0) / 3)
    assert rows["a"]["untangled_episodes"] == 2 and rows["b"]["untangled_episodes"] == 1
    assert rows["a"]["time_to_untangle"] == pytest.approx(0.7)
    # the tangle task reads the same episodes by their late T_c
    tangle = {r["policy"]: r for r in evaluate.table_rows(results, "worm_tangle_v0", "b")}
    assert tangle["a"]["score"] == pytest.approx(evaluate._mean(results["a"]["late_T_c"]))
    assert math.isnan(tangle["a"]["untangled_episodes"])
    seeds = evaluate.per_seed(results["a"], "worm_tangle_v0", kwargs)
    assert seeds["score"] == pytest.approx([0.5, 0.9, 1.2])
    assert seeds["time_to_untangle"][2] is None and seeds["return"] == [3.0, 2.0, 1.0]
