"""train.ppo / train.evaluate / agents loaders: the pipeline writes and reloads a run."""
from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

import wormenv  # noqa: F401
from agents import ChiralityGait, load_policy
from train import evaluate, ppo


def test_hyperparams_cover_every_registered_env_and_reject_unknown():
    for env_id in ("MeanFieldTangle-v0", "WormTangle-v0", "WormUntangle-v0"):
        config = ppo.load_hyperparams(env_id)
        assert config["n_timesteps"] > 0 and "learning_rate" in config["ppo"]
    with pytest.raises(ValueError, match="env"):
        ppo.load_hyperparams("CartPole-v1")
    assert ppo.load_hyperparams("MeanFieldTangle-v0", overrides=["ppo.gamma=0.9"])["ppo"]["gamma"] == 0.9


def test_tiny_training_run_writes_config_seed_results_and_a_loadable_model(tmp_path):
    run = ppo.train("MeanFieldTangle-v0", seed=7, out=tmp_path / "run", timesteps=1024,
                    overrides=["n_envs=2", "ppo.n_steps=256", "ppo.batch_size=128",
                               "ppo.n_epochs=2"], eval_episodes=3, gammas=(2.0,), verbose=-1)
    config = json.loads((run / "config.json").read_text())
    results = json.loads((run / "results.json").read_text())
    assert config["seed"] == 7 and config["env_id"] == "MeanFieldTangle-v0"
    assert config["n_envs"] == 2 and "stable_baselines3" in config["versions"]
    assert results["timesteps"] >= 1024
    assert set(results["evaluation"]) == {"ppo", "gait_gamma_2"}
    assert results["evaluation"]["ppo"]["n_episodes"] == 3
    policy = load_policy(run)
    assert policy.config["seed"] == 7
    env = gym.make("MeanFieldTangle-v0")
    obs, _ = env.reset(seed=0)
    action = policy.act(obs)
    assert env.action_space.contains(np.asarray(action, dtype=np.float32))
    # the evaluation CLI reads the run folder and compares on the same seeds
    out = tmp_path / "eval.json"
    assert evaluate.main([str(run), "--episodes", "2", "--gammas", "0.1", "--out", str(out)]) == 0
    table = json.loads(out.read_text())
    assert set(table) == {"ppo", "gait_gamma_0.1"} and table["ppo"]["n_episodes"] == 2


def test_paired_evaluation_is_reproducible():
    a = evaluate.compare({"g": 2.0}, "MeanFieldTangle-v0", episodes=4)
    b = evaluate.compare({"g": 2.0}, "MeanFieldTangle-v0", episodes=4)
    assert a["g"]["returns"] == b["g"]["returns"]


def test_load_policy_rejects_a_missing_model(tmp_path):
    with pytest.raises(ValueError, match="path"):
        load_policy(tmp_path)


def test_gait_rejects_bad_arguments():
    with pytest.raises(ValueError, match="gamma"):
        ChiralityGait(0.0, [1.0])
    with pytest.raises(ValueError, match="action_template"):
        ChiralityGait(1.0, [])
