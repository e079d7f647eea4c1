"""Fidelity variants side by side: the 8-worm reference run and the 30-worm verdicts, interleaved.

Each variant is a preset with some `Fidelity` fields changed, ``NAME=PRESET`` or
``NAME=PRESET:{"field": value}``. For every seed the variants run one after the other (so the
machine's load hits them alike), and each run is one JSON line in ``--out`` (a run already in
the file is skipped: the tool resumes). The 8-worm runs are `benchmarks.validate_reference`'s
(paper-slow, ``8_worms``, gamma = 2, 40 000 steps of 0.373 ms, frames every 75 ms); with
``--pass-through`` frames are also kept every 10 paper steps (3.7 ms) and
`wormenv.topology.pass_through_events` counts the Lk jumps. ``--verdicts`` runs
`benchmarks.verdict_sim`'s 30-worm runs instead (gamma = 1 and 0.125, alpha t = 300).

    python -m benchmarks.fidelity_compare --out out/cmp.jsonl --seeds 0..15 \\
        paper 'lagged=paper:{"integrator": "implicit-lagged", "noise_distribution": "uniform"}'
    python -m benchmarks.fidelity_compare --out out/cmp.jsonl --report

CPU seconds (``time.process_time``) of ``Simulator.run`` alone are recorded per run; the report
gives, per variant, CPU per simulated second as the median over seeds and the best (min), and
its ratio to the first variant as the median of the per-seed ratios (same seed, run
back to back).
"""
from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from benchmarks.validate_reference import FRAME_STEPS, STEPS, measure
from wormenv.errors import SimulationUnstable
from wormenv.params import preset
from wormenv.sim import Scene, Simulator
from wormenv.sim.fidelity import as_fidelity

PASS_EVERY = 10          # paper steps between the frames that the pass-through count compares


def parse_variant(text):
    name, _, spec = text.partition("=")
    base, _, changes = (spec or name).partition(":")
    fidelity = as_fidelity(base).replace(**(json.loads(changes) if changes else {}))
    return name, fidelity


def parse_seeds(text):
    """'0..15' or '0,2,5..7'."""
    seeds = []
    for v in text.split(","):
        if ".." in v:
            a, b = v.split("..")
            seeds.extend(range(int(a), int(b) + 1))
        else:
            seeds.append(int(v))
    return seeds


