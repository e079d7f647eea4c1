"""Env speed: steps per second with default kwargs on one core, and SB3 SubprocVecEnv scaling.

    python -m benchmarks.bench_envs            # all
    python -m benchmarks.bench_envs --quick    # fewer steps
    python -m benchmarks.bench_envs --json out.json
    python -m benchmarks.bench_envs --verdict  # + the gamma = 2 / 0.1 verdict, 10 seeds each
                                               # (episodes to alpha t = 300, eq. 18's window)
    python -m benchmarks.bench_envs --verdict-only --fidelity fast --substeps 1   # retry off

Single-env numbers pin the process to one core (``os.sched_setaffinity``) and step with random
actions after a warm-up (numba compilation and the first reset are excluded). The scaling
numbers run ``n_envs`` copies in stable-baselines3's DummyVecEnv (one process) and SubprocVecEnv
(one process per env, unpinned) and report total env steps per second.
Targets (issue 5): >= 1000 steps/s for MeanFieldTangle-v0 and >= 200 for WormTangle-v0.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import time
from datetime import datetime, timezone

import gymnasium as gym
import numpy as np

from wormenv._validate import check_positive
from wormenv.params import preset

TARGETS = {"MeanFieldTangle-v0": 1000.0, "WormTangle-v0": 200.0}


def make(env_id: str, **kwargs):
    import wormenv  # noqa: F401  (registers the ids, also in subprocesses)

    return gym.make(env_id, **kwargs)


def single_env_rate(env_id: str, steps: int, seed: int = 0) -> dict:
    """Env steps per second of one env on one core, resets included as they fall."""
    env = make(env_id)
    env.action_space.seed(seed)
    env.reset(seed=seed)
    for _ in range(20):                                  # warm-up: compilation, caches
        env.step(env.action_space.sample())
    env.reset(seed=seed + 1)
    resets = 0
    t0 = time.perf_counter()
    for _ in range(steps):
        *_, terminated, truncated, _ = env.step(env.action_space.sample())
        if terminated or truncated:
            env.reset()
            resets += 1
    elapsed = time.perf_counter() - t0
    env.close()
    return {"env": env_id, "steps": steps, "seconds": elapsed, "steps_per_s": steps / elapsed,
            "resets": resets, "target": TARGETS.get(env_id)}


def vec_env_rate(env_id: str, n_envs: int, subproc: bool, steps: int) -> float:
    """Total env steps per second of n_envs copies in a DummyVecEnv or SubprocVecEnv."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    venv = make_vec_env(make, n_envs=n_envs, seed=0,
                        vec_env_cls=SubprocVecEnv if subproc else DummyVecEnv,
                        env_kwargs={"env_id": env_id})
    venv.reset()
    rng = np.random.default_rng(0)
    shape = (n_envs,) + venv.action_space.shape
    for _ in range(10):
        venv.step(rng.uniform(-1, 1, shape).astype(np.float32))
    t0 = time.perf_counter()
    rounds = max(1, steps // n_envs)
    for _ in range(rounds):
        venv.step(rng.uniform(-1, 1, shape).astype(np.float32))
    elapsed = time.perf_counter() - t0
    venv.close()
    return rounds * n_envs / elapsed


def late_contact_link(gamma: float, seed: int, alpha_t: float | None = None,
                      **env_kwargs) -> dict:
    """One WormTangle-v0 episode with every worm (the agent too) on the gamma gait.

    ``alpha_t`` sets the episode's length in units of 1/alpha (``duration = alpha_t / alpha``;
    None: the env's default, alpha t = 100). Returns T_c at the start, its mean over the last
    quarter of the episode (at alpha_t = 300: alpha t = 225-300, inside eq. 18's window
    alpha t > 200 for the equilibrium average T_c^e), the final T_f, whether the simulator blew
    up and how many simulator steps were taken in pieces.
    """
    from agents import ChiralityGait

    if alpha_t is not None:
        if "duration" in env_kwargs:
            raise ValueError("alpha_t and duration: give one of the two")
        alpha = env_kwargs.get("alpha") or preset(env_kwargs.get("preset", "paper-slow")).drive.alpha
        env_kwargs["duration"] = check_positive("alpha_t", alpha_t) / alpha
    env = make("WormTangle-v0", gamma=gamma, **env_kwargs)
    gait = ChiralityGait.for_env(env, gamma, seed=seed)
    _, info = env.reset(seed=seed)
    start = info["total_contact_link"]
    series, done, substepped = [], False, 0
    while not done:
        *_, terminated, truncated, info = env.step(gait.act())
        series.append(info["total_contact_link"])
        substepped += int(info["substepped"])
        done = terminated or truncated
    env.close()
    late = series[-max(1, len(series) // 4):]
    # plain Python scalars: the env's info holds numpy ones, which json cannot write
    return {"gamma": gamma, "seed": seed, "start": float(start), "late": float(np.mean(late)),
            "tangled_fraction": float(info["tangled_fraction"]),
            "unstable": bool(info["unstable"]),
            "steps": len(series), "substepped": substepped}


def verdict(gammas=(2.0, 0.1), seeds=range(10), alpha_t=300.0, **env_kwargs) -> list:
    rows = []
    for gamma in gammas:
        for seed in seeds:
            rows.append(late_contact_link(gamma, seed, alpha_t=alpha_t, **env_kwargs))
            r = rows[-1]
            print(f"gamma {gamma:<5g} seed {seed:<3d} T_c late {r['late']:6.2f}  T_f "
                  f"{r['tangled_fraction']:.3f}  steps {r['steps']:5d}  substepped "
                  f"{r['substepped']}{'  UNSTABLE' if r['unstable'] else ''}", flush=True)
    return rows


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--json", help="write the numbers here")
    parser.add_argument("--verdict", action="store_true",
                        help="also run the gamma = 2 / 0.1 verdict over 10 seeds per fidelity")
    parser.add_argument("--verdict-only", action="store_true",
                        help="only the verdict (no speed runs)")
    parser.add_argument("--fidelity", nargs="+", default=["fast", "paper"],
                        help="fidelity presets of the verdict")
    parser.add_argument("--alpha-t", type=float, default=300.0,
                        help="verdict episode length in alpha t (default 300: the late quarter, "
                             "225-300, lies in eq. 18's window alpha t > 200)")
    parser.add_argument("--substeps", type=int, default=None,
                        help="Fidelity.substeps for the verdict (1: no retry in substeps)")
    args = parser.parse_args(argv)
    n_mf, n_worm = (5000, 300) if args.quick else (30000, 2000)
    cores = sorted(os.sched_getaffinity(0))
    report = {"date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
              "machine": f"{platform.node()}, {os.cpu_count()} cores, {platform.processor()}",
              "single": [], "scaling": []}

    if not args.verdict_only:
        os.sched_setaffinity(0, {cores[0]})
        for env_id, n in (("MeanFieldTangle-v0", n_mf), ("WormTangle-v0", n_worm)):
            r = single_env_rate(env_id, n)
            report["single"].append(r)
            ok = "meets" if r["steps_per_s"] >= r["target"] else "MISSES"
            print(f"{env_id:<20} {r['steps_per_s']:9.0f} steps/s on one core "
                  f"({ok} the target {r['target']:.0f})", flush=True)
        os.sched_setaffinity(0, set(cores))

        n_envs = min(2, len(cores))
        for env_id, n in (("MeanFieldTangle-v0", n_mf), ("WormTangle-v0", n_worm)):
            dummy1 = vec_env_rate(env_id, 1, False, n)
            dummy = vec_env_rate(env_id, n_envs, False, n)
            sub = vec_env_rate(env_id, n_envs, True, n)
            report["scaling"].append({"env": env_id, "n_envs": n_envs, "dummy_1": dummy1,
                                      "dummy": dummy, "subproc": sub, "speedup": sub / dummy1})
            print(f"{env_id:<20} DummyVecEnv x1 {dummy1:8.0f}, x{n_envs} {dummy:8.0f}, "
                  f"SubprocVecEnv x{n_envs} {sub:8.0f} steps/s (x{sub / dummy1:.2f} over one env)",
                  flush=True)
    if args.verdict or args.verdict_only:
        from wormenv.sim.fidelity import FIDELITY_PRESETS

        report["verdict"] = {}
        for fidelity in args.fidelity:
            fid = FIDELITY_PRESETS[fidelity]
            if args.substeps is not None:
                fid = fid.replace(substeps=args.substeps)
            rows = verdict(fidelity=fid, alpha_t=args.alpha_t)
            report["verdict"][fidelity] = rows
            for gamma in (2.0, 0.1):
                late = [r["late"] for r in rows if r["gamma"] == gamma]
                bad = sum(bool(r["unstable"]) for r in rows if r["gamma"] == gamma)
                print(f"{fidelity:<6} gamma {gamma:<4g}: T_c late {np.mean(late):.2f} +- "
                      f"{np.std(late, ddof=1) / np.sqrt(len(late)):.2f} over {len(late)} seeds, "
                      f"{bad} blow-ups", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(report, f, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
