"""Fig. S10's 100-worm stars in a dish dense enough for their spacing l ~ 5.4 mm (issue 11).

The authors' 100-worm file (a 106.67 mm dish) gives l = 6.0-6.4 mm, and there the transition
sits near gamma ~ 1 (docs/reproduce/fig_s10_s11.md). This puts N straight worms in ``columns``
columns 2.5 mm apart (``calibrate_speed.worms_in_dish``) in a smaller dish, at head force q, and

- ``--calibrate``: measures v, l = <l_0> over alpha t in [50, 100] and R = v / (alpha l)
  (`calibrate_speed.measure`, gamma = 1);
- otherwise: runs each (gamma, seed) to alpha t = 300 and records T_c^e (eq. 18), T_f at
  alpha t = 200 (eq. 20) and the head speed (`verdict_sim.t_c_equilibrium`).

Each run is one JSON in ``--out`` (a run already there is skipped, so a rerun adds seeds);
``--report`` prints the Markdown table of every run in the folder. ``--walls`` picks the wall
model (`Fidelity.walls`): ``projection`` is the authors' (the ``paper`` preset's), whose
wall-floor corner loses runs here; ``projection-inelastic`` takes the velocity out of the dish
away at the vertices the walls hold.

    python -m benchmarks.dense_dish --calibrate --seeds 0
    python -m benchmarks.dense_dish --gammas 0.2 0.35 0.5 1 2 --seeds 0 1 2
    python -m benchmarks.dense_dish --report
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import time
from collections import defaultdict
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from wormenv.errors import SimulationUnstable

ROOT = Path(__file__).resolve().parent
DEFAULT_OUT = ROOT / "results" / "dense_dish"
PRESET = "paper-s10"


def run_name(kind: str, a, gamma=None, seed=0) -> str:
    g = "" if gamma is None else f"_g{gamma:g}"
    return (f"{kind}_n{a.worms}_c{a.columns}_d{a.dish_radius:g}_q{a.force:g}_{a.walls}{g}"
            f"_s{seed}.json")


def one_run(a, gamma, seed) -> dict:
    """One calibration (gamma None) or verdict run; a blow-up is a result, with its message."""
    from benchmarks.calibrate_speed import measure, worms_in_dish
    from benchmarks.verdict_sim import t_c_equilibrium
    from wormenv.sim.fidelity import FIDELITY_PRESETS

    fidelity = FIDELITY_PRESETS["paper"].replace(walls=a.walls)
    ic = worms_in_dish(a.dish_radius, a.worms, a.columns)
    rec = {"kind": "calibrate" if gamma is None else "verdict", "n_worms": a.worms,
           "columns": a.columns, "dish_radius_mm": a.dish_radius, "q_uN": a.force,
           "walls": a.walls, "gamma": 1.0 if gamma is None else gamma, "seed": seed,
           "preset": PRESET, "fidelity": "paper",
           "started": datetime.now(timezone.utc).isoformat(timespec="seconds"),
           "host": platform.node(), "machine": platform.machine(), "cpus": os.cpu_count()}
    t0 = time.process_time()
    try:
        if gamma is None:
            r = measure(a.force, seed, ic=ic, preset=PRESET, gamma=1.0, fidelity=fidelity)
            rec.update(head_speed=r["v"], spacing=r["l"], loop_number=r["R"], wall_s=r["wall"])
        else:
            tce, tf, v, wall = t_c_equilibrium(fidelity, gamma, seed, ic=ic, preset=PRESET,
                                               drive__force=a.force)
            rec.update(alpha_t=300, tce=tce, tf200=tf, head_speed=v, wall_s=wall)
    except SimulationUnstable as err:
        rec["unstable"] = str(err)[:300]
    rec["cpu_s"] = time.process_time() - t0
    return rec


def report(out: Path) -> str:
    """Markdown: the calibration runs, then T_c^e per seed for each (layout, walls, gamma)."""
    recs = [json.loads(f.read_text()) for f in sorted(out.glob("*.json"))]
    lines = ["| worms | dish mm | q uN | walls | seed | v mm/s | l mm | R |",
             "|---|---|---|---|---|---|---|---|"]
    for r in (r for r in recs if r["kind"] == "calibrate"):
        vals = ("unstable", "", "") if "unstable" in r else (
            f"{r['head_speed']:.1f}", f"{r['spacing']:.2f}", f"{r['loop_number']:.2f}")
        lines.append(f"| {r['n_worms']} | {r['dish_radius_mm']:g} | {r['q_uN']:g} | "
                     f"{r['walls']} | {r['seed']} | " + " | ".join(vals) + " |")
    groups = defaultdict(list)
    for r in (r for r in recs if r["kind"] == "verdict"):
        groups[(r["n_worms"], r["dish_radius_mm"], r["q_uN"], r["walls"], r["gamma"])].append(r)
    lines += ["", "| worms | dish mm | q uN | walls | gamma | seeds | T_c^e per seed (U: unstable) "
              "| tangled (T_c^e > 2) | T_f(200) per seed | v mm/s (frames 2 / alpha apart: reads low) |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for key in sorted(groups):
        runs = sorted(groups[key], key=lambda r: r["seed"])
        done = [r for r in runs if "unstable" not in r]
        tce = ", ".join("U" if "unstable" in r else f"{r['tce']:.2f}" for r in runs)
        tf = ", ".join("U" if "unstable" in r else f"{r['tf200']:.2f}" for r in runs)
        tangled = f"{sum(r['tce'] > 2.0 for r in done)}/{len(done)}"
        speeds = [r["head_speed"] for r in done if r.get("head_speed") is not None]
        v = f"{np.mean(speeds):.1f}" if speeds else "-"
        n, d, q, walls, gamma = key
        lines.append(f"| {n} | {d:g} | {q:g} | {walls} | {gamma:g} | "
                     f"{','.join(str(r['seed']) for r in runs)} | {tce} | {tangled} | {tf} | {v} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    from wormenv.sim.boundaries import WALL_MODELS

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worms", type=int, default=100)
    ap.add_argument("--columns", type=int, default=3)
    ap.add_argument("--dish-radius", type=float, default=88.0, help="mm (the authors': 106.67)")
    ap.add_argument("--force", type=float, default=48.0, help="head force q, uN")
    ap.add_argument("--walls", choices=WALL_MODELS, default="projection-inelastic")
    ap.add_argument("--gammas", type=float, nargs="+", default=[0.2, 0.35, 0.5, 1.0, 2.0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--calibrate", action="store_true", help="v, l, R at gamma = 1 instead")
    ap.add_argument("--report", action="store_true", help="no runs: the table of --out")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    a = ap.parse_args(argv)
    if a.worms < 1 or a.columns < 1:
        raise ValueError(f"--worms and --columns must be >= 1, got {a.worms}, {a.columns}")
    if a.dish_radius <= 0 or a.force <= 0:
        raise ValueError(f"--dish-radius and --force must be > 0, got {a.dish_radius}, "
                         f"{a.force}")
    if not a.report:
        a.out.mkdir(parents=True, exist_ok=True)
        tasks = ([(None, s) for s in a.seeds] if a.calibrate else
                 [(g, s) for s in a.seeds for g in a.gammas])
        for gamma, seed in tasks:
            path = a.out / run_name("calibrate" if gamma is None else "verdict", a, gamma, seed)
            if path.is_file():
                continue
            rec = one_run(a, gamma, seed)
            path.write_text(json.dumps(rec, indent=1))
            print(json.dumps(rec), flush=True)
    print(report(a.out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