def run_reference(fidelity, seed, steps, pass_through):
    params = preset("paper-slow")
    sim = Simulator.from_preset("paper-slow", ic="8_worms", gamma=2.0, seed=seed,
                                fidelity=fidelity, scene=Scene("dish"))
    every = PASS_EVERY if pass_through else FRAME_STEPS
    stride = max(1, int(round(every * params.dt / sim.dt)))
    load = os.getloadavg()[0]
    c0, w0 = time.process_time(), time.perf_counter()
    traj = sim.run(int(round(steps * params.dt / sim.dt)) * sim.dt, every_steps=stride)
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    positions = traj.positions
    frames = positions[::FRAME_STEPS // every]
    m = measure(frames, FRAME_STEPS * params.dt, sim.scene.dish_radius, sim.rest_length)
    out = {"speed": float(m["speed"]), "strain": float(m["strain"]),
           "T_c": [float(v) for v in m["T_c"]], "T_f": [float(v) for v in m["T_f"]],
           "cpu_s": cpu, "wall_s": wall, "sim_s": float(traj.times[-1]),
           "substepped": int(sim.substepped), "load": load}
    if pass_through:
        from wormenv.topology import pass_through_events
        out["pass_through"] = int(len(pass_through_events(positions, within=3.0)))
    return out


def run_verdict(fidelity, seed, gamma):
    from benchmarks.verdict_sim import t_c_equilibrium
    load = os.getloadavg()[0]
    c0 = time.process_time()
    tce, tf, v, wall = t_c_equilibrium(fidelity, gamma, seed)
    # the T_c^e measures are inside; their CPU is small next to the 30-worm run
    return {"T_c_e": float(tce), "T_f_200": float(tf), "speed": float(v),
            "cpu_s": time.process_time() - c0, "wall_s": wall, "load": load}


def done_keys(path):
    keys = set()
    if path.is_file():
        for line in path.read_text().splitlines():
            if line.strip():
                r = json.loads(line)
                keys.add((r["kind"], r["variant"], r["seed"], r.get("gamma")))
    return keys


def report(path, names=None):
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    order = []
    for r in rows:
        if r["variant"] not in order:
            order.append(r["variant"])
    if names:
        order = [n for n in names if n in order]
    ref = [r for r in rows if r["kind"] == "reference" and "error" not in r]
    if ref:
        loads = [r["load"] for r in ref]
        print(f"8 worms, gamma = 2, {len(ref)} runs; load average {min(loads):.1f}-{max(loads):.1f}")
        base = {r["seed"]: r["cpu_s"] / r["sim_s"] for r in ref if r["variant"] == order[0]}
        for name in order:
            rs = [r for r in ref if r["variant"] == name]
            if not rs:
                continue
            v = np.array([r["speed"] for r in rs])
            tc = np.array([r["T_c"][-1] for r in rs])
            cps = np.array([r["cpu_s"] / r["sim_s"] for r in rs])
            ratio = [base[r["seed"]] / (r["cpu_s"] / r["sim_s"]) for r in rs if r["seed"] in base]
            n = len(rs)
            se = (lambda a: a.std(ddof=1) / np.sqrt(len(a)) if len(a) > 1 else 0.0)
            pt = [r["pass_through"] for r in rs if "pass_through" in r]
            pts = (f"; pass-through {sum(pt)} in {len(pt)} runs" if pt else "")
            print(f"{name:24s} n={n:2d} v {v.mean():6.1f} +- {se(v):4.1f} (sd {v.std(ddof=1) if n > 1 else 0:4.1f})"
                  f" T_c end {tc.mean():4.2f} +- {se(tc):4.2f} (sd {tc.std(ddof=1) if n > 1 else 0:4.2f})"
                  f" > 2 in {int((tc > 2).sum())}/{n}; CPU/sim s median {np.median(cps):.3f}"
                  f" best {cps.min():.3f}; x{order[0]} {np.median(ratio) if ratio else float('nan'):.2f}"
                  f"; substepped {sum(r['substepped'] for r in rs)}{pts}")
    ver = [r for r in rows if r["kind"] == "verdict" and "error" not in r]
    if ver:
        loads = [r["load"] for r in ver]
        print(f"30 worms, alpha t = 300, {len(ver)} runs; load average "
              f"{min(loads):.1f}-{max(loads):.1f}")
        for name in order:
            for gamma in sorted({r["gamma"] for r in ver}, reverse=True):
                rs = [r for r in ver if r["variant"] == name and r["gamma"] == gamma]
                if not rs:
                    continue
                tce = np.array([r["T_c_e"] for r in rs])
                cps = np.array([r["cpu_s"] for r in rs])
                print(f"{name:24s} gamma {gamma:5.3f} seeds {[r['seed'] for r in rs]} T_c^e "
                      f"{' '.join(f'{t:.2f}' for t in tce)} mean {tce.mean():.2f} "
                      f"({'tangled' if tce.mean() > 2 else 'untangled'}); T_f200 "
                      f"{' '.join(format(r['T_f_200'], '.2f') for r in rs)}; v "
                      f"{np.mean([r['speed'] for r in rs]):.1f}; CPU s {' '.join(f'{c:.0f}' for c in cps)}")
    errors = [r for r in rows if "error" in r]
    for r in errors:
        print(f"{r['variant']} seed {r['seed']} gamma {r.get('gamma')}: {r['error']}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("variants", nargs="*")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--seeds", default="0..15", help="'0..15' or '0,2,5..7'")
    ap.add_argument("--steps", type=int, default=STEPS)
    ap.add_argument("--verdicts", action="store_true", help="the 30-worm verdict runs instead")
    ap.add_argument("--gammas", type=float, nargs="+", default=[1.0, 0.125])
    ap.add_argument("--pass-through", action="store_true")
    ap.add_argument("--report", action="store_true")
    args = ap.parse_args(argv)
    if args.report:
        report(args.out, [v.partition("=")[0] for v in args.variants] or None)
        return
    variants = [parse_variant(v) for v in args.variants]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    done = done_keys(args.out)
    # compile every variant's kernels outside the timed runs
    for name, fid in variants:
        Simulator.from_preset("paper-slow", ic="8_worms", gamma=2.0, seed=0, fidelity=fid,
                              scene=Scene("dish")).run(50 * preset("paper-slow").dt)
    jobs = ([(s, g) for s in parse_seeds(args.seeds) for g in args.gammas] if args.verdicts
            else [(s, None) for s in parse_seeds(args.seeds)])
    for seed, gamma in jobs:
        for name, fid in variants:
            kind = "verdict" if args.verdicts else "reference"
            if (kind, name, seed, gamma) in done:
                continue
            rec = {"kind": kind, "variant": name, "seed": seed, "gamma": gamma,
                   "fidelity": fid.to_dict(), "steps": args.steps,
                   "utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
            try:
                rec.update(run_verdict(fid, seed, gamma) if args.verdicts
                           else run_reference(fid, seed, args.steps, args.pass_through))
            except SimulationUnstable as exc:
                rec["error"] = f"unstable: {exc}"
            with args.out.open("a") as fh:
                fh.write(json.dumps(rec) + "\n")
            msg = rec.get("error") or (f"T_c^e {rec['T_c_e']:.2f}" if args.verdicts else
                                       f"v {rec['speed']:.1f} T_c {rec['T_c'][-1]:.2f}")
            print(f"{name} seed {seed} gamma {gamma}: {msg}, CPU {rec.get('cpu_s', 0):.1f} s, "
                  f"load {os.getloadavg()[0]:.1f}", flush=True)
    report(args.out, [n for n, _ in variants])


if __name__ == "__main__":
    main()
