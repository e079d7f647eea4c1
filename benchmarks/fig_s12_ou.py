"""Fig. S12 of the supplement: the OU head force of eq. 21 against the constant q, same seeds.

Sec. 3.1 promotes the head force q of eq. 11 to an Ornstein-Uhlenbeck process
dQ = phi (q - Q) dt + sigma dW (eq. 21b) with sigma / (q sqrt(2 phi)) = 0.1, i.e. a stationary
std(Q) / q of 0.1, and reports that (C) the head-speed histograms move only moderately, with
std / mean of order 1 for both drives, and (D-E) T_c(t) of tangling and untangling runs is
unchanged, with phi / alpha = 1.6 for the slow worms (D, v = 16 cm/s: the 30-worm runs of
Fig. 4D's middle column, R = 3.4, gamma = 1 and 0.125) and phi / alpha = 0.05 for the fast
worms (E, v = 90 cm/s: Fig. 4D's right column, the 21-worm tangle at R = 0.9, gamma = 2 and
0.2). Here:

- slow: preset ``paper-s10`` (q = 44 uN, 160 mm/s in the 30-worm dish), ``30_worms``,
  gamma = 1 (tangling) and 0.125 (untangling), phi = 1.6 alpha;
- fast: preset ``paper-fast``, ``21_worms_tangled_IC``, gamma = 2 (tangling) and 0.2
  (untangling), phi = 0.05 alpha;

each with ``drive__ou_rate = phi`` and with the constant q, on the same seeds, ``paper``
fidelity, to alpha t = 300 (eq. 18's T_c^e averages T_c over alpha t > 200). Measured per run:

- head speeds from head displacements over alpha dt = 0.08 (25 steps slow, 8 steps fast: the
  head turns 0.08 rad, so the chord is the arc to 0.03 %), pooled over worms and over
  alpha t >= 10 (the straight start's transient): mean, std / mean, a histogram of v / mean;
- the drive's Q on the same samples (its std / mean is 0.1 at stationarity, 0 without OU);
- every alpha t = 2: T_c at r = 1.25 h with the vertex test (the one the authors' 4.8 of
  Fig. S9C matches, docs/topology.md) and the segment test, T_f (vertex), l_0 (eq. 17);
- T_c^e = <T_c> over alpha t > 200 and its paired difference OU - constant over seeds, with
  the standard error of the paired mean.

Resumable: each (case, drive, seed) is one JSON (plus the end state as .npz) in
``OUT/runs/``, named by what determines it, written atomically when the run ends.

    python -m benchmarks.fig_s12_ou --seeds 0..3             # run (resumable), then report
    python -m benchmarks.fig_s12_ou --quick                  # seed 0, alpha t = 20
    python -m benchmarks.fig_s12_ou --report-only --plots docs/img   # tables and PNGs
"""
from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import platform
import subprocess
import sys
import time
from dataclasses import asdict, dataclass
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from benchmarks.plotting import save_figure
# one parser of "0..7" seed lists for the benchmarks (fig_s9 reaches it as s12.parse_seeds)
from benchmarks.speed_accuracy import parse_seeds  # noqa: F401

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_OUT = ROOT / "out" / "fig_s12_ou"
MEASURE_VERSION = 1
SPEED_ALPHA_DT = 0.08          # head-speed sampling interval in alpha t
FRAME_ALPHA_DT = 2.0           # topology frames every alpha t = 2
SPEED_START = 10.0             # alpha t from which speeds enter the statistics
EQ18_START = 200.0             # T_c^e: mean over alpha t > 200 (eq. 18)
HIST_EDGES = np.linspace(0.0, 4.0, 41)   # v / mean speed
OU_RELATIVE_NOISE = 0.1        # sigma / (q sqrt(2 phi)) of Fig. S12


@dataclass(frozen=True)
class Case:
    name: str
    preset: str
    ic: str
    gamma: float
    phi_over_alpha: float      # the OU rate of this panel
    panel: str                 # Fig. S12 panel
    role: str                  # "tangling" / "untangling"


