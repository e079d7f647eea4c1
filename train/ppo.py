"""Train PPO (stable-baselines3) on a wormenv env; one readable entry point, RL-Zoo style.

    python -m train.ppo --env MeanFieldTangle-v0 --seed 0
    python -m train.ppo --env MeanFieldTangle-v0 --timesteps 2000 --out /tmp/run

Hyperparameters come from ``train/hyperparams/ppo.yml`` (the block named by the env id;
``--set key=value`` overrides one, e.g. ``--set ppo.learning_rate=1e-3``). Every run writes, in
its folder: ``config.json`` (env id and kwargs, hyperparameters, seed, versions, command),
``model.zip``, ``results.json`` (training time and a paired evaluation of the trained policy
against the scripted chirality gaits on the same seeds) and SB3's monitor logs.
"""
from __future__ import annotations

import argparse
import copy
import json
import platform
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import yaml

from wormenv.envs.cli import parse_assignment

HYPERPARAMS = Path(__file__).resolve().parent / "hyperparams" / "ppo.yml"


def load_hyperparams(env_id: str, path=HYPERPARAMS, overrides=()) -> dict:
    """The env's block of the YAML file with ``key.sub=value`` overrides (values parsed as YAML)."""
    table = yaml.safe_load(Path(path).read_text())
    if env_id not in table:
        raise ValueError(f"env must be one of {sorted(table)} (blocks of {path}), got {env_id!r}")
    config = copy.deepcopy(table[env_id])
    for item in overrides:
        key, value = parse_assignment(item)
        node = config
        *parents, leaf = key.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    return config


def _versions() -> dict:
    import gymnasium
    import numpy
    import stable_baselines3
    import torch

    import wormenv

    return {"python": platform.python_version(), "wormenv": wormenv.__version__,
            "gymnasium": gymnasium.__version__, "stable_baselines3": stable_baselines3.__version__,
            "torch": torch.__version__, "numpy": numpy.__version__,
            "machine": f"{platform.node()} ({platform.processor() or platform.machine()})"}


def train(env_id: str, seed: int = 0, out=None, timesteps: int | None = None,
          overrides=(), eval_episodes: int | None = None, gammas=(0.1, 2.0),
          hyperparams=HYPERPARAMS, verbose: int = 0) -> Path:
    """Train, save and evaluate; returns the run folder."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    from train.evaluate import compare, format_table, make_env

    config = load_hyperparams(env_id, hyperparams, overrides)
    if timesteps is not None:
        config["n_timesteps"] = int(timesteps)
    if eval_episodes is not None:
        config["eval_episodes"] = int(eval_episodes)
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    run = Path(out) if out else Path("runs") / f"{env_id}_seed{seed}_{stamp}"
    run.mkdir(parents=True, exist_ok=True)
    record = {"env_id": env_id, "seed": int(seed), "started": stamp, "command": sys.argv,
              "versions": _versions(), **config}
    (run / "config.json").write_text(json.dumps(record, indent=2))

    torch.set_num_threads(1)     # small MLPs: threads cost more than they save on 2 cores
    vec_cls = SubprocVecEnv if config.get("vec_env") == "subproc" else DummyVecEnv
    venv = make_vec_env(make_env, n_envs=int(config["n_envs"]), seed=int(seed),
                        vec_env_cls=vec_cls, monitor_dir=str(run / "monitor"),
                        env_kwargs={"env_id": env_id, "env_kwargs": config.get("env_kwargs")})
    model = PPO(config.get("policy", "MlpPolicy"), venv, seed=int(seed), verbose=verbose,
                device="cpu", policy_kwargs=config.get("policy_kwargs"), **config["ppo"])
    t0 = time.perf_counter()
    model.learn(total_timesteps=int(config["n_timesteps"]), progress_bar=False)
    train_time = time.perf_counter() - t0
    venv.close()
    model.save(run / "model.zip")

    from agents import TrainedPolicy

    policies = {"ppo": TrainedPolicy(model), **{f"gait_gamma_{g:g}": float(g) for g in gammas}}
    evaluation = compare(policies, env_id, config.get("env_kwargs"),
                         int(config.get("eval_episodes", 100)))
    results = {"train_time_s": train_time, "timesteps": int(model.num_timesteps),
               "steps_per_s": model.num_timesteps / train_time,
               "eval_first_seed": 10_000, "evaluation": evaluation,
               "finished": datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")}
    (run / "results.json").write_text(json.dumps(results, indent=2))
    if verbose >= 0:
        print(f"{env_id}: {model.num_timesteps} steps in {train_time:.1f} s -> {run}")
        print(format_table(evaluation))
    return run


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="MeanFieldTangle-v0")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--timesteps", type=int, help="overrides n_timesteps of the YAML")
    parser.add_argument("--eval-episodes", type=int)
    parser.add_argument("--gammas", type=float, nargs="*", default=[0.1, 2.0],
                        help="scripted gaits to compare with")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--hyperparams", default=str(HYPERPARAMS))
    parser.add_argument("--out", help="run folder (default runs/<env>_seed<seed>_<time>)")
    parser.add_argument("--verbose", type=int, default=0)
    args = parser.parse_args(argv)
    train(args.env, args.seed, args.out, args.timesteps, args.set, args.eval_episodes,
          args.gammas, args.hyperparams, args.verbose)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
