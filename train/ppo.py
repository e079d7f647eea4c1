"""Train PPO (stable-baselines3) on a wormenv env, with the pieces an SB3 / RL Zoo user expects.

    python -m train.ppo --env MeanFieldTangle-v0 --seed 0
    python -m train.ppo --env WormTangle-v0 --timesteps 1000000 --out runs/wt   # 16 batched worlds
    python -m train.ppo --env WormTangle-v0 --set vec_env=subproc --set n_envs=2  # or SB3's envs
    python -m train.ppo --env worm_tangle_v0 --timesteps 200000        # every worm an agent
    python -m train.ppo --resume runs/wt --timesteps 2000000           # go on from the last checkpoint

Hyperparameters come from ``train/hyperparams/ppo.yml``: one flat block per env id in RL
Baselines3 Zoo's own schema (Zoo reads the same file), and the project's extras in the
``wormenv:`` block, which Zoo ignores. ``--set key=value`` overrides one (``--set
learning_rate=1e-3``, ``--set env_kwargs.gamma=0.5``).

``vec_env`` picks the training envs: ``dummy`` / ``subproc`` (SB3's ``DummyVecEnv`` /
``SubprocVecEnv`` of ``n_envs`` single envs) or ``batched`` (the id's vector env: ``n_envs``
worlds stepped as one compiled batch, ``threads`` numba threads over them; the same episodes as
``dummy`` for the same seed, faster; see :func:`train.envs.make_batched_vec_env`).

Every run folder holds ``config.json`` (the whole config with the seed, versions, command),
``model.zip`` and ``vecnormalize.npz`` (the observation/reward normaliser, no pickle),
``checkpoints/`` (every ``checkpoint_freq`` env steps: model and normaliser), ``best/`` (best
evaluation), ``tb/`` (tensorboard: ``tensorboard --logdir runs``), ``monitor/``,
``learning_curve.csv`` and ``learning_curve.png`` (the evaluation return and the task's score
against env steps, with the scripted gaits on the same seeds as bands), ``baselines.json``
and, at the end, ``results.json`` (timing and a paired evaluation against the gaits).

Torch runs one thread per process by default (``num_threads``): the policies are small MLPs, and
on 2 cores torch's default thread count made RL Zoo and CleanRL runs 10-25x slower.

:func:`train` (``train(config, run_dir) -> results``) is the importable entry point;
:func:`make_config` builds its config from the YAML.
"""
from __future__ import annotations

import argparse
import ast
import copy
import csv
import json
import math
import platform
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np
import yaml

from agents.trained import (NORMALIZER_FILE, apply_normalizer, build_policy_kwargs,
                            read_normalizer, read_policy_weights, read_zip_counters,
                            save_normalizer)
from wormenv.envs.cli import parse_assignment
from wormenv.io import jsonable

HYPERPARAMS = Path(__file__).resolve().parent / "hyperparams" / "ppo.yml"
EXTRAS_BLOCK = "wormenv"     # the YAML block RL Zoo ignores (not an env id)

# Keys RL Zoo reads itself (the rest of a Zoo block goes to the algorithm's constructor).
ZOO_KEYS = ("n_timesteps", "policy", "n_envs", "normalize", "policy_kwargs", "env_kwargs")
# The project's own keys (the ``wormenv:`` block); defaults here.
PROJECT_DEFAULTS = {
    "env_id": None,
    "seed": 0,
    "vec_env": "dummy",          # "dummy", "subproc" or "batched" (n_envs worlds, one batch)
    "threads": None,             # numba threads of a batched rod env (None: NUMBA_NUM_THREADS)
    "multi_agent": False,        # True: a PettingZoo env, one shared policy for every agent
    "reward_scale": 1.0,         # -1 turns MeanFieldTangle-v0 into untangling
    "eval_freq": 10_000,         # env steps between evaluations (divided by n_envs for SB3)
    "eval_episodes": 10,         # episodes of each evaluation (fixed seeds)
    "eval_first_seed": 10_000,   # evaluation seeds are eval_first_seed + i
    "final_eval_episodes": 100,  # episodes of the final paired comparison
    "checkpoint_freq": 50_000,   # env steps between checkpoints (divided by n_envs)
    "gammas": [0.1, 2.0],        # scripted gaits compared with
    "score_key": None,           # the info key plotted as the task's score (None: the env's)
    "num_threads": 1,
}
PROJECT_KEYS = tuple(PROJECT_DEFAULTS)
SCORE_KEYS = {"MeanFieldTangle-v0": "winding_count", "WormTangle-v0": "total_contact_link",
              "WormUntangle-v0": "time", "worm_tangle_v0": "total_contact_link"}


