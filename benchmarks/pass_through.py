"""Pass-through events per fidelity: how often two worms cross through each other.

A crossing of two worms through one another changes their linking number by about 1 within a
step; the worms' own motion changes it smoothly. Runs paper-slow on ``8_worms`` (gamma = 2),
records every ``--every`` steps, and counts the frame-to-frame jumps |dLk| > 0.5 over all worm
pairs and |dWr| > 1 of each worm (`wormenv.topology.pass_through_events`; at 10 steps = 3.7 ms
apart a head at 110 mm/s moves 0.4 mm, far less than it takes to wind once around a worm).

    python -m benchmarks.pass_through --fidelity paper accurate --steps 20000
"""
from __future__ import annotations

import argparse
import time

from wormenv.params import preset
from wormenv.sim import Simulator
from wormenv.topology import pass_through_events


def count_pass_throughs(fidelity: str, steps: int, every: int, seed: int):
    params = preset("paper-slow")
    sim = Simulator.from_preset("paper-slow", ic="8_worms", gamma=2.0, seed=seed,
                                fidelity=fidelity)
    n_steps = int(round(steps * params.dt / sim.dt))
    stride = max(1, int(round(every * params.dt / sim.dt)))
    t0 = time.perf_counter()
    traj = sim.run(n_steps * sim.dt, every_steps=stride)
    wall = time.perf_counter() - t0
    events = len(pass_through_events(traj.positions))
    return events, traj.times[-1], wall


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fidelity", nargs="+", default=["fast", "paper", "accurate"])
    ap.add_argument("--steps", type=int, default=20_000, help="paper-slow steps of 0.373 ms")
    ap.add_argument("--every", type=int, default=10)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0])
    args = ap.parse_args(argv)
    print(f"{'fidelity':9s} {'seed':>4s} {'events':>6s} {'per worm per s':>14s} {'wall s':>7s}")
    for fid in args.fidelity:
        for seed in args.seeds:
            events, t, wall = count_pass_throughs(fid, args.steps, args.every, seed)
            print(f"{fid:9s} {seed:4d} {events:6d} {events / (8 * t):14.3f} {wall:7.1f}",
                  flush=True)


if __name__ == "__main__":
    main()
