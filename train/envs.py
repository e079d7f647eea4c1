"""The envs that training and evaluation use: single-agent Gymnasium ids and the PettingZoo env.

- :func:`make_env` is ``gymnasium.make`` after registering wormenv's ids, plus the project's
  reward scaling (``reward_scale = -1`` turns MeanFieldTangle-v0 into an untangling task:
  minimise eq. 13's count).
- :func:`make_training_env` builds the vector env of a run: SB3's ``DummyVecEnv`` /
  ``SubprocVecEnv`` of an id, the batched vector env of the id (``vec_env: batched``: all
  ``n_envs`` worlds in one compiled batch, :func:`make_batched_vec_env`), or, for
  ``multi_agent: worm_tangle_v0``, every worm of the PettingZoo env as one sub-env of a shared
  policy (SuperSuit), through :class:`SharedPolicyVecEnv`.
- :class:`SharedPolicyVecEnv` closes two gaps of SuperSuit 3.11's SB3 wrapper:
  it has no ``seed`` (``PPO(seed=...)`` raises AttributeError), and it merges truncation into
  ``done`` without saying so, so PPO would treat the time limit as a terminal state and never
  bootstrap there. Here a time-limit step sets ``info["TimeLimit.truncated"] = True`` (with
  ``terminal_observation``), which SB3's PPO uses to bootstrap from the value of the last state.
"""
from __future__ import annotations

import functools
import operator

import gymnasium as gym
import numpy as np
from supersuit.vector.sb3_vector_wrapper import SB3VecEnvWrapper

MULTI_AGENT_ENVS = ("worm_tangle_v0",)
VEC_ENVS = ("dummy", "subproc", "batched")
# the rod envs' batched worlds step on numba threads; the mean-field heads' loop has none
THREADED_VECTOR_ENVS = ("WormTangle-v0", "WormUntangle-v0")


def make_env(env_id: str, env_kwargs: dict | None = None, render_mode=None,
             reward_scale: float = 1.0):
    """gymnasium.make after registering wormenv's ids (also in a fresh subprocess)."""
    import wormenv  # noqa: F401  (registers the ids)

    env = gym.make(env_id, render_mode=render_mode, **(env_kwargs or {}))
    if float(reward_scale) != 1.0:
        env = gym.wrappers.TransformReward(env, functools.partial(operator.mul,
                                                                  float(reward_scale)))
    return env


def make_parallel_env(env_id: str, env_kwargs: dict | None = None, render_mode=None):
    """A PettingZoo parallel env by name (``worm_tangle_v0``)."""
    if env_id not in MULTI_AGENT_ENVS:
        raise ValueError(f"multi_agent env must be one of {list(MULTI_AGENT_ENVS)}, got {env_id!r}")
    from wormenv.envs import worm_tangle_v0

    return worm_tangle_v0.parallel_env(render_mode=render_mode, **(env_kwargs or {}))


class SharedPolicyVecEnv(SB3VecEnvWrapper):
    """SuperSuit's SB3 vector env with ``seed`` and time-limit truncation.

    Wraps a SuperSuit gymnasium-style vector env (``concat_vec_envs_v1(...,
    base_class="gymnasium")``). Each worm of each copy of the PettingZoo env is one sub-env, so
    one policy acts for all worms (parameter sharing). ``seed(s)`` is applied at the next
    ``reset`` (copy i gets s + i, as SuperSuit's ConcatVecEnv does); a step that ends the
    episode by the time limit carries ``info["TimeLimit.truncated"] = True`` and
    ``info["terminal_observation"]``.
    """

    def __init__(self, venv):
        super().__init__(venv)
        self._seed = None

    def get_attr(self, attr_name, indices=None):
        # SuperSuit's gymnasium ConcatVecEnv has no get_attr, so SB3's wrappers (VecMonitor,
        # VecNormalize) could not read render_mode and warned; it is one for all sub-envs
        if attr_name == "render_mode":
            return [self.render_mode] * len(self._get_indices(indices))
        return super().get_attr(attr_name, indices)

    def seed(self, seed=None):
        # applied at the next reset, as SB3's own VecEnv.seed does
        self._seed = None if seed is None else int(seed)
        return [None if seed is None else int(seed) + i for i in range(self.num_envs)]

    def reset(self, seed=None, options=None):
        if seed is not None:
            self.seed(seed)
        observations, self.reset_infos = self.venv.reset(seed=self._seed)
        self._seed = None
        return observations

    def step_wait(self):
        observations, rewards, terminations, truncations, infos = self.venv.step_wait()
        terminations = np.asarray(terminations, dtype=bool)
        truncations = np.asarray(truncations, dtype=bool)
        for i, info in enumerate(infos):
            # SB3's convention: bootstrap where the episode was cut by the time limit
            info["TimeLimit.truncated"] = bool(truncations[i] and not terminations[i])
        return (observations, np.asarray(rewards, dtype=np.float32),
                terminations | truncations, infos)


def _without_reset_infos(parallel_env):
    """The parallel env with empty reset infos.

    SuperSuit's MarkovVectorEnv merges the infos of the automatic reset into those of the last
    step (``{**step_info, **reset_info}``), so the final ``total_contact_link`` of an episode
    would read as the fresh episode's; with empty reset infos the last step's values survive.
    """
    from pettingzoo.utils.wrappers import BaseParallelWrapper

    class _NoResetInfos(BaseParallelWrapper):
        def reset(self, seed=None, options=None):
            observations, _ = self.env.reset(seed=seed, options=options)
            return observations, {a: {} for a in observations}

    return _NoResetInfos(parallel_env)


