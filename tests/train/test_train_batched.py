"""vec_env: batched — PPO trains on the K worlds of one compiled batch (wormenv.envs.vector)."""
from __future__ import annotations

import json

import numpy as np
import pytest

import wormenv  # noqa: F401
from agents import load_policy
from train import ppo
from train.envs import make_training_env

# a small rod world: 3 worms, episodes of 0.05 s (8 control steps), so a few steps cross an end
SMALL_WORMS = ["env_kwargs.n_worms=3", "env_kwargs.duration=0.05"]


def _run_side_by_side(config: dict, seed: int, steps: int):
    """The same actions into the DummyVecEnv and the batched training env of ``config``."""
    dummy = make_training_env({**config, "vec_env": "dummy"}, seed)
    batched = make_training_env({**config, "vec_env": "batched"}, seed)
    rng = np.random.default_rng(1)
    np.testing.assert_allclose(batched.reset(), dummy.reset(), rtol=1e-6, atol=1e-6)
    ends = 0
    for _ in range(steps):
        actions = rng.uniform(-1, 1, (batched.num_envs,) + batched.action_space.shape)
        actions = actions.astype(np.float32)
        dummy.step_async(actions)
        ob_d, rew_d, done_d, info_d = dummy.step_wait()
        batched.step_async(actions)
        ob_b, rew_b, done_b, info_b = batched.step_wait()
        np.testing.assert_allclose(ob_b, ob_d, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(rew_b, rew_d, rtol=1e-6, atol=1e-7)
        assert np.array_equal(done_b, done_d)
        for k in np.flatnonzero(done_d):
            ends += 1
            np.testing.assert_allclose(info_b[k]["terminal_observation"],
                                       info_d[k]["terminal_observation"], rtol=1e-6, atol=1e-6)
            assert info_b[k]["TimeLimit.truncated"] == info_d[k]["TimeLimit.truncated"]
            # VecMonitor's and Monitor's episode statistics agree
            assert info_b[k]["episode"]["r"] == pytest.approx(info_d[k]["episode"]["r"], abs=1e-5)
            assert info_b[k]["episode"]["l"] == info_d[k]["episode"]["l"]
    dummy.close()
    batched.close()
    return ends


def test_batched_training_env_gives_the_dummy_envs_episodes_mean_field():
    """Same seed, same actions: the batched env is the DummyVecEnv, through an episode end and
    with reward_scale = -1 (the untangling task) applied by both."""
    config = ppo.make_config("MeanFieldTangle-v0", seed=0, overrides=["n_envs=3",
                                                                      "reward_scale=-1"])
    assert _run_side_by_side(config, seed=11, steps=130) == 3      # 100-step episodes


def test_batched_training_env_gives_the_dummy_envs_episodes_rod_world():
    config = ppo.make_config("WormTangle-v0", seed=0, overrides=["n_envs=2"] + SMALL_WORMS)
    assert config["vec_env"] == "batched" and config["threads"] == 1      # the YAML's default
    assert _run_side_by_side(config, seed=4, steps=12) == 2


def test_tiny_batched_run_trains_checkpoints_and_plays_back(tmp_path):
    config = ppo.make_config("WormTangle-v0", seed=2, overrides=[
        "n_envs=2", "n_steps=32", "batch_size=32", "n_epochs=1", "eval_freq=64",
        "eval_episodes=1", "final_eval_episodes=1", "checkpoint_freq=64", "gammas=[2.0]"]
        + SMALL_WORMS)
    config["n_timesteps"] = 128
    run = tmp_path / "run"
    results = ppo.train(config, run)
    assert results["timesteps"] == 128
    assert json.loads((run / "config.json").read_text())["vec_env"] == "batched"
    names = sorted(p.name for p in (run / "checkpoints").iterdir())
    assert names == ["ppo_128_steps.zip", "ppo_64_steps.zip", "ppo_vecnormalize_128_steps.npz",
                     "ppo_vecnormalize_64_steps.npz"]
    # the training episodes reach monitor/ (one VecMonitor file for the batch), each one
    # episode of the env's length
    from train.envs import make_env
    env = make_env("WormTangle-v0", config["env_kwargs"])
    length = env.unwrapped.max_steps
    training = ppo.read_monitor(run)
    assert len(training["returns"]) == 2 * (64 // length)
    assert np.all(np.diff(training["timesteps"]) == length)
    assert list(ppo.read_curve(run)["timesteps"]) == [64, 128]
    policy = load_policy(run)
    obs, _ = env.reset(seed=0)
    assert env.action_space.contains(np.asarray(policy.act(obs), dtype=np.float32))


def test_bad_vec_env_settings_raise_naming_the_key():
    config = ppo.make_config("MeanFieldTangle-v0", seed=0)
    with pytest.raises(ValueError, match="vec_env"):
        make_training_env({**config, "vec_env": "ray"}, 0)
    with pytest.raises(ValueError, match="threads"):
        make_training_env({**config, "vec_env": "batched", "threads": 2}, 0)
    multi = ppo.make_config("worm_tangle_v0", seed=0)
    with pytest.raises(ValueError, match="batched"):
        make_training_env({**multi, "vec_env": "batched"}, 0)
    with pytest.raises(ValueError, match="vec_env"):
        ppo.train({**config, "vec_env": "ray"}, "unused")
