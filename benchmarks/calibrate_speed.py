"""The head force q that gives the Fig. S10 squares' head speed: a v(q) curve (issue 11).

The 30- and 100-worm runs of Fig. S10 (squares, stars) have v = 160 mm/s at alpha = 8.4 /s and
R ~ 3.4-3.5 (supplement sec. 2.5); the authors' files do not give their q. This runs the 30-worm
dish at several q, measures

- v, the mean head speed over the run, from frames ``--frame-ms`` apart (10 ms: the head turns
  by alpha dt = 0.08 rad between frames, so the chord is within 0.1 % of the arc);
- l, the tangle spacing l_0 of eq. 17 (`topology.tangle_spacing`) averaged over
  alpha t in [50, 100], as the supplement takes it;
- R = v / (alpha l), the loop number of the mean field;

and interpolates q(v) linearly between the two bracketing points to hit ``--target`` mm/s.

    python -m benchmarks.calibrate_speed                        # q = 28, 36, 44, 52 uN, 2 seeds
    python -m benchmarks.calibrate_speed --forces 40 42 --seeds 0 1 2 --fidelity paper
    python -m benchmarks.calibrate_speed --forces 44 52 --dish-radii 46 50 --seeds 0

``--dish-radii`` (mm, >= 42.5) runs the (q, dish radius) plane instead of one layout: 30
straight worms in one column 1.5 simulation units (2.5 mm) apart, as in ``30_worms_tight``, in a
dish of each radius (the files' heights and jitter drawn from the seed), so that both v and the
spacing l can be brought to a square of Fig. S10 (160 mm/s and l = 160 / (8.4 x 3.4) = 5.6 mm).
"""
from __future__ import annotations

import argparse
import platform
import time
from datetime import datetime, timezone

import numpy as np

from wormenv.errors import SimulationUnstable
from wormenv.params import SIM_LENGTH_MM
from wormenv.sim import Simulator
from wormenv.sim.initial import REFERENCE_JITTER, straight_worms
from wormenv.topology import tangle_spacing


def worms_in_dish(dish_radius: float, n_worms: int = 30, columns: int = 1):
    """An initial condition ``ic(worm_params, rng)``: ``n_worms`` straight worms in ``columns``
    columns, 2.5 mm apart in each (``30_worms_tight``'s spacing), centred in a dish of
    ``dish_radius`` mm; 30 worms of 40 mm in one column need a radius of at least 42.5 mm
    (straight_worms raises below that)."""
    spacing = 1.5 * SIM_LENGTH_MM

    def ic(worm_params, rng):
        return straight_worms(n_worms, spacing, dish_radius, worm_params, columns,
                              centre=(0.0, 0.5 * spacing), rng=rng,
                              jitter=0.0 if rng is None else REFERENCE_JITTER,
                              name=f"{n_worms}_worms_dish_{dish_radius:g}mm")
    return ic


def measure(force: float, seed: int, *, ic: str = "30_worms", gamma: float = 1.0,
            fidelity: str = "paper", alpha_t: float = 100.0, frame_ms: float = 10.0,
            preset: str = "paper-slow") -> dict:
    """v, l and R of one run with head force ``force`` (uN); ``fidelity`` a name or a
    `Fidelity`."""
    sim = Simulator.from_preset(preset, ic=ic, gamma=gamma, seed=seed, fidelity=fidelity,
                                drive__force=force)
    alpha = sim.params.drive.alpha
    t0 = time.perf_counter()
    traj = sim.run(alpha_t / alpha, record_every=frame_ms * 1e-3)
    wall = time.perf_counter() - t0
    window = np.nonzero((traj.times * alpha >= 50.0) & (traj.times * alpha <= 100.0))[0]
    spacing = float(np.mean([tangle_spacing(traj.frame(i)) for i in window[::10]]))
    speed = traj.mean_head_speed()
    return {"force": force, "seed": seed, "v": speed, "l": spacing,
            "R": speed / (alpha * spacing), "alpha": alpha, "wall": wall}


