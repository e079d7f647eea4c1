"""Cost of each force kernel and of the broadphase, in microseconds per vertex per call.

    python -m benchmarks.bench_kernels             # 8 and 100 worms
    python -m benchmarks.bench_kernels --worms 8 30 100 --json out.json

Two layouts per worm count, both with the paper-slow worm (42 vertices, h = 0.5 mm):
``straight`` is the reference layout (parallel worms 4.17 mm apart, no contact) and ``pile`` a
crowded, tangle-like state (smooth random-walk worms packed at constant areal density, so that a
link touches about two others) where the contact and friction kernels have work to do. Pair lists
are built as the simulator builds its Verlet lists: cutoff 2 h_eff + skin with the simulator's
skin (``SKIN_FRACTION`` h; 2 h_eff + max |e| + skin for ``segment``). ``--positions file.npy``
adds a layout read from an (N, n, 3) array in mm, a simulated tangle for instance. Each timing is the best of several repeats of a batch
of calls from Python (dispatch overhead, about 0.2 us per call, included), after compilation, in
CPU time of the process (``--wall`` for wall-clock time); the process is pinned to one core. The whole simulator's target is 0.2 us per vertex per step.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import time
from datetime import datetime, timezone

import numpy as np

from wormenv import broadphase
from wormenv.params import WormParams
from wormenv.sim import contact, elastic, friction, twist

try:                      # the Verlet skin in worm radii, as the simulator builds its lists
    from wormenv.sim.simulator import SKIN_FRACTION as SKIN_RADII
except ImportError:       # pragma: no cover - the simulator is another engineer's module
    SKIN_RADII = 1.0
AREA_PER_WORM = 60.0      # mm^2 of slab per worm in the ``pile`` layout


def straight_layout(n_worms: int, worm: WormParams) -> np.ndarray:
    """Parallel worms along x, 4.17 mm apart (the 8_worms spacing), in columns of 25."""
    n = worm.n_vertices
    x = np.zeros((n_worms, n, 3))
    for w in range(n_worms):
        column, row = divmod(w, 25)
        x[w, :, 0] = np.arange(n) * worm.edge_length + column * (worm.length + 5.0)
        x[w, :, 1] = row * 4.17
        x[w, :, 2] = 0.9
    return x


def pile_layout(n_worms: int, worm: WormParams, rng: np.random.Generator) -> np.ndarray:
    """Smooth random-walk worms (0.25 rad per edge) reflected inside a square slab of
    ``AREA_PER_WORM`` mm^2 per worm and 0.5-3 mm high: the same crowding at any worm count."""
    n, l0 = worm.n_vertices, worm.edge_length
    side = math.sqrt(AREA_PER_WORM * n_worms)
    x = np.zeros((n_worms, n, 3))
    for w in range(n_worms):
        x[w, 0] = [side * rng.random(), side * rng.random(), rng.uniform(0.5, 3.0)]
        heading, climb = 2 * math.pi * rng.random(), 0.0
        for k in range(1, n):
            heading += rng.normal(0, 0.25)
            climb = 0.8 * climb + rng.normal(0, 0.1)
            step = np.array([math.cos(heading), math.sin(heading), climb])
            nxt = x[w, k - 1] + l0 * step / np.linalg.norm(step)
            # reflect at the slab's faces
            if not 0.0 <= nxt[0] <= side:
                heading = math.pi - heading
            if not 0.0 <= nxt[1] <= side:
                heading = -heading
            if not 0.5 <= nxt[2] <= 3.0:
                climb = -climb
            step = np.array([math.cos(heading), math.sin(heading), climb])
            x[w, k] = x[w, k - 1] + l0 * step / np.linalg.norm(step)
    return x


def best_time(fn, repeats: int, batch: int, clock=time.process_time) -> float:
    """Best time of one call over ``repeats`` batches of ``batch`` calls, in s.

    The default clock is the process's CPU time: on a shared machine the wall clock also counts
    the time other processes hold the core, which says nothing about the kernel.
    """
    fn()
    best = math.inf
    for _ in range(repeats):
        t0 = clock()
        for _ in range(batch):
            fn()
        best = min(best, (clock() - t0) / batch)
    return best


def measure(x: np.ndarray, worm: WormParams, repeats: int, clock=time.process_time) -> dict:
    n_vertices = x.size // 3
    l0, K, p0 = worm.edge_length, worm.contact_stiffness, worm.contact_stiffening
    h_link, h_vertex, skin = worm.link_contact_radius, worm.vertex_contact_radius, \
        SKIN_RADII * worm.radius
    longest = float(np.linalg.norm(np.diff(x, axis=1), axis=-1).max())
    forces = np.zeros_like(x)
    torques = np.zeros((x.shape[0], x.shape[1] - 1))
    v = np.random.default_rng(1).normal(size=x.shape)
    omega = np.random.default_rng(2).normal(size=torques.shape)
    theta = 0.1 * omega
    tangent, director = twist.initial_reference_frame(x)
    ref_twist = np.zeros((x.shape[0], x.shape[1] - 2))

    cut_paper = broadphase.link_cutoff(h_link, longest, "paper", skin)
    cut_segment = broadphase.link_cutoff(h_link, longest, "segment", skin)
    paper_pairs = broadphase.link_pairs(x, cut_paper, 0.0)
    segment_pairs = broadphase.link_pairs(x, cut_segment, 0.0)
    vpairs = broadphase.vertex_pairs(x, 2 * h_vertex + skin, 0.0)
    fa, fb, fc = friction.friction_pairs(x, paper_pairs, h_link, l0)
    touching = int(np.count_nonzero(
        np.linalg.norm(0.5 * (x[paper_pairs[:, 0], paper_pairs[:, 1]]
                              + x[paper_pairs[:, 0], paper_pairs[:, 1] + 1]
                              - x[paper_pairs[:, 2], paper_pairs[:, 3]]
                              - x[paper_pairs[:, 2], paper_pairs[:, 3] + 1]), axis=1)
        < 2 * h_link))

    kernels = {
        "stretching_forces": lambda: elastic.stretching_forces(x, l0, worm.stretching_stiffness,
                                                               forces),
        "bending_forces": lambda: elastic.bending_forces(x, l0, worm.bending_stiffness, forces),
        "turning_angle_bending_forces": lambda: elastic.turning_angle_bending_forces(
            x, worm.bending_stiffness, forces),
        "advance_reference_frame": lambda: twist.advance_reference_frame(x, tangent, director,
                                                                         ref_twist),
        "twist_forces": lambda: twist.twist_forces(x, theta, ref_twist, l0,
                                                   worm.twisting_stiffness, forces, torques),
        "twist_viscous_torques": lambda: twist.twist_viscous_torques(x, omega, l0, 1.0, torques),
        "link_pairs (paper cutoff)": lambda: broadphase.link_pairs(x, cut_paper, 0.0),
        "link_pairs (segment cutoff)": lambda: broadphase.link_pairs(x, cut_segment, 0.0),
        "vertex_pairs": lambda: broadphase.vertex_pairs(x, 2 * h_vertex + skin, 0.0),
        "paper_link_contact": lambda: contact.paper_link_contact(x, paper_pairs, K, h_link, p0,
                                                                 forces),
        "segment_link_contact": lambda: contact.segment_link_contact(x, segment_pairs, K,
                                                                     h_link, p0, forces),
        "vertex_contact": lambda: contact.vertex_contact(x, vpairs, K, h_vertex, p0, forces),
        "friction_pairs": lambda: friction.friction_pairs(x, paper_pairs, h_link, l0),
        "add_friction_forces": lambda: friction.add_friction_forces(v, fa, fb, fc, 1.0, forces),
        "twist_friction_torques": lambda: friction.twist_friction_torques(x, v, paper_pairs,
                                                                          h_link, 1.0, torques),
    }
    batch = max(1, int(20000 / n_vertices))
    times = {name: best_time(fn, repeats, batch, clock) for name, fn in kernels.items()}
    return {
        "n_worms": x.shape[0],
        "n_vertices": n_vertices,
        "pairs": {"paper": len(paper_pairs), "segment": len(segment_pairs),
                  "vertex": len(vpairs), "links_touching": touching,
                  "friction": len(fa)},
        "us_per_vertex": {k: 1e6 * t / n_vertices for k, t in times.items()},
        "us_per_call": {k: 1e6 * t for k, t in times.items()},
    }


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worms", type=int, nargs="+", default=[8, 100])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=str, default=None)
    ap.add_argument("--wall", action="store_true", help="time with the wall clock")
    ap.add_argument("--positions", type=str, default=None,
                    help="an .npy file of (N, n, 3) positions in mm to measure as well")
    args = ap.parse_args(argv)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    worm = WormParams()
    results = {"machine": f"{platform.machine()} {os.cpu_count()} cores, {platform.processor()}",
               "date": datetime.now(timezone.utc).isoformat(timespec="minutes"),
               "seed": args.seed, "clock": "wall" if args.wall else "process CPU",
               "runs": []}
    for layout in ("straight", "pile"):
        for n_worms in args.worms:
            rng = np.random.default_rng(args.seed)
            x = straight_layout(n_worms, worm) if layout == "straight" else \
                pile_layout(n_worms, worm, rng)
            run = measure(x, worm, args.repeats,
                          time.perf_counter if args.wall else time.process_time)
            run["layout"] = layout
            results["runs"].append(run)
    if args.positions:
        x = np.ascontiguousarray(np.load(args.positions), dtype=np.float64)
        if x.ndim != 3 or x.shape[2] != 3 or x.shape[1] != worm.n_vertices:
            raise ValueError(f"positions must have shape (N, {worm.n_vertices}, 3), "
                             f"got {x.shape}")
        run = measure(x, worm, args.repeats,
                      time.perf_counter if args.wall else time.process_time)
        run["layout"] = "file"
        results["runs"].append(run)
    results["skin_radii"] = SKIN_RADII
    names = list(results["runs"][0]["us_per_vertex"])
    header = "kernel (us per vertex per call)".ljust(32) + "".join(
        f"{r['layout'][:8]:>9}{r['n_worms']:>4}" for r in results["runs"])
    print(results["machine"], results["date"], f"seed {args.seed}", f"clock: {results['clock']}",
          f"skin {SKIN_RADII:g} h")
    print(header)
    for name in names:
        print(name.ljust(32) + "".join(f"{r['us_per_vertex'][name]:13.4f}"
                                       for r in results["runs"]))
    for key in results["runs"][0]["pairs"]:
        print(f"pairs: {key}".ljust(32) + "".join(f"{r['pairs'][key]:13d}"
                                                  for r in results["runs"]))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=1)
    return results


if __name__ == "__main__":
    main()
