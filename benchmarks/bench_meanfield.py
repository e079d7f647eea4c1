"""Mean-field benchmarks: phase-diagram speed and the convergence of T against dt.

    python -m benchmarks.bench_meanfield                 # 30 x 30 x 1000 phase diagram, 2 jobs
    python -m benchmarks.bench_meanfield --convergence   # T(dt) at a few gaits
    python -m benchmarks.bench_meanfield --quick         # a 6 x 6 x 200 smoke run

Numbers are printed; docs/meanfield.md quotes them with the machine and date.
"""
from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np

from wormenv.meanfield.tangling import (MAX_PATH_STEP, MAX_TURN_STEP, default_gammas,
                                        default_loop_numbers, default_time_step,
                                        phase_diagram, tangling_index)

CONVERGENCE_GAITS = ((0.2, 1.0), (0.5, 1.5), (2.0, 1.0), (1.0, 3.4), (2.0, 0.5))


def bench_phase_diagram(n_gamma: int, n_r: int, n_traj: int, jobs: int, seed: int) -> None:
    # compile (or load the cache) outside the timing
    tangling_index(1.0, 1.0, n_traj=2, seed=0)
    gammas, rs = default_gammas(n_gamma), default_loop_numbers(n_r)
    t0, c0 = time.perf_counter(), time.process_time()
    pd = phase_diagram(gammas, rs, n_traj=n_traj, seed=seed, jobs=jobs, progress=False)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    steps = n_gamma * n_traj * sum(int(np.ceil(25.0 / r / default_time_step(r))) for r in rs)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"phase diagram {n_r} R x {n_gamma} gamma x {n_traj} trajectories, jobs={jobs}, "
          f"seed={seed}: {wall:.1f} s wall, {cpu:.1f} s CPU ({steps:.3g} head steps, "
          f"{cpu / steps * 1e9:.0f} ns CPU per step; load average {load:.1f})")
    print(f"  T range {pd.mean.min():.2f} .. {pd.mean.max():.2f}; "
          f"critical gamma at R = {rs[0]:.2f}, {rs[n_r // 2]:.2f}, {rs[-1]:.2f}: "
          + ", ".join(f"{g:.3f}" for g in pd.critical_gamma().gamma[[0, n_r // 2, -1]]))


def bench_convergence(n_traj: int, seed: int) -> None:
    factors = (4.0, 2.0, 1.0, 0.5, 0.25)
    print(f"T against dt ({n_traj} trajectories, seed {seed}); default caps: turn "
          f"{MAX_TURN_STEP} per step, path {MAX_PATH_STEP} l per step (factor 1)")
    print("gamma     R  " + "  ".join(f"x{f:<4g} (dt)      " for f in factors))
    for gamma, r in CONVERGENCE_GAITS:
        cells = []
        for f in factors:
            dt = f * default_time_step(r)
            t0 = time.perf_counter()
            m, s = tangling_index(gamma, r, n_traj=n_traj, seed=seed, dt=dt)
            cells.append(f"{m:5.3f}+-{s:4.3f} ({dt:.4f})")
            _ = time.perf_counter() - t0
        print(f"{gamma:5.2f} {r:5.2f}  " + "  ".join(cells), flush=True)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--convergence", action="store_true")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--n-traj", type=int, default=None)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    print(f"machine: {platform.node()} {platform.processor() or platform.machine()}, "
          f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    if args.convergence:
        bench_convergence(args.n_traj or 20000, args.seed)
    elif args.quick:
        bench_phase_diagram(6, 6, args.n_traj or 200, args.jobs, args.seed)
    else:
        bench_phase_diagram(30, 30, args.n_traj or 1000, args.jobs, args.seed)


if __name__ == "__main__":
    main()
