"""The reference run over several seeds: paper-slow, 8_worms, gamma = 2, 40 000 steps of 0.373 ms.

For each fidelity and seed: mean head speed from frame-to-frame displacements over 75 ms frames
(as the reference README measures it), mean edge strain, the largest distance from the dish axis,
the mean height at the end, and T_c / T_f at r = 1.25 h at alpha t = 31, 63, 94, 126; then the
mean and spread over seeds, next to the same numbers for the authors' stored run.

    python -m benchmarks.validate_reference --seeds 0 1 2 3 4 --fidelity paper fast
    python -m benchmarks.validate_reference --seeds 0 1 2 3 --fidelity paper \
        --fidelity-changes '{"twist": true}' --walls projection

``--fidelity-changes`` (a JSON object) changes fields of every fidelity named (`Fidelity.replace`),
``--walls`` picks the dish's walls; each run also reports how many of its steps needed the retry
in substeps (`Simulator.substepped`). ``--preset paper-fast`` runs the fast preset instead
(gamma 0.2, dt 37 us, vertex contact, frames every 200 steps = 7.5 ms; the T_c columns are then
at a quarter, half, three quarters and the end of the run).
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from wormenv._validate import parse_json_object
from wormenv.errors import SimulationUnstable
from wormenv.params import preset
from wormenv.sim import Scene, Simulator
from wormenv.sim.fidelity import as_fidelity
from wormenv.sim.initial import reference_dir

STEPS, FRAME_STEPS = 40_000, 200


def measure(positions, frame_dt, dish_radius, rest_length):
    from wormenv.topology import tangle_stats

    speed = np.linalg.norm(np.diff(positions[:, :, -1], axis=0), axis=-1).mean() / frame_dt
    strain = np.linalg.norm(np.diff(positions, axis=2), axis=-1).mean() / rest_length - 1.0
    r = np.hypot(positions[..., 0], positions[..., 1])
    frames = [len(positions) // 4, len(positions) // 2, 3 * len(positions) // 4, len(positions) - 1]
    stats = [tangle_stats(positions[i], 0.625) for i in frames]
    return {"speed": speed, "strain": strain, "r_max": r.max() - dish_radius,
            "z_end": positions[-1, ..., 2].mean(),
            "T_c": np.array([s.total_contact_link for s in stats]),
            "T_f": np.array([s.tangled_fraction for s in stats])}


def row(name, m, extra=""):
    tc = " ".join(f"{v:4.2f}" for v in m["T_c"])
    tf = " ".join(f"{v:4.2f}" for v in m["T_f"])
    return (f"{name:18s} {m['speed']:6.1f} {100 * m['strain']:6.2f} {m['r_max']:+6.3f} "
            f"{m['z_end']:6.2f}  T_c [{tc}]  T_f [{tf}] {extra}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--fidelity", nargs="+", default=["paper", "fast"])
    ap.add_argument("--steps", type=int, default=STEPS)
    ap.add_argument("--fidelity-changes", default="{}",
                    help="JSON object of Fidelity fields changed in every fidelity run")
    ap.add_argument("--preset", default="paper-slow", choices=["paper-slow", "paper-fast"],
                    help="parameter preset; paper-fast runs at its own gamma (0.2) and dt, "
                         "frames every 200 of its steps")
    ap.add_argument("--walls", choices=["soft", "projection", "fidelity"], default="fidelity",
                    help="the dish's walls (default: the fidelity's choice)")
    args = ap.parse_args(argv)
    changes = parse_json_object("--fidelity-changes", args.fidelity_changes)
    scene = Scene("dish") if args.walls == "fidelity" else Scene("dish", walls=args.walls)
    if changes or args.walls != "fidelity":
        print(f"fidelity changes {changes}, walls {args.walls}")
    params = preset(args.preset)
    gamma = 2.0 if args.preset == "paper-slow" else params.drive.gamma
    header = (f"{'run':18s} {'v mm/s':>6s} {'strain%':>6s} {'r-R mm':>6s} {'z_end':>6s}  "
              f"T_c at alpha t = 31 63 94 126, T_f likewise")
    print(header)
    stored = reference_dir().parent / "results" / "worm_sim_output.mat"
    if stored.is_file():
        from wormenv.io import read_centrelines
        pos = read_centrelines(stored).positions
        base = preset("paper-slow")
        print(row("stored (authors)", measure(pos, STEPS * base.dt / (len(pos) - 1), 35.0,
                                                base.worm.edge_length)))
    for fid in args.fidelity:
        results = []
        substepped = 0
        fidelity = as_fidelity(fid).replace(**changes)
        for seed in args.seeds:
            sim = Simulator.from_preset(args.preset, ic="8_worms", gamma=gamma, seed=seed,
                                        fidelity=fidelity, scene=scene)
            t0 = time.perf_counter()
            try:
                # 75 ms frames (paper-slow) whatever the fidelity's dt
                traj = sim.run(args.steps * params.dt, record_every=FRAME_STEPS * params.dt)
            except SimulationUnstable as exc:
                print(f"{fid} seed {seed}: unstable: {exc} ({sim.substepped} substepped steps)")
                continue
            substepped += sim.substepped
            wall = time.perf_counter() - t0
            m = measure(traj.positions, traj.times[1] - traj.times[0], sim.scene.dish_radius,
                        sim.rest_length)
            results.append(m)
            print(row(f"{fid} seed {seed}", m, f"{wall:5.1f} s, {sim.substepped} substepped"),
                  flush=True)
        if results:
            tc_end = np.array([m["T_c"][-1] for m in results])
            speeds = np.array([m["speed"] for m in results])
            strains = np.array([m["strain"] for m in results])
            print(f"{fid}: speed {speeds.mean():.1f} +- {speeds.std(ddof=1) if len(speeds) > 1 else 0:.1f}"
                  f" mm/s, strain {100 * strains.mean():.2f} %, T_c(alpha t = 126) mean "
                  f"{tc_end.mean():.2f}, sd {tc_end.std(ddof=1) if len(tc_end) > 1 else 0:.2f}, "
                  f"range [{tc_end.min():.2f}, {tc_end.max():.2f}], above 2 in "
                  f"{int((tc_end > 2).sum())} of {len(tc_end)}; {substepped} of "
                  f"{len(results) * args.steps} steps substepped", flush=True)


if __name__ == "__main__":
    main()