def force_for_speed(forces, speeds, target: float) -> float | None:
    """q at which the piecewise-linear v(q) through the measured points reaches ``target``
    (None when no interval brackets it)."""
    order = np.argsort(forces)
    q = np.asarray(forces, float)[order]
    v = np.asarray(speeds, float)[order]
    for i in range(len(q) - 1):
        if (v[i] - target) * (v[i + 1] - target) <= 0 and v[i] != v[i + 1]:
            return float(q[i] + (target - v[i]) * (q[i + 1] - q[i]) / (v[i + 1] - v[i]))
    return None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--forces", type=float, nargs="+", default=[28.0, 36.0, 44.0, 52.0],
                    help="head forces q to run, uN (paper-slow has 27.9)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--fidelity", default="paper")
    ap.add_argument("--ic", default="30_worms")
    ap.add_argument("--gamma", type=float, default=1.0)
    ap.add_argument("--alpha-t", type=float, default=100.0)
    ap.add_argument("--frame-ms", type=float, default=10.0)
    ap.add_argument("--target", type=float, default=160.0, help="head speed to reach, mm/s")
    ap.add_argument("--dish-radii", type=float, nargs="+", default=None, dest="dish_radii",
                    help="mm: run 30 worms 2.5 mm apart in a dish of each radius instead of --ic")
    args = ap.parse_args(argv)
    if args.alpha_t < 100.0:
        raise ValueError(f"alpha_t must be >= 100 (l averages over alpha t in [50, 100]), "
                         f"got {args.alpha_t:g}")
    layouts = ([(args.ic, args.ic)] if args.dish_radii is None else
               [(worms_in_dish(d), f"30 worms, dish {d:g} mm") for d in args.dish_radii])
    for ic, label in layouts:
        print(f"# calibrate_speed  {datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC  "
              f"{platform.machine()}  fidelity {args.fidelity}  ic {label}  "
              f"gamma {args.gamma:g}  alpha t = {args.alpha_t:g}  seeds {args.seeds}")
        speed_curve(args, ic)
    return 0


def speed_curve(args, ic) -> None:
    """v, l and R at each of ``args.forces`` for one layout, and the q that gives the target."""
    print(f"{'q uN':>6s} {'seed':>4s} {'v mm/s':>7s} {'l mm':>6s} {'R':>5s} {'wall s':>7s}")
    means = []
    for force in args.forces:
        rows = []
        for seed in args.seeds:
            try:
                r = measure(force, seed, ic=ic, gamma=args.gamma, fidelity=args.fidelity,
                            alpha_t=args.alpha_t, frame_ms=args.frame_ms)
            except SimulationUnstable as err:     # a defined outcome: say so, go on
                print(f"{force:6.1f} {seed:4d} unstable: {err}", flush=True)
                continue
            rows.append(r)
            print(f"{force:6.1f} {seed:4d} {r['v']:7.1f} {r['l']:6.2f} {r['R']:5.2f} "
                  f"{r['wall']:7.1f}", flush=True)
        if not rows:
            continue
        v = np.array([r["v"] for r in rows])
        lengths = np.array([r["l"] for r in rows])
        err = v.std(ddof=1) / np.sqrt(len(v)) if len(v) > 1 else float("nan")
        means.append((force, v.mean(), lengths.mean(), np.mean([r["R"] for r in rows])))
        print(f"{force:6.1f} mean {v.mean():7.1f} +- {err:.1f} (s.e.)  l {lengths.mean():.2f}  "
              f"R {means[-1][3]:.2f}", flush=True)
    q = force_for_speed([m[0] for m in means], [m[1] for m in means], args.target)
    if q is None:
        print(f"v = {args.target:g} mm/s is not bracketed by the forces run")
    else:
        print(f"q for v = {args.target:g} mm/s: {q:.1f} uN (linear between the bracketing points)")


if __name__ == "__main__":
    raise SystemExit(main())