CASES = {c.name: c for c in (
    Case("slow_tangling", "paper-s10", "30_worms", 1.0, 1.6, "D", "tangling"),
    Case("slow_untangling", "paper-s10", "30_worms", 0.125, 1.6, "D", "untangling"),
    Case("fast_tangling", "paper-fast", "21_worms_tangled_IC", 2.0, 0.05, "E", "tangling"),
    Case("fast_untangling", "paper-fast", "21_worms_tangled_IC", 0.2, 0.05, "E", "untangling"),
)}
DRIVES = ("const", "ou")
#: runs that other reproductions share this cache for (not Fig. S12's): the 30-worm
#: tangling gait at the paper-slow head force (110 mm/s, R ~ 2.2), which tangles in the
#: Fig. S10/S11 sweep (docs/sweep.md) where the 160 mm/s runs may not; `benchmarks.fig_s9`.
EXTRA_CASES = {c.name: c for c in (
    Case("paper_slow_tangling", "paper-slow", "30_worms", 1.0, 1.6, "-", "tangling"),
)}
ALL_CASES = {**CASES, **EXTRA_CASES}

# The supplement's numbers for these panels (sec. 2.5, 3, 3.1; Fig. 4D, S10, S12).
SUPPLEMENT = {
    "slow": {"v": 160.0, "R": 3.4, "tangling": "T_c^e > 2.3", "untangling": "T_c^e < 1.3"},
    "fast": {"v": 900.0, "R": 0.9, "tangling": "T_c^e > 2.3", "untangling": "T_c^e < 1.3"},
    "std_over_mean": "O(1) for both drives (Fig. S12C: 30 worms, gamma = 1, 3.2 < R < 3.3)",
}


def write_atomic(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)


def git_commit() -> str:
    try:
        return subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def run_config(case: Case, drive: str, seed: int, alpha_t: float, fidelity: str) -> dict:
    return {"case": asdict(case), "drive": drive, "seed": int(seed), "alpha_t": float(alpha_t),
            "fidelity": fidelity, "ou_relative_noise": OU_RELATIVE_NOISE,
            "speed_alpha_dt": SPEED_ALPHA_DT, "frame_alpha_dt": FRAME_ALPHA_DT,
            "speed_start": SPEED_START, "measure_version": MEASURE_VERSION}


def run_key(config: dict) -> str:
    digest = hashlib.sha1(json.dumps(config, sort_keys=True).encode()).hexdigest()[:10]
    c = config
    return f"{c['case']['name']}_{c['drive']}_s{c['seed']}_{digest}"


def make_simulator(case: Case, drive: str, seed: int, fidelity: str = "paper"):
    from wormenv.params import preset
    from wormenv.sim import Simulator

    alpha = preset(case.preset).drive.alpha
    changes = {}
    if drive == "ou":
        changes = {"drive__ou_rate": case.phi_over_alpha * alpha,
                   "drive__ou_relative_noise": OU_RELATIVE_NOISE}
    elif drive != "const":
        raise ValueError(f"drive must be one of {DRIVES}, got {drive!r}")
    return Simulator.from_preset(case.preset, ic=case.ic, gamma=case.gamma, seed=seed,
                                 fidelity=fidelity, **changes)


def frame_measures(x: np.ndarray) -> dict:
    from wormenv.topology import tangle_spacing, tangle_stats

    v = tangle_stats(x, distance="vertex")
    s = tangle_stats(x, distance="segment")
    return {"T_c": v.total_contact_link, "T_c_segment": s.total_contact_link,
            "T_f": v.tangled_fraction, "l_0": tangle_spacing(x)}


