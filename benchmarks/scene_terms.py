"""What a scene's automatic choices save: the numbers behind "compute only what the scene needs".

Two measurements, side by side in one process, CPU seconds (``time.process_time``):

1. walls: the 8-worm start stepped in a dish (floor and wall terms) against the same worms in
   free space (no wall term at all: ``active_terms`` lists none), for each fidelity;
2. topology: ``tangle_stats`` of the authors' 30- and 100-worm starts and of the 21-worm tangle,
   reading only the contact part (T_c, T_f: Lk of the touching pairs) against reading every
   pair's linking number as well (``.linking``, what T_L and T_W need).

    python -m benchmarks.scene_terms               # ~1 min on one core
    python -m benchmarks.scene_terms --steps 4000 --repeat 5
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from wormenv.sim import Simulator
from wormenv.sim.initial import resolve_initial_condition
from wormenv.params import preset
from wormenv.topology import tangle_stats


def wall_cost(fidelity: str, steps: int, seed: int = 0) -> dict:
    """CPU s per step of the 8-worm start in a dish and in free space, and the terms of each."""
    out = {}
    for scene in ("dish", "free"):
        sim = Simulator.from_preset("paper-slow", ic="8_worms", gamma=2.0, seed=seed,
                                    fidelity=fidelity, scene=scene)
        sim.step(10)                       # compiled and warm before the clock starts
        t0 = time.process_time()
        sim.step(steps)
        out[scene] = {"cpu_per_step": (time.process_time() - t0) / steps,
                      "terms": sim.active_terms}
    return out


def topology_cost(ic: str, repeat: int) -> dict:
    """CPU s of tangle_stats' contact part and of contact part + every pair's Lk."""
    x = resolve_initial_condition(ic, preset("paper-slow").worm).positions
    tangle_stats(x).linking                # compiled before the clock starts
    t0 = time.process_time()
    for _ in range(repeat):
        s = tangle_stats(x)
        s.total_contact_link
    contact = (time.process_time() - t0) / repeat
    t0 = time.process_time()
    for _ in range(repeat):
        s = tangle_stats(x)
        s.total_contact_link
        s.linking
    full = (time.process_time() - t0) / repeat
    n = x.shape[0]
    return {"worms": n, "pairs": n * (n - 1) // 2, "touching": int(len(s.touching)),
            "contact_s": contact, "all_pairs_s": full}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--fidelity", nargs="+", default=["fast", "paper"])
    args = ap.parse_args(argv)
    print("walls: 8 worms, paper-slow, CPU ms per step")
    for fid in args.fidelity:
        r = wall_cost(fid, args.steps)
        d, f = r["dish"]["cpu_per_step"], r["free"]["cpu_per_step"]
        extra = sorted(set(r["dish"]["terms"]) - set(r["free"]["terms"]))
        print(f"  {fid:6s} dish {1e3 * d:.3f}  free {1e3 * f:.3f}  dish / free {d / f:.2f}"
              f"  (terms only in the dish: {', '.join(extra)})", flush=True)
    print("topology: tangle_stats, CPU ms per call")
    for ic in ("30_worms", "21_worms_tangled_IC", "100_worms"):
        r = topology_cost(ic, args.repeat)
        print(f"  {ic:20s} {r['worms']:3d} worms, {r['touching']:4d} of {r['pairs']:4d} pairs "
              f"touching: contact part {1e3 * r['contact_s']:.3f}, + every pair's Lk "
              f"{1e3 * r['all_pairs_s']:.3f} ({r['all_pairs_s'] / r['contact_s']:.1f}x)",
              flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