def score_key_of(config: dict) -> str:
    """The info key plotted as the task's score: ``score_key``, else the env's (the episode's
    end time when a worm env runs the untangle task, ``env_kwargs.task = "untangle"``)."""
    if config.get("score_key"):
        return config["score_key"]
    if (config.get("env_kwargs") or {}).get("task") == "untangle":
        return "time"
    return SCORE_KEYS.get(config["env_id"], "score")


# ---- configuration ---------------------------------------------------------------------------

def _set_nested(config: dict, key: str, value) -> None:
    node = config
    *parents, leaf = key.split(".")
    for p in parents:
        node = node.setdefault(p, {})
    node[leaf] = value


def make_config(env_id: str, seed: int = 0, overrides=(), hyperparams=HYPERPARAMS) -> dict:
    """The flat config of one run: the env's Zoo block, its extras, ``key=value`` overrides.

    >>> make_config("MeanFieldTangle-v0", seed=3, overrides=["learning_rate=1e-3"])["learning_rate"]
    0.001
    """
    table = yaml.safe_load(Path(hyperparams).read_text())
    extras = table.get(EXTRAS_BLOCK, {})
    ids = sorted(k for k in table if k != EXTRAS_BLOCK)
    if env_id not in table or env_id == EXTRAS_BLOCK:
        raise ValueError(f"env must be one of {ids} (blocks of {hyperparams}), got {env_id!r}")
    config = copy.deepcopy(PROJECT_DEFAULTS)
    config.update(copy.deepcopy(table[env_id]))
    config.update(copy.deepcopy(extras.get(env_id, {})))
    config["env_id"], config["seed"] = env_id, int(seed)
    for item in overrides:
        key, value = parse_assignment(item)
        _set_nested(config, key, value)
    return flatten_config(config)


def flatten_config(config: dict) -> dict:
    """A config with the older nested ``ppo:`` block of PPO arguments made flat (Zoo's form)."""
    config = dict(config)
    nested = config.pop("ppo", None)
    if nested is not None:
        if not isinstance(nested, dict):
            raise ValueError(f"ppo must be a mapping of PPO arguments, got {nested!r}")
        config.update(nested)
    return config


def load_hyperparams(env_id: str, path=HYPERPARAMS, overrides=()) -> dict:
    """The older nested view of :func:`make_config` (seed 0): PPO's arguments under ``ppo``.

    Kept for callers written against it (``wormenv sweep``); :func:`train` takes either form.
    """
    config = make_config(env_id, 0, overrides, path)
    nested = ppo_kwargs(config, parse=False)
    return {**{k: v for k, v in config.items() if k not in nested}, "ppo": nested}


def ppo_kwargs(config: dict, parse: bool = True) -> dict:
    """The keys of a config that go to ``stable_baselines3.PPO`` (schedules parsed)."""
    out = {k: v for k, v in config.items() if k not in ZOO_KEYS and k not in PROJECT_KEYS}
    if not parse:
        return out
    for key in ("learning_rate", "clip_range"):
        value = out.get(key)
        if isinstance(value, str):        # RL Zoo's "lin_3e-4": linear decay to 0
            if not value.startswith("lin_"):
                raise ValueError(f"{key} must be a number or 'lin_<number>', got {value!r}")
            start = float(value[4:])
            out[key] = _Linear(start)
    return out


class _Linear:
    """A linear schedule (progress_remaining 1 -> 0), picklable for SB3's save."""

    def __init__(self, start: float):
        self.start = start

    def __call__(self, progress_remaining: float) -> float:
        return progress_remaining * self.start


def normalize_kwargs(config: dict) -> dict | None:
    """VecNormalize's kwargs from Zoo's ``normalize`` (bool, dict or a dict literal string)."""
    value = config.get("normalize", False)
    if isinstance(value, str):
        value = ast.literal_eval(value)
    if value is False or value is None:
        return None
    kwargs = {} if value is True else dict(value)
    kwargs.setdefault("gamma", float(config.get("gamma", 0.99)))
    return kwargs


def _versions() -> dict:
    import gymnasium
    import stable_baselines3
    import torch

    import wormenv

    return {"python": platform.python_version(), "wormenv": wormenv.__version__,
            "gymnasium": gymnasium.__version__, "stable_baselines3": stable_baselines3.__version__,
            "torch": torch.__version__, "numpy": np.__version__,
            "machine": f"{platform.node()} ({platform.processor() or platform.machine()})"}


