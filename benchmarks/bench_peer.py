"""Simulator speed against MuJoCo 4 on the paper's worm scene, measured side by side in one run.

The peer is ``../shared/peers/peer_worms.py`` (its README: MuJoCo 4.0.1, Euler, edge springs
EA/l0, flex-flex contact with Coulomb friction, at the largest accurate dt: 0.8 ms for 8 worms,
0.7 ms for 30). It needs its own virtual env::

    python3 -m venv peers-venv && peers-venv/bin/pip install mujoco==4.0.1 scipy
    python -m benchmarks.bench_peer --peer-python peers-venv/bin/python

Both sides simulate ``--T`` seconds of the 8- and 30-worm scenes; the figure is the real-time
factor (simulated seconds per wall second of the stepping loop, one thread: OMP_NUM_THREADS=1 and
NUMBA_NUM_THREADS=1), best of ``--repeats`` runs taken alternately (ours, peer, ours, ...), and
the ratio of ours to the peer's. The peer's model is cheaper per step (no noise, no eta damping,
no viscous friction; see its README), so the ratio understates what the same model would cost.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

PEER_DT = {8: 8e-4, 30: 7e-4}
SHARED = Path(__file__).resolve().parents[1].parent / "shared"


def our_rtf(n_worms: int, fidelity, T: float) -> float:
    """Real-time factor of one run (the simulator is built and compiled before the clock);
    ``fidelity`` a preset name or a `Fidelity`."""
    from wormenv.sim import Simulator

    sim = Simulator.from_preset("paper-slow", ic=f"{n_worms}_worms", fidelity=fidelity, seed=0)
    sim.step(10)                                   # compiled and warm
    n = max(1, int(round(T / sim.dt)))
    start = time.perf_counter()
    sim.step(n)
    return n * sim.dt / (time.perf_counter() - start)


def peer_rtf(python: str, n_worms: int, T: float) -> float:
    script = SHARED / "peers" / "peer_worms.py"
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "peer.jsonl"
        env = dict(os.environ, OMP_NUM_THREADS="1")
        subprocess.run([python, str(script), "--sim", "mujoco", "--integrator", "Euler",
                        "--scene", f"worms{n_worms}", "--T", str(T), "--dt",
                        str(PEER_DT[n_worms]), "--repeats", "1", "--json", str(out)],
                       check=True, env=env, stdout=subprocess.DEVNULL)
        record = json.loads(out.read_text().strip().splitlines()[-1])
    return float(record["realtime_factor"])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--peer-python", default=os.environ.get("WORMENV_PEER_PYTHON",
                                                            "peers-venv/bin/python"))
    ap.add_argument("--T", type=float, default=0.5, help="simulated seconds per run")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--worms", type=int, nargs="+", default=[8, 30])
    ap.add_argument("--fidelities", nargs="+", default=["paper", "fast"])
    ap.add_argument("--variants", default="{}",
                    help='JSON object of extra rows, label -> {"base": preset, field: value}, '
                         'e.g. \'{"paper implicit x4": {"base": "paper", "dt_factor": 4.0, '
                         '"stiff_terms": "linear-implicit", "walls": "soft"}}\'')
    args = ap.parse_args(argv)
    from wormenv._validate import parse_json_object
    from wormenv.sim.fidelity import as_fidelity

    runs = {f: f for f in args.fidelities}
    for label, spec in parse_json_object("--variants", args.variants).items():
        spec = dict(spec)
        runs[label] = as_fidelity(spec.pop("base", "paper")).replace(**spec)
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    have_peer = Path(args.peer_python).exists() and (SHARED / "peers").is_dir()
    if not have_peer:
        print(f"peer not found ({args.peer_python}); set it up as the module docstring says")
    print(f"load average at start: {os.getloadavg()[0]:.1f}")
    print("| worms | ours | our RTF (best) | MuJoCo RTF (best) | ours / MuJoCo |")
    print("| ---: | --- | ---: | ---: | ---: |")
    for n in args.worms:
        ours = {f: 0.0 for f in runs}
        peer = 0.0
        for _ in range(args.repeats):
            for f, fid in runs.items():
                ours[f] = max(ours[f], our_rtf(n, fid, args.T))
            if have_peer:
                peer = max(peer, peer_rtf(args.peer_python, n, args.T))
        for f in runs:
            ratio = f"{ours[f] / peer:.2f}" if peer else "-"
            print(f"| {n} | {f} | {ours[f]:.3f} | {peer:.3f} | {ratio} |", flush=True)
    print(f"load average at end: {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
