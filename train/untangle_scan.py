"""How well an untangle task separates the scripted gaits: every worm on gamma, paired seeds.

    python -m train.untangle_scan --gammas 0.2 2 --seeds 20 --env-kwargs '{"success": "all"}'

For each gamma, ``K`` worlds of the worm env's engine (`wormenv.envs.worm_core.WormWorld`, one
`wormenv.sim.Batch`, as the vector envs step them) run with every worm on the scripted gait
(no worm is commanded, so each keeps the simulator's chirality-number drive), world k seeded as
``reset(seed=first_seed + k)`` seeds a single env. Per world it records the first time the
tangle graph has no edge ("all" success of the untangle task), the first time the most tangled
worm at the start has none ("agent" success of WormUntangle-v0 with ``agent=None``), and T_c at
the start and the end. Differences between gammas are paired by seed (same initial tangle, same
seed; the noise differs with the gait, so "paired" means same start, not same noise).
This is what decides whether a task setting can tell an untangling gait from a tangling one
before any policy is trained on it.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

from wormenv.envs.worm_core import WormEnvConfig, WormWorld


UNTANGLE_DEFAULTS = {"task": "untangle", "preset": "paper-fast", "gamma": None, "n_worms": None,
                     "agent": None}


def scan_gamma(env_kwargs: dict, gamma: float, seeds, threads: int | None = 1,
               record_every: int = 10) -> dict:
    """Every worm on the gait ``gamma`` in WormUntangle-v0's engine with ``env_kwargs``, one
    world per seed; returns per-seed arrays (``nan`` where the event did not happen)."""
    from gymnasium.utils import seeding

    kwargs = {**UNTANGLE_DEFAULTS, **env_kwargs, "gamma": float(gamma)}
    config = WormEnvConfig(**kwargs)
    seeds = [int(s) for s in seeds]
    world = WormWorld(config, worlds=len(seeds), threads=threads)
    rngs = {k: seeding.np_random(s)[0] for k, s in enumerate(seeds)}
    world.reset_worlds(rngs)
    K = len(seeds)
    agent = np.argmax(world.own_contact_link, axis=1)          # agent=None: the most tangled
    t_all = np.full(K, np.nan)
    t_agent = np.full(K, np.nan)
    tc0 = world.topology.total_contact_link.copy()
    edges0 = world.topology.adjacency.reshape(K, -1).sum(axis=1) // 2
    running = np.ones(K, bool)
    tc_sum = np.zeros(K)
    steps = np.zeros(K, dtype=np.int64)
    trace = {"time": [], "T_c": [], "edges": [], "worms_in_tangle": [], "agent_out": []}
    for step in range(world.max_steps):
        ok = world.advance_worlds(running)
        running &= ok
        adjacency = world.topology.adjacency
        now = world.batch.times.astype(np.float64)
        none = ~adjacency.reshape(K, -1).any(axis=1)
        agent_out = ~adjacency[np.arange(K), agent].any(axis=1)
        t_agent = np.where(np.isnan(t_agent) & agent_out & running, now, t_agent)
        t_all = np.where(np.isnan(t_all) & none & running, now, t_all)
        tc_sum += np.where(running, world.topology.total_contact_link, 0.0)
        steps += running
        if step % record_every == record_every - 1:
            # the whole course, to read other success rules off afterwards
            degree = adjacency.sum(axis=2)
            trace["time"].append(now.tolist())
            trace["T_c"].append(world.topology.total_contact_link.tolist())
            trace["edges"].append((degree.sum(axis=1) // 2).tolist())
            trace["worms_in_tangle"].append((degree > 0).sum(axis=1).tolist())
            trace["agent_out"].append(agent_out.tolist())
        if config.success == "all":
            running &= np.isnan(t_all)
        if not running.any():
            break
    return {"gamma": float(gamma), "seeds": seeds, "t_all": t_all.tolist(),
            "t_agent": t_agent.tolist(), "T_c_start": tc0.tolist(),
            "edges_start": edges0.tolist(),
            "T_c_end": world.topology.total_contact_link.tolist(),
            "T_c_mean": (tc_sum / np.maximum(steps, 1)).tolist(),
            "trace": trace, "agent": agent.tolist(), "blowups": int((~ok).sum()),
            "duration": world.max_steps * world.control_dt,
            "control_dt": world.control_dt, "alpha": world.alpha}


def first_time_below(result: dict, threshold: float = 1.3) -> list:
    """Per seed, the first recorded time with T_c < ``threshold`` (success="untangled"), from
    the trace (every ``record_every`` control steps); NaN where it never got there."""
    times = np.asarray(result["trace"]["time"], dtype=float)        # (records, K)
    tc = np.asarray(result["trace"]["T_c"], dtype=float)
    out = []
    for k in range(tc.shape[1]):
        below = np.flatnonzero(tc[:, k] < threshold)
        out.append(float(times[below[0], k]) if below.size else math.nan)
    return out


def summary(result: dict, key: str) -> tuple[float, float, int]:
    """Mean and standard error of ``key`` with episodes that never got there counted at the
    episode's duration (a lower bound on their time), and how many got there."""
    values = np.asarray(result[key], dtype=float)
    reached = int(np.isfinite(values).sum())
    filled = np.where(np.isfinite(values), values, result["duration"])
    return float(filled.mean()), float(filled.std(ddof=1) / math.sqrt(len(filled))), reached