def simulate(case: Case, drive: str, seed: int, alpha_t: float, fidelity: str = "paper",
             progress=None) -> tuple[dict, np.ndarray]:
    """One run; returns (the JSON-able result, the end positions (N, n, 3))."""
    from wormenv.errors import SimulationUnstable

    sim = make_simulator(case, drive, seed, fidelity)
    alpha, dt = sim.params.drive.alpha, sim.dt
    speed_steps = max(1, int(round(SPEED_ALPHA_DT / (alpha * dt))))
    frame_every = max(1, int(round(FRAME_ALPHA_DT / (alpha * dt * speed_steps))))
    n_samples = int(math.ceil(alpha_t / (alpha * dt * speed_steps)))
    interval = speed_steps * dt
    series = {k: [] for k in ("alpha_t", "T_c", "T_c_segment", "T_f", "l_0")}

    def record_frame():
        series["alpha_t"].append(sim.time * alpha)
        for k, val in frame_measures(sim.positions).items():
            series[k].append(val)

    speeds, forces, chunk = [], [], []
    speed_series = {"alpha_t": [], "v": []}     # mean head speed over each frame interval
    head = sim.positions[:, -1, :]
    record_frame()
    status, message = "ok", ""
    t0, c0 = time.perf_counter(), time.process_time()
    for i in range(1, n_samples + 1):
        try:
            sim.step(speed_steps)
        except SimulationUnstable as exc:
            status, message = "unstable", str(exc)[:300]
            break
        x = sim.positions
        v_now = np.linalg.norm(x[:, -1, :] - head, axis=1) / interval
        chunk.append(float(v_now.mean()))
        if sim.time * alpha >= SPEED_START:
            speeds.append(v_now)
            forces.append(sim.head_state["force"].copy())
        head = x[:, -1, :]
        if i % frame_every == 0 or i == n_samples:
            record_frame()
            speed_series["alpha_t"].append(sim.time * alpha)
            speed_series["v"].append(float(np.mean(chunk)))
            chunk = []
        if progress is not None:
            progress(i / n_samples)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    v = np.concatenate(speeds) if speeds else np.zeros(0)
    q = np.concatenate(forces) if forces else np.zeros(0)
    mean = float(v.mean()) if v.size else float("nan")
    hist = (np.histogram(v / mean, bins=HIST_EDGES)[0].tolist() if v.size and mean > 0
            else [0] * (len(HIST_EDGES) - 1))
    result = {
        "status": status, "message": message, "alpha": alpha, "dt": dt,
        "speed_interval_s": interval, "steps": int(sim.steps), "substepped": int(sim.substepped),
        "n_worms": int(sim.n_worms), "alpha_t_end": float(sim.time * alpha),
        "speed": {"n": int(v.size), "mean": mean, "std": float(v.std()) if v.size else None,
                  "hist": hist, "over_4": int(np.sum(v / mean >= HIST_EDGES[-1])) if v.size else 0},
        "Q": {"q": float(sim.params.drive.force), "mean": float(q.mean()) if q.size else None,
              "std": float(q.std()) if q.size else None,
              "ou_rate": float(sim.params.drive.ou_rate)},
        "series": series, "speed_series": speed_series, "wall_s": wall, "cpu_s": cpu,
    }
    return result, sim.positions


def free_speed(case: Case, fidelity: str = "paper", alpha_t: float = 40.0) -> float:
    """v_0 of Fig. S12C: the mean head speed of one worm of the case's start with the constant q,
    no noise (the fidelity's ``noise`` off: D_b, D_tw, D_R, D_F) and no other worms, over
    alpha t in [5, alpha_t], from head displacements over alpha dt = 0.08 as in the runs."""
    from wormenv.params import preset
    from wormenv.sim import Simulator
    from wormenv.sim.fidelity import FIDELITY_PRESETS
    from wormenv.sim.initial import named_initial_condition

    params = preset(case.preset, drive__gamma=case.gamma)
    one = named_initial_condition(case.ic, params.worm).positions[:1]
    sim = Simulator(params, one, scene="free", seed=0,
                    fidelity=FIDELITY_PRESETS[fidelity].replace(noise=False))
    alpha = params.drive.alpha
    traj = sim.run(alpha_t / alpha, record_every=SPEED_ALPHA_DT / alpha)
    speeds = traj.head_speeds()[:, 0]
    return float(speeds[traj.times[1:] * alpha >= 5.0].mean())


def load_run(out: Path, config: dict):
    path = out / "runs" / f"{run_key(config)}.json"
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None


def end_state(out: Path, record: dict) -> np.ndarray:
    return np.load(out / "runs" / f"{run_key(record['config'])}.npz")["positions"]


def plan(cases, drives, seeds, alpha_t, fidelity) -> list[dict]:
    """Seed-major order, so a budget cut short leaves whole seeds (both drives of a case)."""
    return [run_config(ALL_CASES[c], d, s, alpha_t, fidelity)
            for s in seeds for c in cases for d in drives]


