"""Fast untangling, Fig. 4D/E and Fig. S14: T_c, T_L, T_sW, T_W over time and the (T_W, T_L)
paths of tangling and untangling gaits at slow and fast head speeds (issue 11).

The supplement (sec. 2.4.4, 2.5, 4.1; captions of Fig. S9C, S10A, S12E, S14) ran

- slow head speed (Fig. 4D middle column, S10A squares at R = 3.4): 30 worms, v = 160 mm/s,
  alpha = 8.4 /s, gamma = 1 (tangling, purple) and gamma = 0.125 (untangling, green), plotted
  over 0 < alpha t < 200;
- fast head speed (Fig. 4D right column, S10A diamonds at R = 0.9): from the 21-worm tangle of
  Fig. S9C, v = 900 mm/s, alpha = 250 /s, l = 3.3 mm, gamma = 2 (lambda = 20 /s, tangling) and
  gamma = 0.2 (lambda = 200 /s, untangling), plotted over 200 < alpha t < 500, "alpha taking
  different values in the slow and fast cases" (Fig. S14 caption).

The cases here (``--cases``):

========== ===================================================================================
fast-g0.2  ``21_worms_tangled_IC``, ``paper-fast``, gamma = 0.2 (the green diamond), t_alpha
fast-g2    the same with gamma = 2 (the purple diamond)
switch-g0.2 ``30_worms``, ``paper-s10`` at gamma = 1 (the slow tangling square) up to
           alpha_slow t = 200, then `Simulator.set_params` switches the same run to
           ``paper-fast`` at gamma = 0.2 (drive alpha, lambda, q, D_R, and dt, stretching x10,
           friction, vertex contact) for t_alpha of the fast alpha: tangle slowly, untangle fast
switch-g2  the same slow phase (one run, checkpointed at the switch), then ``paper-fast`` at
           gamma = 2: the control, fast but still a tangling gait
slow-g0.125 ``30_worms``, ``paper-s10`` at gamma = 0.125 (the slow untangling square) to
           alpha t = 200: S14's fourth curve
switch21-g0.2, switch21-g2  the switch with its slow phase (gamma = 1) run from the 21-worm
           tangle instead of the 30 straight worms: a slow phase that starts tangled, since
           ours at 30 worms does not tangle by alpha t = 200 in every seed
========== ===================================================================================

Time axis (column ``alpha_t``) as Fig. 4E / S14 draw it: alpha_slow t over the slow phase
(0-200), then 200 + alpha_fast (t - t_switch); the fast runs from the tangle start at 200.
Measures every ``--sample`` of alpha t: T_c (r = 1.25 h, segment distances, eq. 3; ``T_c_vertex``
with the vertex-vertex test that gives Fig. S9C's 4.8), T_L, T_sW, T_W (sec. 4.1), T_f, <d>,
the largest cluster. Head speed from head positions every 5 steps of the fast dt (0.19 ms) and
from the simulator's own head velocities at those steps; the same positions subsampled to
0.93 ms and 7.45 ms frames (the spacing of a 40 000-step run's default 200 frames) show the bias
of coarse frames.

    python -m benchmarks.fig4_untangling --seeds 0 1 2            # resumable, out/fig4_untangling
    python -m benchmarks.fig4_untangling --report                 # summary, CSV, JSON, plots only
    python -m benchmarks.fig4_untangling --quick                  # tiny budget (the test's)

Each (case, seed) writes ``<out>/<case>_s<seed>.json`` the moment it finishes (atomically); a
rerun skips what is there with the same budget. The shared slow phase of the switch cases is
``<out>/phase_slow-g1_s<seed>.npz`` (its checkpoint at the switch) and ``.json`` (its series);
``phase_slow21-...`` from the 21-worm tangle.
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import os
import platform
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from benchmarks.plotting import save_figure
from wormenv.errors import SimulationUnstable
from wormenv.io import jsonable
from wormenv.params import preset
from wormenv.sim import Simulator
from wormenv.sim.scenes import named_initial_condition
from wormenv.topology import tangle_spacing, tangle_stats

# the supplement's numbers (sec. 2.5, captions of Fig. S9C, S10A, S12E, S14)
PAPER = {"v_fast": 900.0, "alpha_fast": 250.0, "l_fast": 3.3, "R_fast": 0.9,
         "lambda_fast": {2.0: 20.0, 0.2: 200.0}, "v_slow": 160.0, "alpha_slow": 8.4,
         "R_slow": 3.4, "T_c_ic_vertex": 4.8, "T_c_tangled": 2.3, "T_c_untangled": 1.3}
SWITCH_ALPHA_T = 200.0            # Fig. 4E / S14: slow for alpha t < 200, fast after
SLOW_GAMMA_TANGLE = 1.0           # the slow tangling square of Fig. S10A
CASES = {
    "fast-g0.2": {"kind": "fast", "gamma": 0.2},
    "fast-g2": {"kind": "fast", "gamma": 2.0},
    "switch-g0.2": {"kind": "switch", "slow_gamma": SLOW_GAMMA_TANGLE, "gamma": 0.2},
    "switch-g2": {"kind": "switch", "slow_gamma": SLOW_GAMMA_TANGLE, "gamma": 2.0},
    "slow-g0.125": {"kind": "slow", "slow_gamma": 0.125},
    "switch21-g0.2": {"kind": "switch", "slow_gamma": SLOW_GAMMA_TANGLE, "gamma": 0.2,
                      "slow_ic": "21_worms_tangled_IC"},
    "switch21-g2": {"kind": "switch", "slow_gamma": SLOW_GAMMA_TANGLE, "gamma": 2.0,
                    "slow_ic": "21_worms_tangled_IC"},
}
# the shared slow phases, named apart from the result files of the cases (slow-g0.125_s0.json)
SLOW_PREFIX = {"30_worms": "phase_slow", "21_worms_tangled_IC": "phase_slow21"}
COLUMNS = ("case", "seed", "phase", "t_s", "alpha_t", "alpha", "gamma", "T_c", "T_c_vertex",
           "T_L", "T_sW", "T_W", "T_f", "mean_degree", "largest_cluster", "head_speed")
FAST_HEAD_STRIDE = 5              # steps of the fast dt between head frames (0.186 ms)
SLOW_HEAD_STRIDE = 10             # steps of the slow dt (3.73 ms: the head turns 0.03 rad)
LAG_1MS = 5                       # strides: 0.93 ms at the fast dt
LAG_7MS = 40                      # strides: 7.45 ms = 200 fast steps
SPEED_SKIP_ALPHA_T = 10.0         # speeds averaged from this alpha t of a phase on (start-up)


def _now() -> str:
    return datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")


def _load() -> float:
    try:
        return float(os.getloadavg()[0])
    except OSError:
        return float("nan")


def _write_json(path: Path, data: dict) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=1))
    os.replace(tmp, path)


def measures(x: np.ndarray) -> dict:
    """The tangle measures of one frame (N, n, 3)."""
    s = tangle_stats(x)
    return {"T_c": s.total_contact_link,
            "T_c_vertex": tangle_stats(x, distance="vertex").total_contact_link,
            "T_L": s.absolute_link_per_worm, "T_sW": s.writhe_per_worm,
            "T_W": s.absolute_writhe_per_worm, "T_f": s.tangled_fraction,
            "mean_degree": s.mean_degree, "largest_cluster": float(s.largest_cluster)}


def run_phase(sim: Simulator, t_alpha: float, *, phase: str, axis_start: float, sample: float,
              stride: int, bar=None) -> tuple[list[dict], dict]:
    """Run ``sim`` for ``t_alpha`` of its current alpha, measuring every ``sample`` of alpha t.

    Returns the rows (the first one the state before the phase) and the head-speed record:
    head positions and |v| of the head vertices every ``stride`` steps."""
    alpha, gamma, dt = sim.params.drive.alpha, sim.params.drive.gamma, sim.dt
    per_sample = max(1, int(round(sample / (alpha * dt * stride))))       # strides
    n_strides = max(1, int(math.ceil(t_alpha / (alpha * dt * stride) - 1e-9)))
    t0 = sim.time
    heads = [sim.positions[:, -1, :]]
    vel = [np.linalg.norm(sim.velocities[:, -1, :], axis=-1)]
    rows = []

    def row():
        r = {"phase": phase, "t_s": sim.time, "alpha_t": axis_start + alpha * (sim.time - t0),
             "alpha": alpha, "gamma": gamma}
        r.update(measures(sim.positions))
        if len(heads) > per_sample:
            seg = np.asarray(heads[-per_sample - 1:])
            r["head_speed"] = float(np.linalg.norm(np.diff(seg, axis=0), axis=-1).mean()
                                    / (stride * dt))
        else:
            r["head_speed"] = float("nan")
        rows.append(r)

    row()
    for j in range(1, n_strides + 1):
        sim.step(stride)
        heads.append(sim.positions[:, -1, :])
        vel.append(np.linalg.norm(sim.velocities[:, -1, :], axis=-1))
        if bar is not None:
            bar.update(stride)
        if j % per_sample == 0 or j == n_strides:
            row()
    return rows, {"heads": np.asarray(heads), "speed": np.asarray(vel), "dt": stride * dt,
                  "alpha": alpha, "skip": min(SPEED_SKIP_ALPHA_T, 0.2 * t_alpha)}


def head_speeds(record: dict, lags=(1, LAG_1MS, LAG_7MS)) -> dict:
    """Mean head speed (mm/s) of a phase from alpha t = SPEED_SKIP_ALPHA_T on (a fifth of
    the phase if shorter): from the head velocities (``v_velocity``) and from frame-to-frame
    chords of frames ``lag`` strides apart (``v_<ms>ms``), over consecutive, non-overlapping
    frame pairs."""
    start = int(math.ceil(record["skip"] / (record["alpha"] * record["dt"])))
    heads, speed = record["heads"][start:], record["speed"][start:]
    out = {"v_velocity": float(speed.mean()) if len(speed) else float("nan")}
    for lag in lags:
        frames = heads[::lag]
        key = f"v_{lag * record['dt'] * 1e3:.3g}ms"
        out[key] = (float(np.linalg.norm(np.diff(frames, axis=0), axis=-1).mean()
                          / (lag * record["dt"])) if len(frames) > 1 else float("nan"))
    return out


def _with_case(rows, case, seed):
    return [dict(r, case=case, seed=seed) for r in rows]


def _fast_sim(gamma, seed, fidelity):
    params = preset("paper-fast", drive__gamma=gamma)
    ic = named_initial_condition("21_worms_tangled_IC", params.worm)
    return Simulator(params, ic, fidelity=fidelity, seed=seed)


def _budget(args, case) -> dict:
    spec = CASES[case]
    b = {"fidelity": args.fidelity, "sample": args.sample}
    if spec["kind"] != "slow":
        b["t_alpha"] = args.t_alpha
    if spec["kind"] != "fast":
        b["t_slow_alpha"] = args.t_slow_alpha
    return b


def _done(path: Path, budget: dict) -> dict | None:
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return data if data.get("budget") == budget else None


def slow_phase(args, gamma: float, seed: int, bar=None,
               ic: str = "30_worms") -> tuple[Path, dict]:
    """The slow run (``paper-s10``, 30 worms or the 21-worm tangle) to alpha t = t_slow_alpha:
    its checkpoint and series (cached in ``<out>/phase_slow[21]-g<gamma>_s<seed>.npz/.json``)."""
    out = Path(args.out)
    name = f"{SLOW_PREFIX[ic]}-g{gamma:g}_s{seed}"
    budget = {"fidelity": args.fidelity, "sample": args.sample, "t_slow_alpha": args.t_slow_alpha}
    ckpt, meta = out / f"{name}.npz", out / f"{name}.json"
    data = _done(meta, budget)
    if data is not None and ckpt.is_file():
        if bar is not None:
            bar.update(data["steps"])
        return ckpt, data
    params = preset("paper-s10", drive__gamma=gamma)
    sim = Simulator(params, named_initial_condition(ic, params.worm), fidelity=args.fidelity,
                    seed=seed)
    wall, cpu = time.perf_counter(), time.process_time()
    rows, rec = run_phase(sim, args.t_slow_alpha, phase="slow", axis_start=0.0,
                          sample=args.sample, stride=SLOW_HEAD_STRIDE, bar=bar)
    data = {"budget": budget, "rows": rows, "speeds": head_speeds(rec, lags=(1,)),
            "steps": sim.steps, "substepped": sim.substepped, "dt": sim.dt,
            "alpha": sim.params.drive.alpha, "spacing_l": tangle_spacing(sim.positions),
            "wall_s": time.perf_counter() - wall, "cpu_s": time.process_time() - cpu,
            "load": _load(), "finished": _now()}
    sim.save(ckpt)
    _write_json(meta, data)
    return ckpt, data


def run_case(args, case: str, seed: int, bar=None) -> dict:
    """One (case, seed): its rows, head speeds, cost; written to ``<out>/<case>_s<seed>.json``.
    A run that blows up (`SimulationUnstable`) is written with its message under ``unstable``
    and no rows, so that a rerun does not repeat it and the others go on."""
    out = Path(args.out)
    path = out / f"{case}_s{seed}.json"
    budget = _budget(args, case)
    done = _done(path, budget)
    if done is not None:
        return done
    wall, cpu = time.perf_counter(), time.process_time()
    try:
        return _run_case(args, case, seed, bar, path, budget)
    except SimulationUnstable as exc:
        result = {"case": case, "seed": seed, "budget": budget, "unstable": str(exc),
                  "rows": [], "wall_s": time.perf_counter() - wall,
                  "cpu_s": time.process_time() - cpu, "load_end": _load(), "finished": _now()}
        _write_json(path, result)
        return result


def _run_case(args, case, seed, bar, path, budget) -> dict:
    spec = CASES[case]
    out = Path(args.out)
    result = {"case": case, "seed": seed, "budget": budget, "started": _now(),
              "load_start": _load()}
    wall, cpu = time.perf_counter(), time.process_time()
    if spec["kind"] == "fast":
        sim = _fast_sim(spec["gamma"], seed, args.fidelity)
        result["spacing_l_ic"] = tangle_spacing(sim.positions)
        rows, rec = run_phase(sim, args.t_alpha, phase="fast", axis_start=SWITCH_ALPHA_T,
                              sample=args.sample, stride=FAST_HEAD_STRIDE, bar=bar)
        result["speeds_fast"] = head_speeds(rec)
    else:
        ckpt, slow = slow_phase(args, spec["slow_gamma"], seed, bar,
                                spec.get("slow_ic", "30_worms"))
        # the slow phase is shared by the switch cases: its cost is kept apart (slow_cost)
        wall, cpu = time.perf_counter(), time.process_time()
        rows = list(slow["rows"])
        result["speeds_slow"] = slow["speeds"]
        result["slow_cost"] = {k: slow[k] for k in ("wall_s", "cpu_s", "steps", "load",
                                                    "finished", "substepped")}
        result["spacing_l_slow_end"] = slow["spacing_l"]
        if spec["kind"] == "switch":
            sim = Simulator.load(ckpt)
            result["switch_time_s"] = sim.time
            result["switch_step"] = sim.steps
            sim.set_params(preset("paper-fast", drive__gamma=spec["gamma"]))
            result["spacing_l_switch"] = tangle_spacing(sim.positions)
            fast_rows, rec = run_phase(sim, args.t_alpha, phase="fast",
                                       axis_start=rows[-1]["alpha_t"], sample=args.sample,
                                       stride=FAST_HEAD_STRIDE, bar=bar)
            rows += fast_rows[1:]            # its first row is the slow phase's last state
            result["speeds_fast"] = head_speeds(rec)
    if spec["kind"] != "slow":
        result["steps"] = sim.steps
        result["substepped"] = sim.substepped
        result["dt_fast"] = sim.dt
        result["alpha_fast"] = sim.params.drive.alpha
    result["rows"] = _with_case(rows, case, seed)
    result.update(wall_s=time.perf_counter() - wall, cpu_s=time.process_time() - cpu,
                  load_end=_load(), finished=_now(), machine=f"{platform.machine()}, "
                  f"{os.cpu_count()} cores", python=sys.version.split()[0])
    _write_json(path, result)
    return result


# --------------------------------------------------------------------------- summary
def smooth(y: np.ndarray, window: int) -> np.ndarray:
    """Centred moving average over ``window`` samples (shrinking at the ends); the supplement
    smooths its T_c(t) plots (sec. 2.2.2)."""
    y = np.asarray(y, float)
    if window <= 1 or len(y) < 2:
        return y.copy()
    c = np.concatenate([[0.0], np.cumsum(y)])
    half = window // 2
    lo = np.clip(np.arange(len(y)) - half, 0, len(y))
    hi = np.clip(np.arange(len(y)) + half + 1, 0, len(y))
    return (c[hi] - c[lo]) / (hi - lo)


def summarize(result: dict, sample: float) -> dict:
    """Per (case, seed): the measures at the start of the fast phase and averaged over its last
    100 alpha t (the window of eq. 18), time to T_c < 2 (smoothed over alpha t = 10)."""
    rows = result["rows"]
    fast = [r for r in rows if r["phase"] == "fast"]
    slow = [r for r in rows if r["phase"] == "slow"]
    part = slow[-1:] + fast if fast else rows     # a switch's fast part starts at the switch
    a = np.array([r["alpha_t"] for r in part])
    out = {"case": result["case"], "seed": result["seed"]}
    if slow:                 # the slow phase: its end (alpha t = 200, eq. 20's T_f(200))
        sa = np.array([r["alpha_t"] for r in slow])
        for key in ("T_c", "T_f", "T_W", "T_L"):
            y = np.array([r[key] for r in slow])
            out[f"slow_{key}_end"] = float(y[-1])
            out[f"slow_{key}_late"] = float(y[sa >= sa[-1] - 100.0].mean())
    tail = a >= a[-1] - 100.0
    for key in ("T_c", "T_c_vertex", "T_L", "T_sW", "T_W", "T_f"):
        y = np.array([r[key] for r in part])
        out[f"{key}_start"] = float(y[0])
        out[f"{key}_late"] = float(y[tail].mean())
    tc = smooth(np.array([r["T_c"] for r in part]), max(1, int(round(10.0 / sample))))
    below = np.nonzero(tc < 2.0)[0]
    alpha = part[-1]["alpha"]
    out["t_untangle_ms"] = (float((a[below[0]] - a[0]) / alpha * 1e3)
                            if len(below) and tc[0] >= 2.0 else float("nan"))
    if "speeds_fast" in result:
        out.update({f"fast_{k}": v for k, v in result["speeds_fast"].items()})
    if "speeds_slow" in result:
        out.update({f"slow_{k}": v for k, v in result["speeds_slow"].items()})
    # what the run costs on its own: the slow phase (shared by the switch cases) included
    slow = result.get("slow_cost", {})
    out["cpu_s"] = result["cpu_s"] + slow.get("cpu_s", 0.0)
    out["wall_s"] = result["wall_s"] + slow.get("wall_s", 0.0)
    return out


def write_outputs(results: list[dict], out: Path, sample: float, img: Path | None,
                  switch: float = SWITCH_ALPHA_T) -> list:
    out.mkdir(parents=True, exist_ok=True)

    def fmt(v):
        return f"{v:.5g}" if isinstance(v, float) else v

    with open(out / "fig4_untangling_series.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS, extrasaction="ignore")
        w.writeheader()
        for res in results:
            for r in res["rows"]:
                w.writerow({k: fmt(v) for k, v in r.items()})
    # the seed means row by row (the runs of a case share their sampling times)
    measures_ = [c for c in COLUMNS if c not in ("case", "seed", "phase", "t_s", "alpha_t",
                                                 "alpha", "gamma")]
    with open(out / "fig4_untangling_means.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["case", "phase", "alpha_t", "n_seeds"]
                   + [f"{m}{s}" for m in measures_ for s in ("", "_sd")])
        by_case: dict[str, list] = {}
        for res in results:
            by_case.setdefault(res["case"], []).append(res["rows"])
        for case, runs in by_case.items():
            n = min(len(r) for r in runs)
            for i in range(n):
                vals = [[float(r[i][m]) for r in runs] for m in measures_]
                line = [case, runs[0][i]["phase"], fmt(float(np.mean(
                    [r[i]["alpha_t"] for r in runs]))), len(runs)]
                for v in vals:
                    v = np.asarray(v)
                    ok = v[np.isfinite(v)]
                    line += [fmt(float(ok.mean())) if len(ok) else "nan",
                             fmt(float(ok.std(ddof=1))) if len(ok) > 1 else "nan"]
                w.writerow(line)
    summary = [summarize(r, sample) for r in results]
    # standard JSON (a time never reached, NaN in memory, is null) for readers other than ours
    _write_json(out / "fig4_untangling_summary.json", jsonable({"summary": summary, "paper": {
        k: v for k, v in PAPER.items() if k != "lambda_fast"}, "written": _now()}, strict=True))
    if img is not None:
        plot(results, img, sample, switch)
    return summary


COLOURS = {"fast-g0.2": "tab:green", "fast-g2": "tab:purple", "switch-g0.2": "tab:olive",
           "switch-g2": "tab:pink", "slow-g0.125": "tab:cyan", "switch21-g0.2": "tab:blue",
           "switch21-g2": "tab:red"}


def plot(results: list[dict], img: Path, sample: float,
         switch: float = SWITCH_ALPHA_T) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    img.mkdir(parents=True, exist_ok=True)
    win = max(1, int(round(10.0 / sample)))
    by_case: dict[str, list] = {}
    for r in results:
        by_case.setdefault(r["case"], []).append(r)
    paths = []
    # T_c(t) per case on Fig. 4E's axis
    fig, axes = plt.subplots(len(by_case), 1, figsize=(6.4, 1.7 * len(by_case) + 0.6),
                             sharex=True, squeeze=False)
    for ax, (case, runs) in zip(axes[:, 0], by_case.items()):
        for r in runs:
            a = np.array([x["alpha_t"] for x in r["rows"]])
            tc = np.array([x["T_c"] for x in r["rows"]])
            ax.plot(a, tc, color=COLOURS.get(case, "k"), lw=0.4, alpha=0.35)
            ax.plot(a, smooth(tc, win), color=COLOURS.get(case, "k"), lw=1.2)
        ax.axhline(2.0, color="grey", lw=0.6, ls="--")
        ax.axvline(switch, color="grey", lw=0.6, ls=":")
        ax.set_ylim(bottom=0)
        ax.set_ylabel("T_c")
        ax.set_title(f"{case} ({len(runs)} seeds)", fontsize=8, loc="left")
    axes[-1, 0].set_xlabel("alpha t (slow alpha below 200, fast alpha above)")
    paths.append(save_figure(fig, img / "fig4_untangling_tc.png", 80))
    # S14A-D: T_c, T_L, T_sW, T_W over time, seed means
    fig, axes = plt.subplots(2, 2, figsize=(8.0, 5.0), sharex=True)
    for key, ax in zip(("T_c", "T_L", "T_sW", "T_W"), axes.ravel()):
        for case, runs in by_case.items():
            n = min(len(r["rows"]) for r in runs)
            a = np.array([x["alpha_t"] for x in runs[0]["rows"][:n]])
            y = np.mean([[x[key] for x in r["rows"][:n]] for r in runs], axis=0)
            ax.plot(a, smooth(y, win), color=COLOURS.get(case, "k"), lw=1.0, label=case)
        ax.axvline(switch, color="grey", lw=0.6, ls=":")
        ax.set_ylabel(key)
    axes[0, 0].legend(fontsize=6)
    for ax in axes[1]:
        ax.set_xlabel("alpha t")
    paths.append(save_figure(fig, img / "fig4_untangling_link_writhe.png", 80))
    # S14E-F: the (T_W, T_L) paths, the slow phases and the fast ones apart
    fig, axes = plt.subplots(1, 2, figsize=(8.4, 3.9), sharey=True)
    for ax, phase in zip(axes, ("slow", "fast")):
        for case, runs in by_case.items():
            for i, r in enumerate(runs):
                part = [x for x in r["rows"] if x["phase"] == phase]
                if len(part) < 2:
                    continue
                tw = smooth(np.array([x["T_W"] for x in part]), win)
                tl = smooth(np.array([x["T_L"] for x in part]), win)
                c = COLOURS.get(case, "k")
                ax.plot(tw, tl, color=c, lw=0.7, alpha=0.7, label=case if i == 0 else None)
                ax.plot(tw[0], tl[0], "o", color=c, ms=3)
                ax.plot(tw[-1], tl[-1], "s", color=c, ms=3)
        ax.set_xlabel("T_W (absolute writhe per worm)")
        ax.set_title(f"{phase} head speed (circle: start, square: end; smoothed over "
                     f"alpha t = 10)", fontsize=7)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=6)
    axes[0].set_ylabel("T_L (absolute link per worm)")
    paths.append(save_figure(fig, img / "fig4_untangling_paths.png", 80))
    return paths


def print_summary(summary: list[dict]) -> None:
    keys = ("slow_T_c_late", "slow_T_f_end", "slow_T_W_late", "T_c_start", "T_c_late", "T_c_vertex_late", "T_L_late", "T_sW_late", "T_W_late",
            "T_f_late", "t_untangle_ms", "fast_v_velocity", "fast_v_0.186ms", "fast_v_0.932ms",
            "fast_v_7.45ms", "slow_v_velocity", "slow_v_3.73ms", "cpu_s")
    print("| case | seed | " + " | ".join(keys) + " |")
    print("|" + "---|" * (len(keys) + 2))
    for s in summary:
        print(f"| {s['case']} | {s['seed']} | " + " | ".join(
            f"{s[k]:.3g}" if k in s else "" for k in keys) + " |")
    cases = sorted({s["case"] for s in summary}, key=list(CASES).index)
    print("\nmeans over seeds (+- standard error)")
    for case in cases:
        rows = [s for s in summary if s["case"] == case]
        parts = []
        for k in keys[:-1]:
            v = np.array([r[k] for r in rows if k in r and np.isfinite(r[k])])
            if len(v):
                se = v.std(ddof=1) / math.sqrt(len(v)) if len(v) > 1 else float("nan")
                parts.append(f"{k} {v.mean():.3g} +- {se:.2g}")
        print(f"{case} ({len(rows)} seeds): " + "; ".join(parts))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--t-alpha", type=float, default=300.0,
                    help="length of the fast runs / the fast phase, in alpha_fast t (300: Fig. "
                         "4E's 200-500)")
    ap.add_argument("--t-slow-alpha", type=float, default=SWITCH_ALPHA_T,
                    help="length of the slow phase in alpha_slow t (the switch: 200)")
    ap.add_argument("--sample", type=float, default=1.0, help="alpha t between measurements")
    ap.add_argument("--fidelity", default="paper")
    ap.add_argument("--out", default="out/fig4_untangling")
    ap.add_argument("--img", default=None, help="folder for the plots (default: <out>)")
    ap.add_argument("--report", action="store_true",
                    help="run nothing: summarise the result files there are")
    ap.add_argument("--quick", action="store_true",
                    help="a tiny budget: t_alpha 2, slow 1, sample 0.5, seed 0, out "
                         "out/fig4_untangling_quick")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    if args.quick:          # the tiny budget, where the options were left at their defaults
        for name, value in (("t_alpha", 2.0), ("t_slow_alpha", 1.0), ("sample", 0.5),
                            ("seeds", [0]), ("out", "out/fig4_untangling_quick")):
            if getattr(args, name) == ap.get_default(name):
                setattr(args, name, value)
    for name in ("t_alpha", "t_slow_alpha", "sample"):
        if not getattr(args, name) > 0:
            raise ValueError(f"--{name.replace('_', '-')} must be > 0, got {getattr(args, name)}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    print(f"# fig4_untangling  {_now()}  {platform.machine()} {os.cpu_count()} cores  load "
          f"{_load():.1f}  fidelity {args.fidelity}  seeds {args.seeds}  t_alpha {args.t_alpha:g}"
          f"  slow {args.t_slow_alpha:g}  sample {args.sample:g}", flush=True)
    todo = [(c, s) for s in args.seeds for c in args.cases]     # seed by seed
    results = []
    if args.report:
        for case, seed in todo:
            data = _done(out / f"{case}_s{seed}.json", _budget(args, case))
            if data is not None:
                results.append(data)
    else:
        from tqdm import tqdm
        fast_steps = int(round(args.t_alpha / (preset("paper-fast").drive.alpha
                                                * preset("paper-fast").dt)))
        slow_steps = int(round(args.t_slow_alpha / (preset("paper-s10").drive.alpha
                                                     * preset("paper-s10").dt)))
        total = sum((CASES[c]["kind"] != "slow") * fast_steps
                    + (CASES[c]["kind"] != "fast") * slow_steps for c, _ in todo)
        bar = tqdm(total=total, unit="step", desc="fig4", disable=args.no_progress,
                   mininterval=1.0 if sys.stderr.isatty() else 60.0)
        try:
            for case, seed in todo:
                r = run_case(args, case, seed, bar)
                results.append(r)
                if r.get("unstable"):
                    bar.write(f"{case} seed {seed}: unstable: {r['unstable']}")
                    continue
                bar.write(f"{case} seed {seed}: done, {r['cpu_s']:.0f} CPU s, "
                          f"{r['wall_s']:.0f} s wall ({r['finished']}, load {_load():.1f})")
        finally:
            bar.close()
    unstable = [r for r in results if r.get("unstable")]
    results = [r for r in results if not r.get("unstable")]
    for r in unstable:
        print(f"unstable: {r['case']} seed {r['seed']}: {r['unstable']}")
    if not results:
        print("no results yet")
        return 0
    img = Path(args.img) if args.img else out
    summary = write_outputs(results, out, args.sample, img, args.t_slow_alpha)
    print_summary(summary)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
