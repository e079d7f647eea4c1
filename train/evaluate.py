"""Compare policies on the same seeds: a trained model against the scripted chirality gaits.

    python -m train.evaluate runs/MeanFieldTangle-v0_seed0 --episodes 100 --gammas 0.1 2

Each policy plays episode i with ``env.reset(seed=first_seed + i)`` (and a scripted gait is
reset with the same seed), so the comparison is paired: the same start states, the same noise
realisation wherever the policies agree. Reports the mean return and its standard error, and the
mean of the final values of the env's score keys (``winding_count`` for the mean-field env,
``total_contact_link`` and ``tangled_fraction`` for the worm envs).
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import gymnasium as gym
import numpy as np

SCORE_KEYS = ("winding_count", "total_contact_link", "tangled_fraction", "own_contact_link",
              "success", "unstable")


def make_env(env_id: str, env_kwargs: dict | None = None, render_mode=None):
    """gymnasium.make after registering wormenv's ids (also in a fresh subprocess)."""
    import wormenv  # noqa: F401  (registers the ids)

    return gym.make(env_id, render_mode=render_mode, **(env_kwargs or {}))


def run_episodes(policy, env, seeds) -> dict:
    """Play one episode per seed; return per-episode returns and final score values."""
    returns, finals = [], {k: [] for k in SCORE_KEYS}
    for seed in seeds:
        obs, info = env.reset(seed=int(seed))
        if hasattr(policy, "reset"):
            policy.reset(int(seed))
        total, done = 0.0, False
        while not done:
            action, _ = policy.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, info = env.step(action)
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
        for key in SCORE_KEYS:
            if key in info:
                finals[key].append(float(info[key]))
    out = {"returns": returns, "mean_return": float(np.mean(returns)),
           "sem_return": float(np.std(returns, ddof=1) / math.sqrt(len(returns)))
           if len(returns) > 1 else 0.0,
           "n_episodes": len(returns)}
    for key, values in finals.items():
        if values:
            out[f"mean_final_{key}"] = float(np.mean(values))
    return out


def compare(policies: dict, env_id: str, env_kwargs: dict | None = None, episodes: int = 100,
            first_seed: int = 10_000) -> dict:
    """Evaluate each named policy on the same seeds; policies may be gaits given as floats.

    A float value ``g`` stands for ``agents.ChiralityGait`` with gamma = g in this env.
    """
    from agents import ChiralityGait

    env = make_env(env_id, env_kwargs)
    seeds = range(first_seed, first_seed + episodes)
    results = {}
    try:
        for name, policy in policies.items():
            if isinstance(policy, (int, float)):
                policy = ChiralityGait.for_env(env, float(policy))
            results[name] = run_episodes(policy, env, seeds)
    finally:
        env.close()
    return results


def format_table(results: dict) -> str:
    lines = [f"{'policy':<18} {'return':>16} " + " ".join(
        f"{k:>22}" for k in SCORE_KEYS if any(f'mean_final_{k}' in r for r in results.values()))]
    for name, r in results.items():
        row = f"{name:<18} {r['mean_return']:>9.3f} +- {r['sem_return']:<5.3f}"
        for k in SCORE_KEYS:
            if any(f"mean_final_{k}" in q for q in results.values()):
                row += f" {r.get(f'mean_final_{k}', float('nan')):>22.3f}"
        lines.append(row)
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", help="a run folder written by train.ppo (or its model.zip)")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--first-seed", type=int, default=10_000)
    parser.add_argument("--gammas", type=float, nargs="*", default=[0.1, 2.0])
    parser.add_argument("--out", help="write the results as JSON here")
    args = parser.parse_args(argv)
    from agents import load_policy

    policy = load_policy(args.run)
    env_id = policy.config.get("env_id")
    if env_id is None:
        raise ValueError("run has no config.json naming env_id")
    policies = {"ppo": policy, **{f"gait_gamma_{g:g}": g for g in args.gammas}}
    results = compare(policies, env_id, policy.config.get("env_kwargs"), args.episodes,
                      args.first_seed)
    print(format_table(results))
    if args.out:
        Path(args.out).write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
