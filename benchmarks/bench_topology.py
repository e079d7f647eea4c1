"""Speed of the topology toolkit (issue 2 targets) and, when installed, of peer libraries.

    python -m benchmarks.bench_topology            # the table
    python -m benchmarks.bench_topology --quick    # fewer repetitions

Scenes: two 41-edge worm curves side by side (target: Lk <= 10 us); the 100-worm initial
condition and a dense 30-worm tangle (target: tangle_stats <= 5 ms each); the authors' 21-worm
tangle when ../shared is present. Times are the best of several rounds of many calls on one
pinned core, after a warm-up (numba compilation excluded); the load average is printed because
the reference machine is shared.
"""
from __future__ import annotations

import argparse
import os
import platform
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from wormenv.params import WormParams
from wormenv.topology import linking_number, tangle_stats, writhe
from wormenv.topology.curves import pack_curves
from wormenv.topology.linking import _link_pairs

REFERENCE = Path(__file__).resolve().parents[1].parent / "shared" / "reference" / "tangle_code"


def worm_pair(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Two 41-edge worms (edge 0.976 mm) bending in 3D about 1.3 mm apart."""
    rng = np.random.default_rng(seed)
    s = np.linspace(0.0, WormParams().length, WormParams().n_vertices)
    a = np.stack([s, 3.0 * np.sin(s / 7.0), 1.0 + 0.8 * np.sin(s / 5.0)], axis=1)
    b = a + np.array([0.3, 1.3, 0.2]) + 0.2 * rng.normal(size=a.shape)
    return a, b


def straight_start(n_worms: int = 100, columns: int = 4, spacing: float = 10.0 / 3.0):
    """The 100-worm initial condition's layout: straight worms in columns, heads alternating."""
    p = WormParams()
    s = np.linspace(0.0, p.length, p.n_vertices)
    per_column = n_worms // columns
    worms = []
    for k in range(n_worms):
        col, row = divmod(k, per_column)
        x0 = (col - columns / 2) * (p.length + 5.0)
        line = np.stack([x0 + (s if row % 2 == 0 else s[::-1]),
                         np.full_like(s, row * spacing), np.full_like(s, 0.6 + 0.6 * (k % 2))], 1)
        worms.append(line)
    return np.stack(worms)


def dense_tangle(n_worms: int = 30, ball_radius: float = 9.0, seed: int = 0) -> np.ndarray:
    """Persistent random walks of worm length and edge, kept inside a ball: a dense tangle."""
    p = WormParams()
    rng = np.random.default_rng(seed)
    worms = np.empty((n_worms, p.n_vertices, 3))
    for k in range(n_worms):
        x = rng.uniform(-0.5, 0.5, 3) * ball_radius
        t = rng.normal(size=3)
        t /= np.linalg.norm(t)
        worms[k, 0] = x
        for v in range(1, p.n_vertices):
            t = t + 0.5 * rng.normal(size=3)
            if np.linalg.norm(x + p.edge_length * t) > ball_radius:
                t -= 1.5 * x / np.linalg.norm(x)          # turn back inwards
            t /= np.linalg.norm(t)
            x = x + p.edge_length * t
            worms[k, v] = x
    return worms


def best_time(fn, *args, calls: int, rounds: int = 7) -> tuple[float, float]:
    """Best over ``rounds`` of the mean wall and CPU (process) time of ``calls`` calls, in s.

    On a shared machine the CPU time is the better estimate of what the code costs: it leaves
    out the time the process waited for a core.
    """
    fn(*args)
    wall = cpu = np.inf
    for _ in range(rounds):
        t0, c0 = time.perf_counter(), time.process_time()
        for _ in range(calls):
            fn(*args)
        wall = min(wall, (time.perf_counter() - t0) / calls)
        cpu = min(cpu, (time.process_time() - c0) / calls)
    return wall, cpu


def peer_rows(a, b, calls):
    """topoly / pyknotid linking numbers of the same pair, when importable."""
    rows = []
    try:
        import topoly
        value = topoly.gln(a.tolist(), b.tolist(), precision_output=12)
        t = best_time(topoly.gln, a.tolist(), b.tolist(), calls=max(calls // 200, 5), rounds=3)
        rows.append(("topoly.gln (open curves)", t, f"Lk = {value:.12f}"))
    except Exception as exc:                                # not installed, or API changed
        rows.append(("topoly.gln", None, f"unavailable: {type(exc).__name__}"))
    try:
        from pyknotid.spacecurves.chelpers import find_crossings  # noqa: F401
        import pyknotid.spacecurves as sp
        link = sp.Link([a, b])
        value = link.linking_number()
        t = best_time(lambda: sp.Link([a, b]).linking_number(), calls=max(calls // 200, 3),
                      rounds=3)
        rows.append(("pyknotid Link.linking_number", t, f"Lk = {value} (closed-curve crossings)"))
    except Exception as exc:
        rows.append(("pyknotid", None, f"unavailable: {type(exc).__name__}"))
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions")
    args = parser.parse_args(argv)
    scale = 0.1 if args.quick else 1.0
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})

    a, b = worm_pair()
    rows = []
    n = int(20000 * scale) or 100
    flat, offsets = pack_curves("curves", [a, b])
    out = np.empty(1)
    pair, self_pair = np.array([[0, 1]]), np.array([[0, 0]])
    t_kernel = best_time(_link_pairs, flat, offsets, pair, out, calls=n)
    rows.append(("Lk, two 41-edge worms (kernel)", t_kernel,
                 f"Lk = {out[0]:.12f}; target <= 10 us"))
    rows.append(("Lk, two 41-edge worms (linking_number)",
                 best_time(linking_number, a, b, calls=n),
                 "with the input checks"))
    rows.append(("writhe, one 41-edge worm (kernel)",
                 best_time(_link_pairs, flat, offsets, self_pair, out, calls=n),
                 f"Wr = {writhe(a):.6f}"))

    scenes = {"100 straight worms (synthetic)": straight_start(),
              "dense 30 worms (synthetic, ball 9 mm)": dense_tangle()}
    if REFERENCE.is_dir():
        from wormenv.io import read_centrelines
        ic = REFERENCE / "initial_conditions"
        scenes["100_worms.mat"] = read_centrelines(ic / "100_worms.mat").positions[0]
        scenes["21_worms_tangled_IC.mat"] = read_centrelines(
            ic / "21_worms_tangled_IC.mat").positions[0]
    m = int(400 * scale) or 20
    for name, worms in scenes.items():
        s = tangle_stats(worms)
        t = best_time(tangle_stats, worms, calls=m)
        rows.append((f"tangle_stats: {name}", t,
                     f"T_c = {s.total_contact_link:.3f}, {len(s.touching)} touching pairs; "
                     f"target <= 5 ms"))
        if name.startswith("dense"):
            t_full = best_time(lambda w: tangle_stats(w).absolute_link_per_worm, worms,
                               calls=max(m // 10, 5))
            rows.append(("  + T_L (every pair's Lk, lazy)", t_full,
                         f"T_L = {s.absolute_link_per_worm:.3f}"))
    rows += peer_rows(a, b, n)

    print(f"# wormenv.topology benchmark  {datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC  "
          f"{platform.processor() or platform.machine()}  {os.cpu_count()} CPUs  "
          f"load {os.getloadavg()[0]:.2f}")
    print(f"{'what':52s} {'wall':>10s} {'cpu':>10s}  notes")

    def shown(t):
        return f"{t * 1e6:7.2f} us" if t < 1e-3 else f"{t * 1e3:7.3f} ms"

    for name, t, note in rows:
        times = f"{'-':>10s} {'-':>10s}" if t is None else f"{shown(t[0]):>10s} {shown(t[1]):>10s}"
        print(f"{name:52s} {times}  {note}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
