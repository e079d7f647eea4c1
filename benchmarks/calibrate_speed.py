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
"""
from __future__ import annotations

import argparse
import platform
import time
from datetime import datetime, timezone

import numpy as np

from wormenv.sim import Simulator
from wormenv.topology import tangle_spacing


def measure(force: float, seed: int, *, ic: str = "30_worms", gamma: float = 1.0,
            fidelity: str = "paper", alpha_t: float = 100.0, frame_ms: float = 10.0,
            preset: str = "paper-slow") -> dict:
    """v, l and R of one run with head force ``force`` (uN)."""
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
    args = ap.parse_args(argv)
    if args.alpha_t < 100.0:
        raise ValueError(f"alpha_t must be >= 100 (l averages over alpha t in [50, 100]), "
                         f"got {args.alpha_t:g}")
    print(f"# calibrate_speed  {datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC  "
          f"{platform.machine()}  fidelity {args.fidelity}  ic {args.ic}  gamma {args.gamma:g}  "
          f"alpha t = {args.alpha_t:g}  seeds {args.seeds}")
    print(f"{'q uN':>6s} {'seed':>4s} {'v mm/s':>7s} {'l mm':>6s} {'R':>5s} {'wall s':>7s}")
    means = []
    for force in args.forces:
        rows = []
        for seed in args.seeds:
            r = measure(force, seed, ic=args.ic, gamma=args.gamma, fidelity=args.fidelity,
                        alpha_t=args.alpha_t, frame_ms=args.frame_ms)
            rows.append(r)
            print(f"{force:6.1f} {seed:4d} {r['v']:7.1f} {r['l']:6.2f} {r['R']:5.2f} "
                  f"{r['wall']:7.1f}", flush=True)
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
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
