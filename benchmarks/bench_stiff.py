"""CPU per simulated second of the linearly implicit stiff terms against the explicit `paper`.

    python -m benchmarks.bench_stiff --worms 8 30 --T 2.0 --repeats 3

Each variant is the `paper` fidelity with the changes in ``VARIANTS`` (the stiff terms linearly
implicit at 2, 4 and 8 times the paper's dt, with soft walls and the CG to 1e-4, as the
`benchmarks.speed_accuracy` rows), on the paper-slow scene at gamma = 2, seed 0, simulated for
``--T`` seconds from the start. Runs are interleaved (every variant once, then again) and the
best of ``--repeats`` CPU times (process time, one thread) is kept; the table gives CPU seconds
per simulated second, the ratio to explicit `paper` at its dt, the mean CG iterations per step
and the steps retried in substeps.
"""
from __future__ import annotations

import argparse
import os
import sys
import time
import warnings

IMPLICIT = {"stiff_terms": "linear-implicit", "walls": "soft", "solver_tol": 1e-4}
VARIANTS = {
    "paper": {},
    "paper, soft walls": {"walls": "soft"},
    "implicit x1": IMPLICIT | {"dt_factor": 1.0},
    "implicit x2": IMPLICIT | {"dt_factor": 2.0},
    "implicit x4": IMPLICIT | {"dt_factor": 4.0},
    "implicit x8": IMPLICIT | {"dt_factor": 8.0},
}


def one_run(n_worms: int, changes: dict, T: float, seed: int = 0):
    """(CPU seconds per simulated second, mean CG iterations, substepped steps)."""
    from wormenv.sim import Simulator
    from wormenv.sim.fidelity import FIDELITY_PRESETS

    fid = FIDELITY_PRESETS["paper"].replace(**changes)
    sim = Simulator.from_preset("paper-slow", ic=f"{n_worms}_worms", gamma=2.0, seed=seed,
                                fidelity=fid)
    sim.step(2)                                   # compiled and warm
    n = max(1, int(round(T / sim.dt)))
    chunk = max(1, n // 50)
    iters, done = [], 0
    start = time.process_time()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        while done < n:
            k = min(chunk, n - done)
            sim.step(k)
            done += k
            iters.append(sim.last_iterations)
    cpu = time.process_time() - start
    return cpu / (n * sim.dt), sum(iters) / len(iters), sim.substepped


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worms", type=int, nargs="+", default=[8, 30])
    ap.add_argument("--T", type=float, default=2.0, help="simulated seconds per run")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    args = ap.parse_args(argv)
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    print(f"load average at start: {os.getloadavg()[0]:.1f}; {time.strftime('%H:%M:%S', time.gmtime())} UTC")
    print("| worms | variant | CPU s / sim s (best) | x paper | CG iterations | substepped |")
    print("| ---: | --- | ---: | ---: | ---: | ---: |")
    for n in args.worms:
        best = {v: None for v in args.variants}
        for _ in range(args.repeats):
            for v in args.variants:
                r = one_run(n, VARIANTS[v], args.T)
                if best[v] is None or r[0] < best[v][0]:
                    best[v] = r
        ref = best.get("paper")
        for v in args.variants:
            cpu, it, sub = best[v]
            ratio = f"{ref[0] / cpu:.2f}" if ref else "-"
            print(f"| {n} | {v} | {cpu:.3f} | {ratio} | {it:.1f} | {sub} |", flush=True)
    print(f"load average at end: {os.getloadavg()[0]:.1f}; {time.strftime('%H:%M:%S', time.gmtime())} UTC")
    return 0


if __name__ == "__main__":
    sys.exit(main())