def paired(a: dict, b: dict, key: str) -> tuple[float, float, int]:
    """Mean and standard error of a - b per seed (never-reached at the duration), and on how
    many seeds a is earlier."""
    x = np.where(np.isfinite(a[key]), a[key], a["duration"])
    y = np.where(np.isfinite(b[key]), b[key], b["duration"])
    d = np.asarray(x) - np.asarray(y)
    return float(d.mean()), float(d.std(ddof=1) / math.sqrt(len(d))), int((d < 0).sum())


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--gammas", type=float, nargs="+", default=[0.2, 2.0])
    parser.add_argument("--seeds", type=int, default=20, help="worlds per gamma")
    parser.add_argument("--first-seed", type=int, default=10_000)
    parser.add_argument("--env-kwargs", default="{}", help="JSON: WormUntangle-v0 arguments")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--out", help="JSON file for the per-seed results")
    parser.add_argument("--report", nargs="+", metavar="JSON",
                        help="only report: results files of earlier scans, merged by gamma "
                             "(seeds appended in file order)")
    args = parser.parse_args(argv)
    if args.report:
        merged = {}
        for path in args.report:
            for r in json.loads(Path(path).read_text())["results"]:
                into = merged.setdefault(r["gamma"], None)
                if into is None:
                    merged[r["gamma"]] = r
                    continue
                for key in ("seeds", "t_all", "t_agent", "T_c_start", "T_c_end", "T_c_mean"):
                    into[key] = into[key] + r[key]
                for key in into["trace"]:
                    n = min(len(into["trace"][key]), len(r["trace"][key]))
                    into["trace"][key] = [a + b for a, b in zip(into["trace"][key][:n],
                                                                r["trace"][key][:n])]
        report(list(merged.values()))
        return 0
    env_kwargs = json.loads(args.env_kwargs)
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    results = []
    for gamma in args.gammas:
        t0 = time.perf_counter()
        r = scan_gamma(env_kwargs, gamma, seeds, threads=args.threads)
        r["wall_s"] = time.perf_counter() - t0
        results.append(r)
        m_all = summary(r, "t_all")
        m_agent = summary(r, "t_agent")
        print(f"gamma={gamma:g}: t_all {m_all[0]:.3f} +- {m_all[1]:.3f} s ({m_all[2]}/"
              f"{len(r['seeds'])} reached), t_agent {m_agent[0]:.3f} +- {m_agent[1]:.3f} s "
              f"({m_agent[2]}), T_c start {np.mean(r['T_c_start']):.2f} end "
              f"{np.mean(r['T_c_end']):.2f} mean {np.mean(r['T_c_mean']):.2f}, blow-ups "
              f"{r['blowups']}, duration {r['duration']:.3f} s, {r['wall_s']:.0f} s wall",
              flush=True)
    report(results)
    if args.out:
        Path(args.out).write_text(json.dumps({"env_kwargs": env_kwargs, "command": sys.argv,
                                              "results": results}, indent=1))
    return 0


def report(results: list) -> None:
    """The paired comparison of the first gamma with each other one, every success rule."""
    for r in results:
        r["t_untangled"] = first_time_below(r, 1.3)
        m = summary(r, "t_untangled")
        print(f"gamma={r['gamma']:g}: t(T_c < 1.3) {m[0]:.3f} +- {m[1]:.3f} s ({m[2]}/"
              f"{len(r['seeds'])} reached)")
    for b in results[1:]:
        a = results[0]
        for key in ("t_all", "t_agent", "t_untangled", "T_c_mean"):
            if key == "T_c_mean":
                d = np.asarray(a[key]) - np.asarray(b[key])
                print(f"  {key}: gamma {a['gamma']:g} - {b['gamma']:g} = {d.mean():+.3f} +- "
                      f"{d.std(ddof=1) / math.sqrt(len(d)):.3f}")
                continue
            m, s, wins = paired(a, b, key)
            print(f"  {key}: gamma {a['gamma']:g} - {b['gamma']:g} = {m:+.3f} +- {s:.3f} s "
                  f"(earlier on {wins}/{len(a['seeds'])} seeds)")


if __name__ == "__main__":
    raise SystemExit(main())