def run_all(configs, out: Path, progress: bool = True) -> list[dict]:
    """Run every config not yet in ``out``; returns all their records (cached or new)."""
    from tqdm import tqdm

    todo = [c for c in configs if load_run(out, c) is None]
    bar = tqdm(total=len(todo), unit="run", desc="fig_s12_ou", disable=not progress,
               mininterval=5.0 if sys.stderr.isatty() else 60.0, dynamic_ncols=True)
    for config in todo:
        case = ALL_CASES[config["case"]["name"]]
        label = f"{case.name} {config['drive']} seed {config['seed']}"
        bar.set_postfix_str(label)
        start = datetime.now(timezone.utc).isoformat(timespec="seconds")

        def tick(frac, _label=label, _last=[0.0]):
            if progress and frac - _last[0] >= 0.1:
                _last[0] = frac
                bar.set_postfix_str(f"{_label} {100 * frac:.0f} %")

        result, positions = simulate(case, config["drive"], config["seed"], config["alpha_t"],
                                     config["fidelity"], progress=tick)
        record = {"config": config, "result": result, "started": start,
                  "finished": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                  "host": platform.node(), "machine": platform.machine(),
                  "cpus": os.cpu_count(), "load": os.getloadavg(), "commit": git_commit()}
        key = run_key(config)
        (out / "runs").mkdir(parents=True, exist_ok=True)
        np.savez_compressed(out / "runs" / f"{key}.npz", positions=positions)
        write_atomic(out / "runs" / f"{key}.json", json.dumps(record, indent=0))
        bar.update(1)
    bar.close()
    return [r for r in (load_run(out, c) for c in configs) if r is not None]


# ------------------------------------------------------------------------------ the report
def late_window(alpha_t: float) -> float:
    """Start of the T_c average: eq. 18's 200 for runs to alpha t >= 300, else the second half."""
    return EQ18_START if alpha_t >= EQ18_START + 100.0 else alpha_t / 2.0


def late_mean(record: dict, key: str = "T_c") -> float:
    s = record["result"]["series"]
    at = np.asarray(s["alpha_t"])
    vals = np.asarray(s[key])
    mask = at > late_window(record["config"]["alpha_t"])
    return float(vals[mask].mean()) if mask.any() else float("nan")


def value_at(record: dict, key: str, alpha_t: float) -> float:
    s = record["result"]["series"]
    at = np.asarray(s["alpha_t"])
    return float(np.asarray(s[key])[int(np.argmin(np.abs(at - alpha_t)))])