def make_shared_policy_vec_env(env_id: str, env_kwargs: dict | None, n_envs: int,
                               num_cpus: int = 0):
    """``n_envs`` copies of the PettingZoo env, every worm a sub-env of one shared policy."""
    import supersuit as ss

    markov = ss.pettingzoo_env_to_vec_env_v1(
        _without_reset_infos(make_parallel_env(env_id, env_kwargs)))
    concat = ss.concat_vec_envs_v1(markov, int(n_envs), num_cpus=int(num_cpus),
                                   base_class="gymnasium")
    return SharedPolicyVecEnv(concat)


def make_batched_vec_env(env_id: str, env_kwargs: dict | None, n_envs: int,
                         threads: int | None = None, reward_scale: float = 1.0):
    """``n_envs`` worlds of ``env_id`` in one compiled batch, as an SB3 ``VecEnv``.

    ``gymnasium.make_vec(env_id, num_envs=n_envs, vectorization_mode="vector_entry_point")``
    (`wormenv.envs.vector`) behind `wormenv.envs.vector.SB3VecEnv`: one ``step`` advances
    every world's physics in one ``Batch.step`` call and their topology in one
    ``batch_tangle_stats`` call. World k seeded with ``s + k`` equals ``gym.make(env_id)``
    reset with ``s + k``, as env k of ``make_vec_env(..., seed=s)``, so the batched and the
    DummyVecEnv training envs give the same episodes. ``threads``: numba threads over the
    worlds (rod envs only; None: ``NUMBA_NUM_THREADS``).
    """
    import wormenv  # noqa: F401  (registers the ids)
    from wormenv.envs.vector import SB3VecEnv

    kwargs = dict(env_kwargs or {})
    if threads is not None:
        if env_id not in THREADED_VECTOR_ENVS:
            raise ValueError(f"threads applies to the batched {list(THREADED_VECTOR_ENVS)} "
                             f"only (no threads in {env_id}'s vector env); got threads={threads!r}")
        kwargs["threads"] = int(threads)
    venv = gym.make_vec(env_id, num_envs=int(n_envs), vectorization_mode="vector_entry_point",
                        **kwargs)
    if float(reward_scale) != 1.0:
        # on the gymnasium side, as make_env scales each single env: no SB3 wrapper level
        # (EvalCallback syncs VecNormalize through the same wrapper levels of the eval env)
        venv = gym.wrappers.vector.TransformReward(
            venv, functools.partial(operator.mul, float(reward_scale)))
    return SB3VecEnv(venv)


def make_training_env(config: dict, seed: int, monitor_dir=None):
    """The vector env of a run config (before VecNormalize)."""
    import os

    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

    n_envs = int(config.get("n_envs", 1))
    kind = config.get("vec_env", "dummy")
    if kind not in VEC_ENVS:
        raise ValueError(f"vec_env must be one of {list(VEC_ENVS)}, got {kind!r}")
    if kind == "batched" and config.get("multi_agent"):
        raise ValueError("vec_env 'batched' is for the single-agent ids; a multi_agent run "
                         "takes 'dummy' or 'subproc'")
    filename = None
    if monitor_dir is not None:
        os.makedirs(monitor_dir, exist_ok=True)
        filename = os.path.join(str(monitor_dir), "vec")
    if kind == "batched":
        venv = make_batched_vec_env(config["env_id"], config.get("env_kwargs"), n_envs,
                                    threads=config.get("threads"),
                                    reward_scale=config.get("reward_scale", 1.0))
        venv = VecMonitor(venv, filename)      # after the scaling: returns as PPO sees them
        venv.seed(int(seed))
        return venv
    if config.get("multi_agent"):
        venv = make_shared_policy_vec_env(config["env_id"], config.get("env_kwargs"), n_envs,
                                          num_cpus=n_envs if kind == "subproc" else 0)
        venv = VecMonitor(venv, filename)
        venv.seed(int(seed))
        return venv
    vec_cls = SubprocVecEnv if kind == "subproc" else DummyVecEnv
    return make_vec_env(make_env, n_envs=n_envs, seed=int(seed), vec_env_cls=vec_cls,
                        monitor_dir=None if monitor_dir is None else str(monitor_dir),
                        env_kwargs={"env_id": config["env_id"],
                                    "env_kwargs": config.get("env_kwargs"),
                                    "reward_scale": config.get("reward_scale", 1.0)})


def policy_spaces(config: dict):
    """(observation space, action space) of the policy a run config trains."""
    if config.get("multi_agent"):
        env = make_parallel_env(config["env_id"], config.get("env_kwargs"))
        agent = env.possible_agents[0]
        spaces = env.observation_space(agent), env.action_space(agent)
    else:
        env = make_env(config["env_id"], config.get("env_kwargs"))
        spaces = env.observation_space, env.action_space
    env.close()
    return spaces


class SeedCycle(gym.Wrapper):
    """Every reset takes the next seed of a fixed list; ``rewind()`` starts the list again.

    The evaluation env of a run: each evaluation plays episode i with ``reset(seed=seeds[i])``,
    the same start states and noise as :func:`train.evaluate.compare` gives every policy.
    """

    def __init__(self, env, seeds):
        super().__init__(env)
        self.seeds = [int(s) for s in seeds]
        if not self.seeds:
            raise ValueError("seeds must not be empty")
        self._next = 0

    def rewind(self) -> None:
        self._next = 0

    def reset(self, *, seed=None, options=None):
        seed = self.seeds[self._next % len(self.seeds)]
        self._next += 1
        return self.env.reset(seed=seed, options=options)
