"""Parameter sharing on worm_tangle_v0 through SuperSuit: the two gaps of SuperSuit 3.11 closed."""
from __future__ import annotations

import numpy as np
import torch

from agents.trained import read_policy_weights
from train import ppo
from train.envs import make_shared_policy_vec_env

SMALL = {"n_worms": 2, "max_cycles": 6}
TINY = ["n_steps=12", "batch_size=24", "n_epochs=2", "eval_freq=1000000", "eval_episodes=1",
        "final_eval_episodes=0", "checkpoint_freq=1000000", "gammas=[]",
        "env_kwargs.n_worms=2", "env_kwargs.max_cycles=6"]


def test_two_runs_with_one_seed_give_identical_weights(tmp_path):
    """PPO(seed=...) works on the wrapper (SuperSuit's ConcatVecEnv has no seed) and is exact."""
    weights = []
    for name in ("a", "b", "c"):
        config = ppo.make_config("worm_tangle_v0", seed=11 if name != "c" else 12, overrides=TINY)
        config["n_timesteps"] = 48
        ppo.train(config, tmp_path / name)
        weights.append(read_policy_weights(tmp_path / name / "model.zip"))
    assert weights[0].keys() == weights[1].keys()
    assert all(torch.equal(weights[0][k], weights[1][k]) for k in weights[0])
    assert not all(torch.equal(weights[0][k], weights[2][k]) for k in weights[0])


def test_a_time_limit_step_reaches_ppo_as_truncation():
    venv = make_shared_policy_vec_env("worm_tangle_v0", SMALL, 1)
    assert venv.num_envs == 2           # one sub-env per worm
    venv.seed(3)
    first = venv.reset()
    venv.seed(3)
    assert np.array_equal(venv.reset(), first)          # seed applies at the next reset
    actions = np.zeros((2, venv.action_space.shape[0]), dtype=np.float32)
    for step in range(1, SMALL["max_cycles"] + 1):
        obs, rewards, dones, infos = venv.step(actions)
        if step < SMALL["max_cycles"]:
            assert not dones.any() and not any(i["TimeLimit.truncated"] for i in infos)
    assert dones.all()
    assert all(i["TimeLimit.truncated"] for i in infos)
    assert all("terminal_observation" in i for i in infos)
    # the last step's scores survive SuperSuit's automatic reset (they are not the new episode's)
    assert all("total_contact_link" in i for i in infos)
    venv.close()


def test_ppo_bootstraps_at_the_time_limit(tmp_path):
    """In PPO's rollout buffer the truncated step's reward carries gamma * V(terminal obs)."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecEnvWrapper

    class RecordRewards(VecEnvWrapper):
        def reset(self):
            self.raw, self.truncated = [], []
            return self.venv.reset()

        def step_wait(self):
            obs, rewards, dones, infos = self.venv.step_wait()
            self.raw.append(rewards.copy())
            self.truncated.append([i["TimeLimit.truncated"] for i in infos])
            return obs, rewards, dones, infos

    venv = RecordRewards(make_shared_policy_vec_env("worm_tangle_v0",
                                                    SMALL, 1))
    model = PPO("MlpPolicy", venv, n_steps=SMALL["max_cycles"], batch_size=12, n_epochs=1,
                seed=0, device="cpu")
    model.learn(SMALL["max_cycles"])
    buffer = np.asarray(model.rollout_buffer.rewards)          # (n_steps, n_envs)
    raw = np.asarray(venv.raw)[:SMALL["max_cycles"]]
    truncated = np.asarray(venv.truncated)[:SMALL["max_cycles"]]
    assert truncated[-1].all() and not truncated[:-1].any()
    assert np.allclose(buffer[:-1], raw[:-1])
    assert not np.allclose(buffer[-1], raw[-1])           # value of the cut-off state added


def test_sb3_wrappers_read_render_mode_without_a_warning():
    """VecMonitor and VecNormalize ask every sub-env for render_mode; SuperSuit's ConcatVecEnv
    cannot answer (no get_attr), which SB3 reported as a UserWarning on every training run."""
    import warnings

    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    venv = make_shared_policy_vec_env("worm_tangle_v0", SMALL, 1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        wrapped = VecNormalize(VecMonitor(venv))
    assert wrapped.render_mode is None
    assert venv.get_attr("render_mode") == [None, None]
    wrapped.close()
