"""The model shipped in agents/pretrained/ loads weights-only and acts as its README says."""
from __future__ import annotations

import json

import pytest

from agents import load_policy, load_pretrained, pretrained_models
from agents.trained import PRETRAINED_DIR
from train import evaluate

NAME = "meanfield_tangle"


def test_the_pretrained_folder_holds_weights_only_and_a_readme():
    assert NAME in pretrained_models()
    folder = PRETRAINED_DIR / NAME
    names = {p.name for p in folder.iterdir()}
    # no SB3 zip (its data entry is a pickle): weights, config, normaliser if any, README
    assert {"policy.pth", "config.json", "README.md"} <= names <= {
        "policy.pth", "config.json", "README.md", "vecnormalize.npz"}
    assert sum(p.stat().st_size for p in folder.iterdir()) < 300_000
    config = json.loads((folder / "config.json").read_text())
    readme = (folder / "README.md").read_text()
    assert config["env_id"] == "MeanFieldTangle-v0"
    assert "python -m train.ppo" in readme and f"seed {config['seed']}" in readme
    with pytest.raises(ValueError, match="name"):
        load_pretrained("no_such_model")


def test_the_pretrained_policy_beats_the_gamma_2_gait_on_paired_seeds():
    policy = load_pretrained(NAME)
    assert load_policy(PRETRAINED_DIR / NAME).config == policy.config
    seeds = range(10_000, 10_100)          # the README's evaluation seeds
    results = evaluate.evaluate_policies({"pretrained": policy, "gait_gamma_2": 2.0},
                                         {"env_id": "MeanFieldTangle-v0"}, seeds, progress=False)
    rows = {r["policy"]: r for r in evaluate.table_rows(results, "MeanFieldTangle-v0",
                                                        reference="gait_gamma_2")}
    # the final count N, paired by seed: PPO above the gait by more than 2 standard errors
    assert rows["pretrained"]["diff_return_mean"] > 2 * rows["pretrained"]["diff_return_sem"] > 0