def mean_se(values) -> tuple[float, float]:
    x = np.asarray(values, float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return float("nan"), float("nan")
    return float(x.mean()), (float(x.std(ddof=1) / np.sqrt(x.size)) if x.size > 1 else float("nan"))


def paired(records, case: str, measure) -> dict:
    """Per seed with both drives done: measure(const), measure(ou), their difference."""
    by = {}
    for r in records:
        c = r["config"]
        if c["case"]["name"] == case and r["result"]["status"] == "ok":
            by.setdefault(c["seed"], {})[c["drive"]] = r
    seeds = sorted(s for s, d in by.items() if all(k in d for k in DRIVES))
    const = [measure(by[s]["const"]) for s in seeds]
    ou = [measure(by[s]["ou"]) for s in seeds]
    diff = [b - a for a, b in zip(const, ou)]
    return {"seeds": seeds, "const": mean_se(const), "ou": mean_se(ou), "diff": mean_se(diff),
            "const_values": const, "ou_values": ou}


def speed_ratio(record: dict) -> float:
    sp = record["result"]["speed"]
    return sp["std"] / sp["mean"] if sp["n"] and sp["mean"] > 0 else float("nan")


def q_ratio(record: dict) -> float:
    q = record["result"]["Q"]
    return q["std"] / q["mean"] if q["mean"] else float("nan")


def loop_number(record: dict) -> float:
    """R = v / (alpha l) with l as sec. 2.4.4 takes it: eq. 17 on the start for runs from a
    tangle (the fast runs), else <l_0> over alpha t in [50, 100] (short runs: the first half)."""
    s = record["result"]["series"]
    at, l0 = np.asarray(s["alpha_t"]), np.asarray(s["l_0"])
    if record["config"]["case"]["ic"] == "21_worms_tangled_IC":
        ell = float(l0[0])
    else:
        mask = (at >= 50) & (at <= 100)
        if not mask.any():
            mask = at <= at[-1] / 2
        ell = float(l0[mask].mean())
    res = record["result"]
    return res["speed"]["mean"] / (res["alpha"] * ell)


def fmt(pair, digits=2) -> str:
    m, e = pair
    if not np.isfinite(m):
        return "-"
    return f"{m:.{digits}f}" + (f" +- {e:.{digits}f}" if np.isfinite(e) else "")


def summarise(records, fidelity: str = "paper") -> list[dict]:
    rows = []
    for name, case in CASES.items():
        if not any(r["config"]["case"]["name"] == name for r in records):
            continue
        alpha_t = max(r["config"]["alpha_t"] for r in records
                      if r["config"]["case"]["name"] == name)
        rows.append({
            "case": name, "panel": case.panel, "gamma": case.gamma,
            "phi_over_alpha": case.phi_over_alpha, "alpha_t": alpha_t,
            "window": late_window(alpha_t),
            "v": paired(records, name, lambda r: r["result"]["speed"]["mean"]),
            "v_0": free_speed(case, fidelity),
            "std_over_mean": paired(records, name, speed_ratio),
            "Q_std_over_mean": paired(records, name, q_ratio),
            "R": paired(records, name, loop_number),
            "T_c_e": paired(records, name, late_mean),
            "T_c_e_segment": paired(records, name, lambda r: late_mean(r, "T_c_segment")),
            "T_f_200": paired(records, name, lambda r: value_at(r, "T_f", min(200.0, alpha_t))),
            "unstable": sum(r["result"]["status"] != "ok" for r in records
                            if r["config"]["case"]["name"] == name),
            "substepped": sum(r["result"]["substepped"] for r in records
                              if r["config"]["case"]["name"] == name),
        })
    return rows


def table_text(rows) -> str:
    head = ("| case (panel) | seeds | v mm/s const / OU | v_0 mm/s | R const | std/mean of v: const / OU "
            "| OU - const | std/mean of Q (OU) | T_c^e vertex: const / OU | OU - const (s.e.) "
            "| T_c^e segment: const / OU | T_f at 200: const / OU |")
    lines = [head, "|" + " --- |" * 12]
    for r in rows:
        lines.append(
            f"| {r['case']} ({r['panel']}, gamma = {r['gamma']:g}, phi/alpha = "
            f"{r['phi_over_alpha']:g}) | {','.join(map(str, r['T_c_e']['seeds']))} "
            f"| {fmt(r['v']['const'], 1)} / {fmt(r['v']['ou'], 1)} | {r['v_0']:.1f} "
            f"| {fmt(r['R']['const'])} "
            f"| {fmt(r['std_over_mean']['const'])} / {fmt(r['std_over_mean']['ou'])} "
            f"| {fmt(r['std_over_mean']['diff'])} | {fmt(r['Q_std_over_mean']['ou'], 3)} "
            f"| {fmt(r['T_c_e']['const'])} / {fmt(r['T_c_e']['ou'])} | {fmt(r['T_c_e']['diff'])} "
            f"| {fmt(r['T_c_e_segment']['const'])} / {fmt(r['T_c_e_segment']['ou'])} "
            f"| {fmt(r['T_f_200']['const'])} / {fmt(r['T_f_200']['ou'])} |")
    return "\n".join(lines)


def _mean_curve(records, case, drive):
    runs = [r for r in records if r["config"]["case"]["name"] == case
            and r["config"]["drive"] == drive and r["result"]["status"] == "ok"]
    if not runs:
        return None, None
    n = min(len(r["result"]["series"]["alpha_t"]) for r in runs)
    at = np.asarray(runs[0]["result"]["series"]["alpha_t"][:n])
    tc = np.array([r["result"]["series"]["T_c"][:n] for r in runs])
    return at, tc


def plots(records, img_dir: Path, stem: str = "fig_s12") -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    img_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    # (C) head-speed histograms, v / mean, pooled over the seeds of each case and drive
    names = [n for n in CASES if any(r["config"]["case"]["name"] == n for r in records)]
    fig, axes = plt.subplots(1, len(names), figsize=(3.2 * len(names), 2.8), squeeze=False)
    centres = 0.5 * (HIST_EDGES[1:] + HIST_EDGES[:-1])
    width = HIST_EDGES[1] - HIST_EDGES[0]
    for ax, name in zip(axes[0], names):
        for drive, colour in (("const", "tab:blue"), ("ou", "tab:red")):
            runs = [r for r in records if r["config"]["case"]["name"] == name
                    and r["config"]["drive"] == drive and r["result"]["speed"]["n"]]
            if not runs:
                continue
            counts = np.sum([r["result"]["speed"]["hist"] for r in runs], axis=0).astype(float)
            density = counts / (counts.sum() * width)
            ratio = np.mean([speed_ratio(r) for r in runs])
            ax.step(centres, density, where="mid", color=colour,
                    label=f"{'q' if drive == 'const' else 'Q(t)'}: std/mean {ratio:.2f}")
        ax.set_title(f"{name} (gamma {CASES[name].gamma:g})", fontsize=8)
        ax.set_xlabel("head speed / mean")
        ax.legend(fontsize=7)
    axes[0][0].set_ylabel("density")
    paths.append(save_figure(fig, img_dir / f"{stem}_speed_hist.png", 90))
    # (D-E) T_c(t), mean over seeds: q blue, Q(t) red; tangling solid, untangling dashed
    fig, axes = plt.subplots(1, 2, figsize=(7.0, 2.8), squeeze=False)
    for ax, speed, panel in zip(axes[0], ("slow", "fast"), ("D", "E")):
        for role, style in (("tangling", "-"), ("untangling", "--")):
            name = f"{speed}_{role}"
            for drive, colour in (("const", "tab:blue"), ("ou", "tab:red")):
                at, tc = _mean_curve(records, name, drive)
                if at is None:
                    continue
                ax.plot(at, tc.mean(axis=0), style, color=colour, lw=1.2,
                        label=f"{role}, {'q' if drive == 'const' else 'Q(t)'} ({len(tc)})")
        ax.axhline(2.0, color="grey", lw=0.6)
        ax.set_title(f"({panel}) {speed} worms, phi/alpha = "
                     f"{CASES[f'{speed}_tangling'].phi_over_alpha:g}", fontsize=8)
        ax.set_xlabel("alpha t")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=6)
    axes[0][0].set_ylabel("T_c (r = 1.25 h, vertex)")
    paths.append(save_figure(fig, img_dir / f"{stem}_tc.png", 90))
    return paths


