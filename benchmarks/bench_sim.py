"""Speed of the rod simulator: us per vertex per step at 8, 30 and 100 worms, and the 40 000-step
8-worm reference run, for each fidelity preset.

    python -m benchmarks.bench_sim [--fidelity fast paper accurate] [--steps 1000]

Targets (issue 3): paper-slow on 30 worms <= 0.2 us per vertex per step on one core; the cost per
vertex-step at 100 worms within 1.5x of that at 8; 40 000 steps of 8 worms <= 10 s. Each case
first runs 300 steps (compilation, and the worms leave their straight start), then times
``--steps`` steps; CPU time of this process (time.process_time) is printed next to the wall
time because the reference machine is shared, and the load average says how shared it was.
"""
from __future__ import annotations

import argparse
import os
import time

from wormenv.sim import Simulator


def time_steps(ic: str, fidelity: str, steps: int, warmup: int = 300, seed: int = 0):
    sim = Simulator.from_preset("paper-slow", ic=ic, gamma=2.0, seed=seed, fidelity=fidelity)
    sim.step(warmup)
    wall0, cpu0 = time.perf_counter(), time.process_time()
    sim.step(steps)
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    n_vertices = sim.n_worms * sim.n_vertices
    return sim, wall, cpu, n_vertices


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fidelity", nargs="+", default=["fast", "paper", "accurate"])
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--ics", nargs="+", default=["8_worms", "30_worms", "100_worms"])
    ap.add_argument("--reference-steps", type=int, default=40_000)
    args = ap.parse_args(argv)
    print(f"load average before: {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)")
    print(f"{'fidelity':9s} {'ic':10s} {'vertices':>8s} {'us/vertex/step':>15s} "
          f"{'(cpu)':>7s} {'us/step':>8s} {'64k steps':>9s} {'CG iters':>8s}")
    per_vertex = {}
    for fid in args.fidelity:
        for ic in args.ics:
            sim, wall, cpu, nv = time_steps(ic, fid, args.steps)
            pv_wall = wall / args.steps / nv * 1e6
            pv_cpu = cpu / args.steps / nv * 1e6
            per_vertex[fid, ic] = pv_cpu
            print(f"{fid:9s} {ic:10s} {nv:8d} {pv_wall:15.3f} {pv_cpu:7.3f} "
                  f"{wall / args.steps * 1e6:8.0f} {64_000 * wall / args.steps:8.1f}s "
                  f"{sim.last_iterations:8d}", flush=True)
        if (fid, "8_worms") in per_vertex and (fid, "100_worms") in per_vertex:
            print(f"{fid:9s} cost per vertex-step, 100 worms / 8 worms (cpu): "
                  f"{per_vertex[fid, '100_worms'] / per_vertex[fid, '8_worms']:.2f}")
    for fid in args.fidelity:
        sim = Simulator.from_preset("paper-slow", ic="8_worms", gamma=2.0, seed=0, fidelity=fid)
        sim.step(10)
        n = int(round(args.reference_steps * sim.params.dt / sim.dt))
        wall0, cpu0 = time.perf_counter(), time.process_time()
        sim.step(n)
        print(f"{fid:9s} 8_worms, alpha t = 126 ({n} steps of {sim.dt * 1e3:.3f} ms): "
              f"{time.perf_counter() - wall0:.1f} s wall, {time.process_time() - cpu0:.1f} s cpu",
              flush=True)
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
