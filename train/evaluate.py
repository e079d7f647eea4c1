"""Evaluate any set of policies on the same fixed seeds: scripted gaits against learned ones.

    python -m train.evaluate runs/wt --gammas 0.1 0.5 2 --straight --random --episodes 10
    python -m train.evaluate --env WormTangle-v0 --gammas 0.1 2 --episodes 5 --out eval/gaits
    python -m train.evaluate other.zip --env MeanFieldTangle-v0 --trust     # a foreign SB3 zip
    wormenv evaluate runs/ma --gammas 2 --video                            # the same, as a command

Each policy plays episode i with ``env.reset(seed=first_seed + i)`` (every gait is reset with
the same seed too), so the comparison is paired by seed. Policies: scripted chirality gaits over
a gamma grid (``--gammas``), ``StraightPolicy`` (``--straight``), ``RandomPolicy``
(``--random``), and trained models: run folders of ``train.ppo`` (single- or multi-agent; read
weights-only, no pickle), or any SB3 zip with ``--env`` / ``--env-kwargs``, which needs
``--trust`` because SB3's loader unpickles code from the file.

Written to ``--out`` (default ``eval/<env>``): ``evaluation.csv`` and ``evaluation.md``, one row
per policy with the columns of :data:`COLUMNS`; ``curves.png`` (the score, T_c or eq. 13's
count, against time, mean over seeds, per policy); ``score_vs_gamma.png`` (the score of the gaits
against gamma, the learned policies as horizontal lines); with ``--video``, ``side_by_side.gif``:
a gait and the first learned policy on the first seed, the agent's worm drawn in red.
In the multi-agent env (``worm_tangle_v0``) one policy acts for every worm, and a gait means all
worms run it.
"""
from __future__ import annotations

import argparse
import csv
import json
import math
from pathlib import Path

import numpy as np

from wormenv.io import jsonable

# The columns of evaluation.csv / .md (NaN where a column does not apply to the env).
COLUMNS = (
    "policy",             # name
    "episodes",           # number of seeds
    "return_mean",        # mean undiscounted return (multi-agent: mean over agents)
    "return_sem",         # its standard error over seeds
    "diff_return_mean",   # paired by seed: return(policy) - return(reference)
    "diff_return_sem",
    "score",              # the task's score: final N (mean field), late T_c (tangle), untangle time
    "diff_score_mean",    # paired by seed: score(policy) - score(reference)
    "diff_score_sem",
    "N_final",            # eq. 13's count at the end (mean field)
    "T_c_final",          # total contact link per worm at the end
    "T_c_late",           # T_c averaged over the last quarter of the episode
    "T_f_final",          # tangled fraction at the end
    "time_to_tangle",     # first time T_c > 2 (s), mean over the episodes that got there
    "tangled_episodes",   # how many got there
    "time_to_untangle",   # time of success (untangle task), mean over the episodes that did
    "untangled_episodes",
    "effort",             # mean |a|^2 per control step
    "blowups",            # episodes ended by a simulator blow-up
)
TANGLE_THRESHOLD = 2.0   # T_c above it counts as tangled (the paper's T* = 2)


# ---- policies --------------------------------------------------------------------------------

def _make_policy(spec, env, seed):
    """A fresh policy for one episode from a spec: a gamma (float), "straight", "random" or a policy."""
    from agents import ChiralityGait, RandomPolicy, StraightPolicy

    if isinstance(spec, (int, float)) and not isinstance(spec, bool):
        return ChiralityGait.for_env(env, float(spec), seed=seed)
    if spec == "straight":
        return StraightPolicy.for_env(env)
    if spec == "random":
        return RandomPolicy.for_env(env, seed=seed)
    spec.reset(seed)
    return spec


class _AgentView:
    """What ``ChiralityGait.for_env`` needs of a PettingZoo env (its ``gait_spec``)."""

    def __init__(self, env):
        self.unwrapped = env


# ---- episodes --------------------------------------------------------------------------------