def _now() -> str:
    return datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


# ---- callbacks -------------------------------------------------------------------------------

def _callbacks(config, run: Path, eval_env, n_envs: int, baselines: dict, verbose: int):
    from stable_baselines3.common.callbacks import CheckpointCallback, EvalCallback

    score_key = score_key_of(config)

    class Checkpoints(CheckpointCallback):
        """SB3's checkpoints, plus the normaliser as ``.npz`` (loadable without pickle)."""

        def _on_step(self) -> bool:
            due = self.n_calls % self.save_freq == 0
            super()._on_step()
            venv = self.model.get_vec_normalize_env()
            if due and venv is not None:
                save_normalizer(venv, self._checkpoint_path("vecnormalize_", "npz"))
            return True

    class SeededEval(EvalCallback):
        """EvalCallback on the same fixed seeds at every evaluation; logs the task's score."""

        def _on_step(self) -> bool:
            due = self.eval_freq > 0 and self.n_calls % self.eval_freq == 0
            if due:
                _rewind(self.eval_env, config)
                self._scores = []
            keep_going = super()._on_step()
            if due:
                returns = np.asarray(self.evaluations_results[-1], dtype=float)
                score = float(np.mean(self._scores)) if self._scores else float("nan")
                self.logger.record("eval/score", score)
                _append_curve(run, self.num_timesteps, returns, score)
                plot_learning_curve(run, baselines, config)
            return keep_going

        def _log_success_callback(self, locals_, globals_) -> None:
            super()._log_success_callback(locals_, globals_)
            if locals_["done"] and score_key in locals_["info"]:
                self._scores.append(float(locals_["info"][score_key]))

    eval_freq = max(int(config["eval_freq"]) // n_envs, 1)
    checkpoint_freq = max(int(config["checkpoint_freq"]) // n_envs, 1)
    n_eval = int(config["eval_episodes"])
    if config.get("multi_agent"):
        n_eval *= eval_env.num_envs      # each agent's episode counts; all end together
    return [Checkpoints(checkpoint_freq, str(run / "checkpoints"), name_prefix="ppo"),
            SeededEval(eval_env, n_eval_episodes=n_eval, eval_freq=eval_freq,
                       best_model_save_path=str(run / "best"), log_path=str(run / "eval"),
                       deterministic=True, verbose=verbose)]


def _make_eval_env(config):
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

    from train.envs import SeedCycle, make_env, make_shared_policy_vec_env

    seeds = range(int(config["eval_first_seed"]),
                  int(config["eval_first_seed"]) + int(config["eval_episodes"]))
    if config.get("multi_agent"):
        return VecMonitor(make_shared_policy_vec_env(config["env_id"], config.get("env_kwargs"), 1))
    def one():
        return SeedCycle(make_env(config["env_id"], config.get("env_kwargs"),
                                  reward_scale=config.get("reward_scale", 1.0)), seeds)

    if config.get("vec_env") == "batched":
        # the training env is VecNormalize(VecMonitor(batch)); EvalCallback syncs the
        # normaliser through matching wrapper levels, so the eval env's Monitor is a VecMonitor
        return VecMonitor(DummyVecEnv([one]))
    return DummyVecEnv([lambda: Monitor(one())])


def _rewind(eval_env, config) -> None:
    if config.get("multi_agent"):
        eval_env.seed(int(config["eval_first_seed"]))
        eval_env.reset()
    else:
        eval_env.env_method("rewind")


def _append_curve(run: Path, steps: int, returns: np.ndarray, score: float) -> None:
    path = run / "learning_curve.csv"
    new = not path.exists()
    sem = float(returns.std(ddof=1) / math.sqrt(len(returns))) if len(returns) > 1 else 0.0
    with path.open("a", newline="") as fh:
        writer = csv.writer(fh)
        if new:
            writer.writerow(["timesteps", "mean_return", "sem_return", "score", "wall_time"])
        writer.writerow([int(steps), float(returns.mean()), sem, score, _now()])


def read_curve(run) -> dict:
    """``learning_curve.csv`` of a run as float arrays."""
    path = Path(run) / "learning_curve.csv"
    if not path.exists():
        return {}
    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    return {k: np.array([float(r[k]) for r in rows])
            for k in ("timesteps", "mean_return", "sem_return", "score")}


def read_monitor(run) -> dict:
    """Training episodes from ``monitor/``: env steps at each episode's end, and its return.

    Steps are the cumulated episode lengths of all envs in time order (agent-steps for a
    multi-agent run), which is the step count at the episode's end up to the envs' phases.
    A resumed part's episodes (``monitor/resumed_<N>/``) count from its first step N.
    """
    from stable_baselines3.common.monitor import load_results

    parts = [(0, Path(run) / "monitor")]
    parts += sorted((int(p.name.split("_")[1]), p)
                    for p in (Path(run) / "monitor").glob("resumed_*")
                    if p.is_dir() and p.name.split("_")[1].isdigit())
    steps, returns = [], []
    for start, folder in parts:
        try:
            frame = load_results(str(folder))
        except Exception:     # no monitor files (SB3 raises LoadMonitorResultsError)
            continue
        if len(frame):
            steps.append(start + frame["l"].cumsum().to_numpy(float))
            returns.append(frame["r"].to_numpy(float))
    if not steps:
        return {}
    return {"timesteps": np.concatenate(steps), "returns": np.concatenate(returns)}


def plot_learning_curve(run, baselines: dict | None = None, config: dict | None = None):
    """``learning_curve.png``: evaluation return and task score against env steps.

    The scripted gaits, evaluated on the same seeds (``baselines.json``), are horizontal bands
    (mean +- s.e.); the training episodes' returns (``monitor/``) are drawn faintly behind.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run = Path(run)
    curve = read_curve(run) or {k: np.array([]) for k in ("timesteps", "mean_return",
                                                           "sem_return", "score")}
    training = read_monitor(run)
    if not len(curve["timesteps"]) and not training:
        return None
    config = config or json.loads((run / "config.json").read_text())
    if baselines is None and (run / "baselines.json").exists():
        baselines = json.loads((run / "baselines.json").read_text())
    baselines = baselines or {}
    score_key = score_key_of(config)
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), dpi=110)
    x = curve["timesteps"]
    for ax, key, sem_key, label in ((axes[0], "mean_return", "sem_return", "return"),
                                    (axes[1], "score", None, f"final {score_key}")):
        y = curve[key]
        if sem_key and training:
            w = int(min(100, max(1, len(training["returns"]) // 20)))
            smooth = np.convolve(training["returns"], np.ones(w) / w, mode="valid")
            ax.plot(training["timesteps"][w - 1:], smooth, color="0.55", lw=1,
                    label=f"training episodes (mean of {w})")
        ax.plot(x, y, "o-", color="tab:blue", ms=3, label="PPO (evaluation)")
        if sem_key:
            ax.fill_between(x, y - curve[sem_key], y + curve[sem_key], color="tab:blue",
                            alpha=0.2)
        for i, (name, b) in enumerate(sorted(baselines.items())):
            m, s = ((b["mean_return"], b["sem_return"]) if sem_key else
                    (b.get("score", float("nan")), b.get("sem_score", 0.0)))
            colour = f"C{i + 1}"
            ax.axhspan(m - s, m + s, color=colour, alpha=0.25, lw=0)
            ax.axhline(m, color=colour, lw=1, ls="--", label=name)
        ax.set_xlabel("env steps")
        ax.set_ylabel(label)
    axes[0].legend(frameon=False, fontsize=7)
    fig.suptitle(f"{config['env_id']} seed {config['seed']}: evaluation on seeds "
                 f"{config['eval_first_seed']}+0..{int(config['eval_episodes']) - 1}", fontsize=9)
    fig.tight_layout()
    path = run / "learning_curve.png"
    fig.savefig(path)
    plt.close(fig)
    return path


def gait_baselines(config: dict) -> dict:
    """The scripted gaits of ``config["gammas"]`` on the evaluation seeds (for the bands)."""
    from train.evaluate import evaluate_policies

    seeds = range(int(config["eval_first_seed"]),
                  int(config["eval_first_seed"]) + int(config["eval_episodes"]))
    score_key = score_key_of(config)
    table = evaluate_policies({f"gait_gamma_{g:g}": float(g) for g in config["gammas"]},
                              config, seeds, progress=False)
    out = {}
    for name, r in table.items():
        scores = np.asarray(r["final"].get(score_key, [np.nan]), dtype=float)
        out[name] = {"mean_return": r["mean_return"], "sem_return": r["sem_return"],
                     "score": float(np.mean(scores)),
                     "sem_score": float(np.std(scores, ddof=1) / math.sqrt(len(scores)))
                     if len(scores) > 1 else 0.0}
    return out


# ---- training --------------------------------------------------------------------------------

def last_checkpoint(run) -> Path | None:
    """The checkpoint zip with the most env steps in ``run/checkpoints``."""
    folder = Path(run) / "checkpoints"
    zips = [p for p in folder.glob("ppo_*_steps.zip") if p.stem.split("_")[1].isdigit()]
    return max(zips, key=lambda p: int(p.stem.split("_")[1]), default=None)


def resume_seed(seed: int, done_steps: int) -> int:
    """The seed of a run resumed after ``done_steps`` env steps.

    A resumed run draws fresh episodes (the run's own seed would replay its first ones):
    ``seed + 7919 * done_steps``, wrapped into [0, 2**31) since SB3 seeds numpy's legacy
    ``RandomState`` (which takes at most 2**32 - 1) and the n_envs worlds take seed + k.
    """
    return int((int(seed) + 7919 * int(done_steps)) % 2**31)


def train(config: dict, run_dir, *, resume: bool = False, progress_bar: bool = False,
          verbose: int = 0) -> dict:
    """Train PPO with ``config`` (from :func:`make_config`) into ``run_dir``; returns the results.

    With ``resume=True``, ``run_dir`` must hold a run: training goes on from its last
    checkpoint (weights, optimiser, step count, normaliser, and hence the learning-rate
    schedule) up to ``config["n_timesteps"]`` env steps in all. Nothing is unpickled: the
    checkpoint's weights are read with ``torch.load(weights_only=True)``.
    """
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from train.envs import VEC_ENVS, make_training_env
    from train.evaluate import final_comparison

    config = flatten_config({**copy.deepcopy(PROJECT_DEFAULTS), **copy.deepcopy(config)})
    if not config.get("env_id"):
        raise ValueError("config must name env_id")
    if config.get("vec_env", "dummy") not in VEC_ENVS:
        raise ValueError(f"vec_env must be one of {list(VEC_ENVS)}, got {config['vec_env']!r}")
    run = Path(run_dir)
    checkpoint = None
    if resume:
        checkpoint = last_checkpoint(run)
        if checkpoint is None:
            raise ValueError(f"resume: {run} has no checkpoints/ppo_<steps>_steps.zip")
    elif (run / "config.json").exists():
        raise ValueError(f"run_dir {run} already holds a run; resume it or choose another folder")
    run.mkdir(parents=True, exist_ok=True)
    torch.set_num_threads(int(config.get("num_threads") or 1))
    seed = int(config["seed"])
    counters = read_zip_counters(checkpoint) if checkpoint else {}
    done_steps = int(counters.get("num_timesteps", 0))
    if not resume:
        record = {**config, "started": _now(), "command": sys.argv, "versions": _versions()}
        (run / "config.json").write_text(json.dumps(record, indent=2))
    env_seed = resume_seed(seed, done_steps) if resume else seed
    # a resumed part writes its own monitor folder (SB3's monitors overwrite their file),
    # named by the step it starts from, so read_monitor can place its episodes
    monitor = run / "monitor" if not resume else run / "monitor" / f"resumed_{done_steps}"
    venv = make_training_env(config, env_seed, monitor_dir=monitor)
    norm = normalize_kwargs(config)
    if norm is not None:
        venv = VecNormalize(venv, **norm)
        if checkpoint is not None:
            npz = checkpoint.with_name(checkpoint.name.replace("ppo_", "ppo_vecnormalize_")
                                       .replace(".zip", ".npz"))
            apply_normalizer(venv, read_normalizer(npz))
    n_envs = venv.num_envs
    model = PPO(config.get("policy", "MlpPolicy"), venv, seed=env_seed, verbose=verbose,
                device="cpu", tensorboard_log=str(run / "tb"),
                policy_kwargs=build_policy_kwargs(config.get("policy_kwargs")),
                **ppo_kwargs(config))
    if checkpoint is not None:
        import io
        import zipfile
        with zipfile.ZipFile(checkpoint) as archive:
            optim = torch.load(io.BytesIO(archive.read("policy.optimizer.pth")),
                               map_location="cpu", weights_only=True)
        model.set_parameters({"policy": read_policy_weights(checkpoint),
                              "policy.optimizer": optim}, exact_match=True)
        model.num_timesteps = done_steps
        model._n_updates = int(counters.get("_n_updates", 0))
    baselines_path = run / "baselines.json"
    if baselines_path.exists():
        baselines = json.loads(baselines_path.read_text())
    else:
        baselines = gait_baselines(config)
        baselines_path.write_text(json.dumps(baselines, indent=2))
    eval_env = _make_eval_env(config)
    if norm is not None:
        eval_env = VecNormalize(eval_env, training=False, norm_reward=False,
                                **{k: v for k, v in norm.items() if k not in ("norm_reward",)})
    callbacks = _callbacks(config, run, eval_env, n_envs, baselines, verbose)
    total = int(config["n_timesteps"])
    t0 = time.perf_counter()
    if total > done_steps:
        model.learn(total_timesteps=total - done_steps, callback=callbacks,
                    progress_bar=progress_bar, reset_num_timesteps=not resume,
                    tb_log_name="PPO")
    train_time = time.perf_counter() - t0
    model.save(run / "model.zip")
    if norm is not None:
        save_normalizer(model.get_vec_normalize_env(), run / NORMALIZER_FILE)
    venv.close()
    eval_env.close()
    plot_learning_curve(run, baselines, config)
    results = {"timesteps": int(model.num_timesteps), "train_time_s": train_time,
               "steps_per_s": (model.num_timesteps - done_steps) / max(train_time, 1e-9),
               "resumed_from": str(checkpoint) if checkpoint else None,
               "finished": _now()}
    if int(config.get("final_eval_episodes", 0)) > 0:
        comparison = final_comparison(run, config)
        # "evaluation": {policy: {mean_return, sem_return, returns, mean_final_<key>}} as
        # train.evaluate.compare gives; "comparison": the table rows (train.evaluate.COLUMNS)
        results["evaluation"] = comparison.pop("policies")
        results["comparison"] = comparison
    previous = (json.loads((run / "results.json").read_text())
                if resume and (run / "results.json").exists() else None)
    if previous:
        results["earlier"] = previous
    # strict JSON: a time never reached (NaN in memory) is written as null
    (run / "results.json").write_text(json.dumps(jsonable(results, strict=True), indent=2,
                                                 allow_nan=False))
    return results


def resume(run_dir, n_timesteps: int | None = None, **kwargs) -> dict:
    """Go on training the run in ``run_dir`` (its own config.json), up to ``n_timesteps``."""
    run = Path(run_dir)
    if not (run / "config.json").is_file():
        raise ValueError(f"resume: {run} has no config.json")
    saved = json.loads((run / "config.json").read_text())
    config = {k: v for k, v in saved.items() if k not in ("started", "command", "versions")}
    if n_timesteps is not None:
        config["n_timesteps"] = int(n_timesteps)
    return train(config, run, resume=True, **kwargs)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     epilog=__doc__.split("\n\n", 1)[1],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--env", default="MeanFieldTangle-v0",
                        help="env id (a block of the YAML; worm_tangle_v0 is multi-agent)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--timesteps", type=int, help="overrides n_timesteps of the YAML")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a config key (flat PPO keys, env_kwargs.x, eval_freq, ...)")
    parser.add_argument("--gammas", type=float, nargs="*",
                        help="scripted gaits to compare with (default: the YAML's extras)")
    parser.add_argument("--hyperparams", default=str(HYPERPARAMS))
    parser.add_argument("--out", help="run folder (default runs/<env>_seed<seed>_<time>)")
    parser.add_argument("--resume", metavar="RUN", help="go on from RUN's last checkpoint")
    parser.add_argument("--num-threads", type=int, help="torch threads per process (default 1)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--verbose", type=int, default=0)
    args = parser.parse_args(argv)
    progress = not args.no_progress
    if args.resume:
        results = resume(args.resume, args.timesteps, progress_bar=progress,
                         verbose=args.verbose)
        run = Path(args.resume)
    else:
        config = make_config(args.env, args.seed, args.set, args.hyperparams)
        if args.timesteps is not None:
            config["n_timesteps"] = int(args.timesteps)
        if args.num_threads is not None:
            config["num_threads"] = int(args.num_threads)
        if args.gammas is not None:
            config["gammas"] = [float(g) for g in args.gammas]
        stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
        run = Path(args.out) if args.out else Path("runs") / f"{args.env}_seed{args.seed}_{stamp}"
        results = train(config, run, progress_bar=progress, verbose=args.verbose)
    print(f"{run}: {results['timesteps']} steps in {results['train_time_s']:.0f} s")
    if "comparison" in results:
        from train.evaluate import format_markdown
        print(format_markdown(results["comparison"]["rows"]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
