"""Pass-through events per fidelity: how often two worms cross through each other.

A crossing of two worms through one another changes their linking number by about 1 within a
step; the worms' own motion changes it smoothly. Runs a preset's scene (default paper-slow on
``8_worms`` at gamma = 2), records every ``--every`` steps, and counts the frame-to-frame jumps
|dLk| > 0.5 over the worm pairs closer than ``--within`` mm and |dWr| > 1 of each worm
(`wormenv.topology.pass_through_events`; at 10 steps = 3.7 ms apart a head at 110 mm/s moves
0.4 mm, far less than it takes to wind once around a worm).

``--vertex-contact on off`` runs each case with and without vertex-vertex contact (the default
keeps the preset's choice): the number that says where vertex contact is needed. The paper's
fast runs (paper-fast, 844 mm/s, 10 us steps) turn it on; the slow ones do not.

    python -m benchmarks.pass_through --fidelity paper accurate --steps 20000
    python -m benchmarks.pass_through --preset paper-fast --ic 21_worms_tangled_IC --gamma 0.2 \\
        --fidelity fast --steps 20000 --every 20 --vertex-contact on off --seeds 0 1 2
"""
from __future__ import annotations

import argparse
import time

from wormenv.sim import Simulator
from wormenv.topology import pass_through_events

VERTEX_CONTACT = {"preset": None, "on": True, "off": False}


def count_pass_throughs(fidelity: str, steps: int, every: int, seed: int,
                        preset_name: str = "paper-slow", ic: str = "8_worms",
                        gamma: float = 2.0, vertex_contact: bool | None = None,
                        within: float = 2.0):
    """(events, simulated s, wall s of the stepping, worms) of one run of ``steps`` preset steps."""
    changes = {} if vertex_contact is None else {"vertex_contact": vertex_contact}
    sim = Simulator.from_preset(preset_name, ic=ic, gamma=gamma, seed=seed, fidelity=fidelity,
                                **changes)
    base_dt = sim.params.dt
    n_steps = int(round(steps * base_dt / sim.dt))
    stride = max(1, int(round(every * base_dt / sim.dt)))
    t0 = time.process_time()
    traj = sim.run(n_steps * sim.dt, every_steps=stride)
    cpu = time.process_time() - t0
    events = len(pass_through_events(traj.positions, within=within))
    return events, float(traj.times[-1]), cpu, traj.positions.shape[1]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fidelity", nargs="+", default=["fast", "paper", "accurate"])
    ap.add_argument("--preset", default="paper-slow")
    ap.add_argument("--ic", default="8_worms")
    ap.add_argument("--gamma", type=float, default=2.0)
    ap.add_argument("--steps", type=int, default=20_000, help="steps of the preset's dt")
    ap.add_argument("--every", type=int, default=10, help="record a frame every this many steps")
    ap.add_argument("--within", type=float, default=2.0,
                    help="mm: test the pairs closer than this (>= 2x a frame's largest move)")
    ap.add_argument("--vertex-contact", nargs="+", default=["preset"],
                    choices=sorted(VERTEX_CONTACT), dest="vertex_contact")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    args = ap.parse_args(argv)
    print(f"{args.preset}, {args.ic}, gamma = {args.gamma:g}, {args.steps} steps, a frame every "
          f"{args.every}")
    print(f"{'fidelity':9s} {'vertex':>6s} {'seed':>4s} {'events':>6s} {'per worm per s':>14s} "
          f"{'CPU s':>7s}")
    for fid in args.fidelity:
        for vc in args.vertex_contact:
            for seed in args.seeds:
                events, t, cpu, worms = count_pass_throughs(
                    fid, args.steps, args.every, seed, args.preset, args.ic, args.gamma,
                    VERTEX_CONTACT[vc], args.within)
                print(f"{fid:9s} {vc:>6s} {seed:4d} {events:6d} {events / (worms * t):14.3f} "
                      f"{cpu:7.1f}", flush=True)


if __name__ == "__main__":
    main()
