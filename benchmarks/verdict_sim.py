"""Does a fidelity keep the paper's verdicts? 30 worms, tangling (gamma = 1) against untangling
(gamma = 0.125) gaits, T_c^e = mean T_c at r = 1.25 h over alpha t > 200 (eq. 18), so runs go to
alpha t = 300 (``wormenv.topology.equilibrium_contact_link`` refuses shorter ones), and T_f at
alpha t = 200 (eq. 20).

    python -m benchmarks.verdict_sim --fidelity fast paper --seeds 0 1 2

The supplement's 30-worm runs at R = 3.4 give T_c^e > 2.3 for gamma = 1 and < 1.3 for
gamma = 0.125 (sec. 3, Fig. S10); here the worms keep the paper-slow head force, so R follows
from the simulated speed and the tangle spacing of the run.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from wormenv.errors import SimulationUnstable
from wormenv.sim import Simulator
from wormenv.topology import equilibrium_contact_link
from wormenv.topology.stats import EQUILIBRIUM_MIN_WINDOW, EQUILIBRIUM_START


def t_c_equilibrium(fidelity: str, gamma: float, seed: int,
                    alpha_t: float = EQUILIBRIUM_START + EQUILIBRIUM_MIN_WINDOW,
                    ic: str = "30_worms", scene="dish", preset: str = "paper-slow",
                    **param_changes):
    """(T_c^e over alpha t > 200, T_f at alpha t = 200, mean head speed, wall seconds).

    ``fidelity`` a preset name or a `Fidelity`; ``scene`` a kind or a `Scene`; ``ic`` anything
    `Simulator.from_preset` takes; ``preset`` the parameter set (``paper-s10``: Fig. S10's
    squares); ``param_changes`` go to the preset (``drive__force=52``)."""
    if alpha_t < EQUILIBRIUM_START + EQUILIBRIUM_MIN_WINDOW:     # fail before the long run
        raise ValueError(f"alpha_t must be >= {EQUILIBRIUM_START + EQUILIBRIUM_MIN_WINDOW:g} "
                         f"for T_c^e (eq. 18), got {alpha_t:g}")
    sim = Simulator.from_preset(preset, ic=ic, gamma=gamma, seed=seed, fidelity=fidelity,
                                scene=scene, **param_changes)
    alpha = sim.params.drive.alpha
    t0 = time.perf_counter()
    # whole steps past alpha_t: a run rounded to the nearest step can end a fraction of a step
    # short of it (at dt x2 or x4), which eq. 18's window refuses
    n_steps = int(np.floor(alpha_t / alpha / sim.dt)) + 1
    traj = sim.run(n_steps * sim.dt, record_every=2.0 / alpha)       # a frame per alpha t = 2
    wall = time.perf_counter() - t0
    late = np.nonzero(traj.times * alpha > EQUILIBRIUM_START)[0]
    at_200 = int(np.argmin(np.abs(traj.times * alpha - EQUILIBRIUM_START)))
    stats = traj.tangle_stats(frames=np.concatenate([[at_200], late]))
    t_c_e = equilibrium_contact_link(stats["time"][1:], stats["T_c"][1:], alpha)
    return t_c_e, float(stats["T_f"][0]), traj.mean_head_speed(), wall


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fidelity", nargs="+", default=["fast", "paper"])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--gammas", type=float, nargs="+", default=[1.0, 0.125])
    ap.add_argument("--alpha-t", type=float, default=EQUILIBRIUM_START + EQUILIBRIUM_MIN_WINDOW,
                    help="run length in alpha t (>= 300: eq. 18 averages over alpha t > 200)")
    args = ap.parse_args(argv)
    print(f"{'fidelity':9s} {'gamma':>6s} {'seed':>4s} {'T_c^e':>6s} {'T_f200':>6s} {'v mm/s':>7s} {'wall s':>7s}")
    for fid in args.fidelity:
        for gamma in args.gammas:
            values = []
            for seed in args.seeds:
                try:
                    tce, tfe, v, wall = t_c_equilibrium(fid, gamma, seed, args.alpha_t)
                except SimulationUnstable as exc:
                    print(f"{fid:9s} {gamma:6.3f} {seed:4d} unstable: {exc}", flush=True)
                    continue
                values.append(tce)
                print(f"{fid:9s} {gamma:6.3f} {seed:4d} {tce:6.2f} {tfe:6.2f} {v:7.1f} {wall:7.1f}",
                      flush=True)
            if values:
                verdict = "tangled" if np.mean(values) > 2 else "untangled"
                print(f"{fid:9s} {gamma:6.3f} mean T_c^e {np.mean(values):.2f} "
                      f"(range {min(values):.2f}-{max(values):.2f}): {verdict}", flush=True)


if __name__ == "__main__":
    main()
