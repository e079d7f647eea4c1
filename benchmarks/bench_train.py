"""PPO training speed on each kind of training env: env steps per second inside ``model.learn``.

    python -m benchmarks.bench_train                        # WormTangle-v0, dummy vs batched
    python -m benchmarks.bench_train --env MeanFieldTangle-v0 --seconds 10 --rounds 2
    python -m benchmarks.bench_train --json out.json

Each variant trains PPO with the env's block of ``train/hyperparams/ppo.yml`` (its ``n_envs``,
``n_steps``, network, VecNormalize; one torch thread) through the production path
(``train.ppo.make_config``, ``train.envs.make_training_env``, ``train.ppo.ppo_kwargs``), with
``vec_env`` set to

- ``dummy``: SB3's ``DummyVecEnv`` of ``n_envs`` single envs (``gym.make``);
- ``batched``: the id's vector env, all ``n_envs`` worlds in one compiled batch (``threads=1``
  for the rod envs).

Both get one core (``sched_setaffinity``, ``NUMBA_NUM_THREADS=1``, ``OMP_NUM_THREADS=1``), each
in its own subprocess, ``--rounds`` times alternating; the best round counts (the machine is
shared: the best is the least disturbed). Timed from the start of the second rollout (numba
compilation, start-up and the first update left out) for ``--seconds``: env steps per wall
second, rollouts and PPO updates together, and per CPU second with the share of the core the
variant got (CPU s / wall s).
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from datetime import datetime, timezone

VARIANTS = ("dummy", "batched")
ENVS = ("WormTangle-v0", "WormUntangle-v0", "MeanFieldTangle-v0")


def _measure(env_id: str, variant: str, seconds: float) -> dict:
    """Env steps per second of PPO training on one kind of env (run in the subprocess)."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.trained import build_policy_kwargs
    from train import ppo
    from train.envs import THREADED_VECTOR_ENVS, make_training_env

    torch.set_num_threads(1)
    config = ppo.make_config(env_id, seed=0, overrides=[f"vec_env={variant}"])
    config["threads"] = 1 if (variant == "batched" and env_id in THREADED_VECTOR_ENVS) else None
    venv = make_training_env(config, 0)
    norm = ppo.normalize_kwargs(config)
    if norm is not None:
        venv = VecNormalize(venv, **norm)
    model = PPO(config.get("policy", "MlpPolicy"), venv, seed=0, device="cpu",
                policy_kwargs=build_policy_kwargs(config.get("policy_kwargs")),
                **ppo.ppo_kwargs(config))

    class Clock(BaseCallback):
        """Starts the clock at the second rollout; stops learning after ``seconds``."""

        rollouts, t0, c0, steps0, t1, c1, steps1 = 0, None, None, 0, None, None, 0

        def _on_rollout_start(self) -> None:
            self.rollouts += 1
            if self.rollouts == 2:
                self.t0, self.c0 = time.perf_counter(), time.process_time()
                self.steps0 = self.num_timesteps

        def _on_step(self) -> bool:
            if self.t0 is None:
                return True
            now = time.perf_counter()
            if now - self.t0 < seconds:
                return True
            self.t1, self.c1, self.steps1 = now, time.process_time(), self.num_timesteps
            return False

    clock = Clock()
    model.learn(total_timesteps=10**9, callback=clock)
    venv.close()
    steps, wall, cpu = clock.steps1 - clock.steps0, clock.t1 - clock.t0, clock.c1 - clock.c0
    return {"env": env_id, "variant": variant, "n_envs": int(config["n_envs"]),
            "n_steps": int(config["n_steps"]), "env_steps": steps, "seconds": wall,
            "steps_per_s": steps / wall, "cpu_seconds": cpu, "steps_per_cpu_s": steps / cpu,
            "cpu_share": cpu / wall}


def _run_variant(env_id: str, variant: str, seconds: float) -> dict:
    core = sorted(os.sched_getaffinity(0))[:1]
    env = dict(os.environ, NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1")
    code = ("import json, os; os.sched_setaffinity(0, %r); "
            "from benchmarks.bench_train import _measure; "
            "print(json.dumps(_measure(%r, %r, %r)))" % (set(core), env_id, variant, seconds))
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    if out.returncode:
        raise RuntimeError(f"{env_id} {variant} failed:\n{out.stderr[-3000:]}")
    result = json.loads(out.stdout.strip().splitlines()[-1])
    result["cores"] = core
    return result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", action="append", choices=ENVS,
                        help="env id (repeatable; default WormTangle-v0)")
    parser.add_argument("--seconds", type=float, default=20.0, help="timed training per round")
    parser.add_argument("--rounds", type=int, default=1, help="alternating rounds per variant")
    parser.add_argument("--json", help="write the numbers here")
    args = parser.parse_args(argv)
    envs = args.env or ["WormTangle-v0"]
    report = {"date": datetime.now(timezone.utc).isoformat(timespec="minutes"),
              "machine": f"{platform.node()}, {os.cpu_count()} cores, "
                         f"{platform.processor() or platform.machine()}",
              "load_before": os.getloadavg(), "rows": []}
    print(f"# {report['machine']}, {report['date']}, load {report['load_before'][0]:.2f}")
    print(f"{'env':20s} {'n_envs':>6s} {'dummy':>18s} {'batched':>18s}   batched/dummy")
    for env_id in envs:
        best = {}
        for _ in range(args.rounds):
            for variant in VARIANTS:
                r = _run_variant(env_id, variant, args.seconds)
                if r["steps_per_s"] > best.get(variant, {"steps_per_s": 0.0})["steps_per_s"]:
                    best[variant] = r
        ratio = best["batched"]["steps_per_s"] / best["dummy"]["steps_per_s"]
        cpu_ratio = best["batched"]["steps_per_cpu_s"] / best["dummy"]["steps_per_cpu_s"]
        report["rows"].append({"env": env_id, "best": best, "ratio": ratio,
                               "ratio_per_cpu_s": cpu_ratio})
        print(f"{env_id:20s} {best['dummy']['n_envs']:6d} "
              + " ".join(f"{best[v]['steps_per_s']:18.1f}" for v in VARIANTS)
              + f"   {ratio:.2f}x", flush=True)
        print(f"{'  per CPU s (share)':27s} " + " ".join(
            f"{best[v]['steps_per_cpu_s']:11.1f} ({best[v]['cpu_share']:.2f})" for v in VARIANTS)
              + f"   {cpu_ratio:.2f}x", flush=True)
    report["load_after"] = os.getloadavg()
    print(f"# load average after: {report['load_after'][0]:.2f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(report, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