def _episode_single(spec, env, seed, frames=None):
    obs, info = env.reset(seed=int(seed))
    highlight = getattr(env.unwrapped, "agent", None)     # WormUntangle-v0 picks it at reset
    policy = _make_policy(spec, env, int(seed))
    total, effort, steps, done, trace = 0.0, 0.0, 0, False, [info]
    while not done:
        action, _ = policy.predict(obs, deterministic=True)
        action = np.asarray(action, dtype=np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        total += float(reward)
        effort += float(np.sum(np.clip(action, -1, 1) ** 2))
        steps += 1
        trace.append(info)
        done = terminated or truncated
        if frames is not None:
            frames.append(render_highlighted(env, highlight))
    return total, effort / max(steps, 1), trace


def _episode_parallel(spec, env, seed, frames=None):
    observations, infos = env.reset(seed=int(seed))
    agents = list(env.possible_agents)
    view = _AgentView(env)
    policies = {a: _make_policy(spec, view, int(seed) * 1000 + i) for i, a in enumerate(agents)}
    total, effort, steps, trace = 0.0, 0.0, 0, [infos[agents[0]]]
    while env.agents:
        actions = {}
        for a in env.agents:
            action, _ = policies[a].predict(observations[a], deterministic=True)
            actions[a] = np.asarray(action, dtype=np.float32)
        observations, rewards, terms, truncs, infos = env.step(actions)
        total += float(np.mean([rewards[a] for a in agents]))
        effort += float(np.mean([np.sum(np.clip(actions[a], -1, 1) ** 2) for a in agents]))
        steps += 1
        trace.append(infos[agents[0]])
        if frames is not None:
            frames.append(render_highlighted(env))     # every worm is an agent
    return total, effort / max(steps, 1), trace


def render_highlighted(env, highlight=None, width=256, height=256):
    """A top-view frame; worm ``highlight`` (the agent's) in red, the others in grey.

    The mean-field env (one head, nothing to highlight) uses its own ``render``.
    """
    world = getattr(env.unwrapped, "world", None)
    if world is None:
        return env.render()
    from wormenv.render import render_frame

    colours = None                      # no single agent: the default palette
    if highlight is not None:
        colours = np.tile([0.62, 0.62, 0.66], (world.x.shape[0], 1))
        colours[int(highlight)] = (0.86, 0.1, 0.1)
    dish = world.sim.scene.dish_radius if world.sim.scene.kind == "dish" else None
    return render_frame(world.x, dish, width, height, radius=world.params.worm.radius,
                        colours=colours)


def _series(trace, key):
    return np.array([float(i[key]) for i in trace if key in i])


def _summarise(returns, efforts, traces):
    """Per-episode measures of one policy (lists over seeds)."""
    out = {"returns": returns, "effort": efforts, "final": {}, "late_T_c": [],
           "time_to_tangle": [], "time_to_untangle": [], "blowups": 0, "curves": []}
    for trace in traces:
        last = trace[-1]
        for key in ("winding_count", "total_contact_link", "tangled_fraction", "time"):
            if key in last:
                out["final"].setdefault(key, []).append(float(last[key]))
        out["blowups"] += int(bool(last.get("unstable", False)))
        t = _series(trace, "time")
        if "total_contact_link" in last:
            tc = _series(trace, "total_contact_link")
            out["late_T_c"].append(float(tc[-max(1, len(tc) // 4):].mean()))
            above = np.nonzero(tc > TANGLE_THRESHOLD)[0]
            out["time_to_tangle"].append(float(t[above[0]]) if above.size else math.nan)
            out["curves"].append((t, tc))
        elif "winding_count" in last:
            out["curves"].append((t, _series(trace, "winding_count")))
        out["time_to_untangle"].append(float(last["time"]) if last.get("success") else math.nan)
    out["mean_return"] = float(np.mean(returns))
    out["sem_return"] = _sem(returns)
    out["n_episodes"] = len(returns)
    for key, values in out["final"].items():
        out[f"mean_final_{key}"] = float(np.mean(values))
    return out


def _jsonable(r: dict) -> dict:
    """The JSON part of one policy's results (no per-step curves)."""
    return {k: v for k, v in r.items() if k != "curves"}


def _sem(values) -> float:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(v.std(ddof=1) / math.sqrt(len(v))) if len(v) > 1 else 0.0


def evaluate_policies(policies: dict, config: dict, seeds, progress: bool = True,
                      video: dict | None = None) -> dict:
    """Play every policy on every seed of ``seeds`` in the env of ``config``.

    ``policies`` maps names to a gamma (float: the chirality gait), ``"straight"``,
    ``"random"`` or a policy object with ``predict`` (e.g. ``agents.load_policy(...)``).
    ``config`` holds ``env_id``, ``env_kwargs`` and, for the PettingZoo env,
    ``multi_agent: True``. ``video``: ``{name: frames list}`` to record the first seed.
    """
    from tqdm.auto import tqdm

    from train.envs import make_env, make_parallel_env

    seeds = [int(s) for s in seeds]
    if not seeds:
        raise ValueError("seeds must not be empty")
    multi = bool(config.get("multi_agent"))
    env = (make_parallel_env(config["env_id"], config.get("env_kwargs"), render_mode=None)
           if multi else make_env(config["env_id"], config.get("env_kwargs"),
                                  render_mode="rgb_array" if video else None,
                                  reward_scale=config.get("reward_scale", 1.0)))
    episode = _episode_parallel if multi else _episode_single
    results = {}
    bar = tqdm(total=len(policies) * len(seeds), desc="evaluate", disable=not progress)
    try:
        for name, spec in policies.items():
            returns, efforts, traces = [], [], []
            for k, seed in enumerate(seeds):
                frames = video.get(name) if (video is not None and k == 0) else None
                total, effort, trace = episode(spec, env, seed, frames)
                returns.append(total)
                efforts.append(effort)
                traces.append(trace)
                bar.update(1)
            results[name] = _summarise(returns, efforts, traces)
            results[name]["seeds"] = seeds
    finally:
        bar.close()
        env.close()
    return results


# ---- tables ----------------------------------------------------------------------------------

def is_untangle(env_id: str, env_kwargs=None) -> bool:
    """The untangle task: WormUntangle-v0, or a worm env given ``task="untangle"``."""
    return "Untangle" in env_id or (env_kwargs or {}).get("task") == "untangle"


def _score(r: dict, env_id: str, env_kwargs=None) -> np.ndarray:
    """Per-seed task score: final count (mean field), late T_c, or untangle time (end time if not)."""
    if "winding_count" in r["final"]:
        return np.asarray(r["final"]["winding_count"], dtype=float)
    if is_untangle(env_id, env_kwargs):
        return np.asarray(r["final"]["time"], dtype=float)
    return np.asarray(r["late_T_c"], dtype=float)


def per_seed(r: dict, env_id: str, env_kwargs=None) -> dict:
    """One policy's per-seed measures (lists in seed order; NaN as None for JSON)."""
    def clean(values):
        return [float(v) if np.isfinite(v) else None for v in np.asarray(values, dtype=float)]

    out = {"seeds": list(r["seeds"]), "return": clean(r["returns"]),
           "score": clean(_score(r, env_id, env_kwargs)), "effort": clean(r["effort"]),
           "time_to_untangle": clean(r["time_to_untangle"])}
    if r["late_T_c"]:
        out["T_c_late"] = clean(r["late_T_c"])
    for key, values in r["final"].items():
        out[f"{key}_final"] = clean(values)
    return out


def _mean(values) -> float:
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    return float(v.mean()) if v.size else math.nan


def table_rows(results: dict, env_id: str, reference: str | None = None,
               env_kwargs: dict | None = None) -> list[dict]:
    """One row per policy with :data:`COLUMNS`; differences paired by seed against ``reference``
    (``env_kwargs``: the env's arguments, which say whether a worm env runs the untangle task)."""
    names = list(results)
    reference = reference or names[0]
    if reference not in results:
        raise ValueError(f"reference must be one of {names}, got {reference!r}")
    ref = results[reference]
    ref_returns, ref_score = np.asarray(ref["returns"]), _score(ref, env_id, env_kwargs)
    untangle = is_untangle(env_id, env_kwargs)
    rows = []
    for name, r in results.items():
        if r["seeds"] != ref["seeds"]:
            raise ValueError(f"{name} was played on other seeds than {reference}")
        d_ret = np.asarray(r["returns"]) - ref_returns
        score = _score(r, env_id, env_kwargs)
        d_score = score - ref_score
        final = r["final"]
        rows.append({
            "policy": name, "episodes": len(r["returns"]),
            "return_mean": r["mean_return"], "return_sem": r["sem_return"],
            "diff_return_mean": _mean(d_ret), "diff_return_sem": _sem(d_ret),
            "score": _mean(score), "diff_score_mean": _mean(d_score),
            "diff_score_sem": _sem(d_score),
            "N_final": _mean(final.get("winding_count", [])),
            "T_c_final": _mean(final.get("total_contact_link", [])),
            "T_c_late": _mean(r["late_T_c"]),
            "T_f_final": _mean(final.get("tangled_fraction", [])),
            "time_to_tangle": _mean(r["time_to_tangle"]),
            # counts only where they apply: T_c is measured / the task can succeed
            "tangled_episodes": int(np.isfinite(r["time_to_tangle"]).sum())
            if r["time_to_tangle"] else math.nan,
            "time_to_untangle": _mean(r["time_to_untangle"]),
            "untangled_episodes": int(np.isfinite(r["time_to_untangle"]).sum())
            if untangle else math.nan,
            "effort": _mean(r["effort"]), "blowups": int(r["blowups"]),
        })
    return rows


def _fmt(value) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        return str(int(value))
    return "-" if not np.isfinite(value) else f"{value:.3g}"


def format_markdown(rows: list[dict], columns=COLUMNS) -> str:
    """A Markdown table of :func:`table_rows` (columns that are NaN for every row left out)."""
    keep = [c for c in columns if any(_fmt(r[c]) != "-" for r in rows)]
    lines = ["| " + " | ".join(keep) + " |", "|" + "|".join("---" for _ in keep) + "|"]
    lines += ["| " + " | ".join(_fmt(r[c]) for c in keep) + " |" for r in rows]
    return "\n".join(lines)


def write_tables(rows: list[dict], out: Path) -> tuple[Path, Path]:
    out.mkdir(parents=True, exist_ok=True)
    csv_path, md_path = out / "evaluation.csv", out / "evaluation.md"
    with csv_path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    md_path.write_text(format_markdown(rows) + "\n")
    return csv_path, md_path


# ---- plots and video -------------------------------------------------------------------------

def plot_curves(results: dict, env_id: str, path: Path) -> Path:
    """The score against time (T_c, or eq. 13's count), mean over seeds, one line per policy."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 3.8), dpi=110)
    ylabel = "T_c"
    for i, (name, r) in enumerate(results.items()):
        if not r["curves"]:
            continue
        if "winding_count" in r["final"]:
            ylabel = "eq. 13 count N"
        n = max(len(c[1]) for c in r["curves"])
        stack = np.full((len(r["curves"]), n), np.nan)
        for k, (_, y) in enumerate(r["curves"]):
            stack[k, :len(y)] = y
            stack[k, len(y):] = y[-1]      # an episode that ended early keeps its last value
        t = max((c[0] for c in r["curves"]), key=len)
        ax.plot(t, np.nanmean(stack, axis=0), color=f"C{i}", lw=1.4, label=name)
    if ylabel == "T_c":
        ax.axhline(TANGLE_THRESHOLD, color="0.5", ls=":", lw=1)
    ax.set_xlabel("time (s)" if ylabel == "T_c" else "alpha t")
    ax.set_ylabel(f"{ylabel}, mean over seeds")
    return _save(fig, ax, env_id, path)


def _save(fig, ax, title: str, path: Path) -> Path:
    import matplotlib.pyplot as plt

    ax.set_title(title, fontsize=9)
    ax.legend(frameon=False, fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def plot_score_vs_gamma(rows: list[dict], gammas: dict, env_id: str, path: Path,
                        env_kwargs: dict | None = None) -> Path:
    """The task's score of the gaits against gamma; other policies as horizontal lines."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    by_name = {r["policy"]: r for r in rows}
    fig, ax = plt.subplots(figsize=(6.0, 3.8), dpi=110)
    gait = sorted((g, by_name[n]) for n, g in gammas.items())
    if gait:
        ax.plot([g for g, _ in gait], [r["score"] for _, r in gait], "o-", color="k", ms=4,
                label="chirality gait (mean over seeds)")
        ax.set_xscale("log")
    for i, r in enumerate(r for r in rows if r["policy"] not in gammas):
        ax.axhline(r["score"], color=f"C{i}", ls="--", lw=1.2, label=r["policy"])
    ax.set_xlabel("chirality number gamma")
    ax.set_ylabel({"MeanFieldTangle-v0": "final count N"}.get(
        env_id, "untangle time (s)" if is_untangle(env_id, env_kwargs) else "late T_c"))
    return _save(fig, ax, env_id, path)


def write_side_by_side(left: list, right: list, path: Path, fps: int = 20,
                       every: int = 4) -> Path:
    """Two frame sequences side by side as an animated gif (the shorter one holds its last frame)."""
    import imageio.v3 as iio

    if not left or not right:
        raise ValueError("both frame sequences must be non-empty")
    n = max(len(left), len(right))
    frames = []
    for k in range(0, n, every):
        a, b = left[min(k, len(left) - 1)], right[min(k, len(right) - 1)]
        gap = np.full((a.shape[0], 4, 3), 255, dtype=np.uint8)
        frames.append(np.concatenate([a, gap, b], axis=1))
    iio.imwrite(path, np.stack(frames), duration=1000 / fps, loop=0)
    return path


# ---- entry points ----------------------------------------------------------------------------

def compare(policies: dict, env_id: str, env_kwargs: dict | None = None, episodes: int = 100,
            first_seed: int = 10_000) -> dict:
    """Evaluate each named policy on seeds first_seed .. first_seed + episodes - 1 (single-agent).

    Returns ``{name: {"returns", "mean_return", "sem_return", "n_episodes", "mean_final_<key>",
    ...}}`` (JSON-able).
    """
    config = {"env_id": env_id, "env_kwargs": env_kwargs}
    results = evaluate_policies(policies, config, range(first_seed, first_seed + episodes),
                                progress=False)
    return {name: _jsonable(r) for name, r in results.items()}


def final_comparison(run, config: dict) -> dict:
    """The end-of-training comparison of a run: the trained policy against its gaits."""
    from agents import load_policy

    policy = load_policy(run)
    seeds = range(int(config["eval_first_seed"]),
                  int(config["eval_first_seed"]) + int(config["final_eval_episodes"]))
    policies = {"ppo": policy, **{f"gait_gamma_{g:g}": float(g) for g in config["gammas"]}}
    results = evaluate_policies(policies, config, seeds, progress=False)
    rows = table_rows(results, config["env_id"], reference="ppo",
                      env_kwargs=config.get("env_kwargs"))
    write_tables(rows, Path(run) / "final_eval")
    return {"seeds": [int(s) for s in seeds], "rows": rows,
            "policies": {n: _jsonable(r) for n, r in results.items()}}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     epilog=__doc__.split("\n\n", 1)[1],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_arguments(parser)
    return run(parser.parse_args(argv))


def add_arguments(parser) -> None:
    parser.add_argument("models", nargs="*",
                        help="run folders of train.ppo, or model zips (weights-only for ours)")
    parser.add_argument("--env", help="env id (default: the first run's); worm_tangle_v0 is "
                                      "the multi-agent env")
    parser.add_argument("--env-kwargs", default="{}", help="env arguments as JSON")
    parser.add_argument("--gammas", type=float, nargs="*", default=[0.1, 2.0],
                        help="chirality gaits to include (default 0.1 2)")
    parser.add_argument("--straight", action="store_true", help="include StraightPolicy")
    parser.add_argument("--random", action="store_true", help="include RandomPolicy")
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--first-seed", type=int, default=10_000)
    parser.add_argument("--reference", help="policy the paired differences are taken against "
                                            "(default: the first model, else the first gait)")
    parser.add_argument("--out", help="output folder (default eval/<env>)")
    parser.add_argument("--video", action="store_true",
                        help="side_by_side.gif: the first gait and the first model, first seed")
    parser.add_argument("--trust", action="store_true",
                        help="allow SB3 zips without a wormenv run config; SB3's loader "
                             "unpickles (runs) code from such a file: only for files you trust")
    parser.add_argument("--algo", default="ppo", help="SB3 class of a trusted foreign zip")
    parser.add_argument("--no-progress", action="store_true")


def run(args) -> int:
    from agents import load_policy

    if args.episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {args.episodes}")
    from wormenv._validate import parse_json_object

    env_kwargs = parse_json_object("env-kwargs", args.env_kwargs)
    policies, config = {}, None
    for path in args.models:
        policy = load_policy(path, trust=args.trust, algo=args.algo, env=args.env)
        name = Path(path).name if Path(path).is_dir() else Path(path).stem
        if name in policies:
            name = str(path)
        policies[name] = policy
        if config is None and policy.config.get("env_id"):
            config = {k: policy.config.get(k) for k in ("env_id", "env_kwargs", "multi_agent",
                                                        "reward_scale")}
    if args.env:
        config = {"env_id": args.env, "env_kwargs": env_kwargs,
                  "multi_agent": args.env == "worm_tangle_v0",
                  "reward_scale": (config or {}).get("reward_scale", 1.0)}
    elif config is None:
        raise ValueError("env: give --env, or a run folder whose config.json names env_id")
    elif args.env_kwargs != "{}":
        config["env_kwargs"] = env_kwargs
    for p in policies.values():
        own = p.config.get("env_id")
        if own and own != config["env_id"]:
            raise ValueError(f"models were trained on {own}, not {config['env_id']}")
    gammas = {f"gait_gamma_{g:g}": float(g) for g in args.gammas}
    policies.update(gammas)
    if args.straight:
        policies["straight"] = "straight"
    if args.random:
        policies["random"] = "random"
    if not policies:
        raise ValueError("no policies: give models, --gammas, --straight or --random")
    out = Path(args.out) if args.out else Path("eval") / config["env_id"]
    seeds = range(args.first_seed, args.first_seed + args.episodes)
    learned = [n for n in policies if n not in gammas and n not in ("straight", "random")]
    video = None
    if args.video:
        if not learned or not gammas:
            raise ValueError("--video needs a model and a gait")
        video = {next(iter(gammas)): [], learned[0]: []}
    results = evaluate_policies(policies, config, seeds, progress=not args.no_progress,
                                video=video)
    rows = table_rows(results, config["env_id"], args.reference, config.get("env_kwargs"))
    csv_path, md_path = write_tables(rows, out)
    print(md_path.read_text())
    print(f"table -> {csv_path}, {md_path}")
    vs_gamma = plot_score_vs_gamma(rows, gammas, config["env_id"], out / "score_vs_gamma.png",
                                   config.get("env_kwargs"))
    print(f"plots -> {plot_curves(results, config['env_id'], out / 'curves.png')}, {vs_gamma}")
    if video:
        gif = write_side_by_side(video[next(iter(gammas))], video[learned[0]],
                                 out / "side_by_side.gif")
        print(f"video -> {gif} (left {next(iter(gammas))}, right {learned[0]}; "
              f"seed {args.first_seed}, the agent's worm in red)")
    (out / "evaluation.json").write_text(json.dumps(jsonable(
        {"config": config, "seeds": list(seeds), "rows": rows,
         "returns": {n: r["returns"] for n, r in results.items()},
         # per seed, so that runs made in separate processes can be paired afterwards
         "per_seed": {n: per_seed(r, config["env_id"], config.get("env_kwargs"))
                      for n, r in results.items()}}, strict=True), indent=2, allow_nan=False))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
