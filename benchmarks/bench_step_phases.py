"""Where one step of the rod model spends its time: each phase of `step.attempt`, timed alone.

    python -m benchmarks.bench_step_phases                         # paper, 8 and 30 worms
    python -m benchmarks.bench_step_phases --worms 8 --fidelity fast --settle 4.0 --json out.json

The scene is the peer comparison's (paper-slow, the authors' 8- or 30-worm start, seed 0), run
for ``--settle`` simulated seconds so that the worms touch and rub. On that state each phase
of the step is called on its own, through the production functions the compiled step calls
(`wormenv.sim.step.attempt`): the position update, the rebuild test and the rebuild itself
(amortised by how often the run rebuilt), the conservative forces, the twist (frames carried in
time, torques, noise, the twist-rate solve), the drive, the friction pairs and the velocity
solve, and the random numbers a step consumes (drawn in blocks by the run's
`numpy.random.Generator`). The whole step is the committed steps of `Simulator.step` over
``--steps`` steps from the same state. Times are the best of ``--repeats`` batches in CPU time
of the process, pinned to one core. Each phase called from Python carries numba's dispatch
(0.3-1 us a call), so the parts add up to more than the whole; the shares are of their sum.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import time
from datetime import datetime, timezone

import numpy as np

from benchmarks.bench_kernels import best_time
from wormenv.sim import Simulator
from wormenv.sim import forces as fc
from wormenv.sim import integrator as it
from wormenv.sim import neighbours as nb
from wormenv.sim import twist as tw
from wormenv.sim.friction import friction_pairs


def measure(n_worms: int, fidelity: str, settle: float, steps: int, repeats: int) -> dict:
    sim = Simulator.from_preset("paper-slow", ic=f"{n_worms}_worms", fidelity=fidelity, seed=0)
    sim.run(settle)
    S = sim.state
    # the whole step first; the phases are then timed on the state it ends in (they only
    # read it), with that step's pair lists
    steps_before = sim.steps
    rebuilds = _count_rebuilds(sim, steps)
    whole = sim.steps - steps_before
    start_cpu = time.process_time()
    sim.step(steps)
    t_whole = (time.process_time() - start_cpu) / steps * 1e6

    S, C, W = sim.state, sim.consts, sim.batch.work
    k, p = 0, int(S.parity[0])
    x, v, a = S.x[k, p], S.v[k, p], S.a[k, p]
    xb = S.x[k, 1 - p].copy()
    link = S.link_pairs[k, :S.n_link_pairs[k]].copy()
    vertex = S.vertex_pairs[k, :S.n_vertex_pairs[k]].copy()
    forces, energies, torques = W.forces[k], W.energies[k], W.torques[k]
    row = S.normals[k, 0].copy()
    batch = 200
    t = {}

    def timed(name, fn, calls=batch):
        t[name] = best_time(fn, repeats, calls) * 1e6

    timed("positions", lambda: it.advance_positions(x, v, a, C.dt, xb))
    timed("rebuild test", lambda: nb.needs_rebuild(x, S.x_ref[k], C))
    t_rebuild = best_time(lambda: nb.rebuild(x, C), repeats, 20) * 1e6
    t["rebuild (amortised)"] = t_rebuild * rebuilds / max(whole, 1)
    timed("conservative forces", lambda: fc.conservative_forces(
        x, S.rest_lengths[k], forces, energies, C, link, vertex))
    if C.twist_on:
        tangent, director = S.tangent[k, p].copy(), S.director[k, p].copy()
        ref_twist = S.reference_twist[k, p].copy()
        theta, omega, alpha_w = S.twist_angle[k, p], S.twist_rate[k, p], S.twist_acceleration[k, p]
        omega_b = np.zeros_like(omega)
        scratch = W.twist_scratch[k]
        timed("twist: frames in time", lambda: tw.advance_reference_frame(
            x, tangent, director, ref_twist))
        timed("twist: torques", lambda: fc.twist_torques(
            x, theta, ref_twist, forces, torques, energies, C))
        if C.n_twist_normals > 0:
            timed("twist: noise", lambda: fc.twist_noise(torques, C, row))
        timed("twist: rate solve", lambda: it.twist_velocity_solve(
            x, omega, alpha_w, torques, C.twist_consts[0], C.twist_consts[1], C.twist_consts[2],
            C.dt, omega_b, scratch[0], scratch[1], scratch[2]))
    timed("drive and force noise", lambda: fc.active_forces(
        forces, C, row, S.head_theta[k], S.head_force[k], S.controlled[k], S.command_force[k],
        S.command_vertical[k], W.xi_head[k]))
    if C.friction_on:
        timed("friction pairs", lambda: friction_pairs(x, link, C.h_friction, C.rest_length,
                                                       C.box))
        fa, fb, coef = friction_pairs(x, link, C.h_friction, C.rest_length, C.box)
    else:
        fa = fb = np.zeros(0, dtype=np.int64)
        coef = np.zeros(0)
    vb = np.zeros_like(v)
    solve_args = (C.integrator, C.mass, C.c_prime, C.inv_denom, C.diag, C.off,
                  C.friction_scale, C.tol, C.max_iter, C.sweeps, v, a, forces, C.dt, fa, fb,
                  coef, W.rhs[k], W.cg[k], W.pdiag[k], W.pscratch[k], vb)
    iterations = it.solve_velocity(*solve_args)
    timed("velocity solve", lambda: it.solve_velocity(*solve_args))
    ab = np.zeros_like(a)
    timed("velocity finish", lambda: it.finish_step(vb, v, a, C.dt, ab))
    # last: drawing a block moves the run's Generator and cursor (the state is not used again)
    block, per_step = S.normals.shape[1], S.normals.shape[2]
    t["random numbers"] = best_time(lambda: sim.batch._draw_block(0), repeats, 2) / block * 1e6
    parts = sum(t.values())
    return {"n_worms": n_worms, "fidelity": fidelity, "settle_s": settle,
            "vertices": int(x.shape[0] * x.shape[1]), "link_pairs": int(link.shape[0]),
            "friction_pairs": int(len(fa)), "cg_iterations": int(iterations),
            "rebuild_every_steps": whole / max(rebuilds, 1), "random_numbers_per_step": per_step,
            "whole_step_us": t_whole, "phases_us": t,
            "shares": {name: value / parts for name, value in t.items()}}


def _count_rebuilds(sim, steps: int) -> int:
    """Steps of ``steps`` after which the pair lists were rebuilt (x_ref moved), one at a time."""
    S = sim.state
    count = 0
    for _ in range(steps):
        before = S.x_ref[0].copy()
        sim.step(1)
        if not np.array_equal(before, S.x_ref[0]):
            count += 1
    return count


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worms", type=int, nargs="+", default=[8, 30])
    ap.add_argument("--fidelity", default="paper")
    ap.add_argument("--settle", type=float, default=2.0,
                    help="simulated seconds before the measurement (default 2)")
    ap.add_argument("--steps", type=int, default=2000, help="steps of the whole-step timing")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    result = {"machine": f"{platform.machine()} {os.cpu_count()} cores",
              "date": datetime.now(timezone.utc).isoformat(timespec="minutes"),
              "load_average": os.getloadavg()[0], "clock": "process CPU", "runs": []}
    for n_worms in args.worms:
        result["runs"].append(measure(n_worms, args.fidelity, args.settle, args.steps,
                                      args.repeats))
    print(f"{result['machine']}, {result['date']} UTC, load {result['load_average']:.1f}; "
          f"{args.fidelity}, seed 0, after {args.settle:g} s; us per step (share of the parts)")
    for run in result["runs"]:
        print(f"\n{run['n_worms']} worms ({run['vertices']} vertices, {run['link_pairs']} link "
              f"pairs, {run['friction_pairs']} friction pairs, {run['cg_iterations']} CG "
              f"iterations, a rebuild every {run['rebuild_every_steps']:.1f} steps, "
              f"{run['random_numbers_per_step']} random numbers a step)")
        for name, value in run["phases_us"].items():
            print(f"  {name:26s} {value:8.2f}  ({100 * run['shares'][name]:4.1f} %)")
        print(f"  {'sum of the parts':26s} {sum(run['phases_us'].values()):8.2f}")
        print(f"  {'whole step (committed)':26s} {run['whole_step_us']:8.2f}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=1)
    return result


if __name__ == "__main__":
    main()