def budget_text(records) -> str:
    if not records:
        return "no runs"
    wall = sum(r["result"]["wall_s"] for r in records)
    cpu = sum(r["result"]["cpu_s"] for r in records)
    loads = [r["load"][0] for r in records]
    started = min(r["started"] for r in records)
    finished = max(r["finished"] for r in records)
    commits = sorted({r["commit"] for r in records})
    return (f"{len(records)} runs, {wall / 60:.1f} min wall ({cpu / 60:.1f} min CPU) of stepping and "
            f"topology, {started} to {finished} UTC, host {records[0]['host']} "
            f"({records[0]['machine']}, {records[0]['cpus']} cores), 1-min load at the end of "
            f"each run {min(loads):.1f}-{max(loads):.1f}, commit {', '.join(commits)}")


def report(records, out: Path, img_dir: Path | None = None, quiet: bool = False) -> dict:
    rows = summarise(records, records[0]["config"]["fidelity"] if records else "paper")
    text = table_text(rows)
    summary = {"rows": rows, "budget": budget_text(records)}
    write_atomic(out / "summary.json", json.dumps(summary, indent=1, default=float))
    write_atomic(out / "table.md", text + "\n")
    if img_dir is not None and records:
        summary["plots"] = [str(p) for p in plots(records, img_dir)]
    if not quiet:
        print(text)
        print(summary["budget"])
    return summary


def add_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--seeds", nargs="+", default=None,
                    help="seeds, e.g. 0..3 or 0 1 2 (default 0..3; --quick: 0)")
    ap.add_argument("--cases", nargs="+", default=None, choices=sorted(CASES),
                    help="cases (default all four)")
    ap.add_argument("--alpha-t", type=float, default=None, dest="alpha_t",
                    help="run length in alpha t (default 300: eq. 18; --quick: 20)")
    ap.add_argument("--fidelity", default="paper")
    ap.add_argument("--quick", action="store_true", help="seed 0, alpha t = 20")
    ap.add_argument("--out", default=str(DEFAULT_OUT))
    ap.add_argument("--report-only", action="store_true", dest="report_only")
    ap.add_argument("--plots", default=None, help="folder for the PNGs (default OUT/img)")
    ap.add_argument("--no-progress", action="store_true", dest="no_progress")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_arguments(ap)
    args = ap.parse_args(argv)
    seeds = parse_seeds(args.seeds or (["0"] if args.quick else ["0..3"]))
    alpha_t = args.alpha_t if args.alpha_t is not None else (20.0 if args.quick else 300.0)
    if not alpha_t > SPEED_START:
        raise ValueError(f"alpha_t must be > {SPEED_START:g} (speeds are taken from alpha t = "
                         f"{SPEED_START:g}), got {alpha_t:g}")
    cases = args.cases or list(CASES)
    out = Path(args.out)
    configs = plan(cases, DRIVES, seeds, alpha_t, args.fidelity)
    if args.report_only:
        records = [r for r in (load_run(out, c) for c in configs) if r is not None]
    else:
        records = run_all(configs, out, progress=not args.no_progress)
    report(records, out, Path(args.plots) if args.plots else out / "img")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
