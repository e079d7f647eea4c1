"""The speed/accuracy trade of the simulator, measured: each knob against a converged reference.

    python -m benchmarks.speed_accuracy --seeds 0..7            # run (resumable), then report
    python -m benchmarks.speed_accuracy --rows reference paper lagged --seeds 0 1
    python -m benchmarks.speed_accuracy --report-only           # tables and plot from the cache
    wormenv bench fidelity --quick                              # the same tool, a small budget

Every row is the ``paper`` fidelity with a few fields changed (`ROWS`), so the rows follow the
preset wherever its model goes. Two kinds of rows are kept apart:

- **numerical knobs** (dt factor, edges per worm with the initial condition resampled, the
  velocity solver, the noise distribution): the same model, so their distance from the
  reference is a numerical error;
- **model knobs** (contact model, end rule, twist, vertex contact, walls, friction, bending
  form): another model, so their distance is a model difference, not an error.

The **reference** is the paper's model converged: ``paper`` at dt / 2. The convergence table
compares it with dt / 4 and twice the edges (and each change alone); their distance should be
within the sampling error.

Measures of each (row, seed), on the reference scene (paper-slow, ``8_worms``, gamma = 2, the
40 000-step run of ``benchmarks.validate_reference``, frames every 200 paper steps = 75 ms):

- CPU and wall seconds of stepping per simulated second (CPU time is the one that survives a
  shared machine's load; both are kept);
- the mean head speed from frame-to-frame head displacements (as the reference README);
- T_c(t) at r = 1.25 h; a row's error is the time mean of |<T_c>(t) - <T_c>_ref(t)|, the means
  over seeds, next to the sampling floor: the time mean of the standard error of that
  difference, sqrt(s_row^2 / n_row + s_ref^2 / n_ref);
- pass-through events: a pair's Lk jumping by more than 0.5 between checks 10 paper steps
  (3.7 ms) apart (as ``benchmarks.pass_through``), per worm per simulated second;
- steps retried in substeps, and runs that raised `SimulationUnstable`.

Per row, once: the energy drift of the noise-free relaxation (one worm bent into 1.5 turns,
pressed into the floor and the wall, drive and noise off, as
tests/sim/test_simulator.py::test_total_energy_never_rises_without_noise_and_drive, for
0.1 s at the row's dt): the sum of the step-to-step rises of the total energy over its start.

Verdicts (the costliest part, after everything else): 30 worms at gamma = 0.125 and 1, T_c^e
over alpha t > 200 from runs to alpha t = 300, the shortest that
`wormenv.topology.equilibrium_contact_link` accepts (``benchmarks.verdict_sim``).

Resumable: each (row, seed[, gamma]) result is one JSON file in ``OUT/results/``, named by a
hash of everything that determines it (the resolved Fidelity, the scene, the run's length, the
seed, and a digest of the simulator's and topology's sources), written atomically when it is
done. An interrupted run continues where it stopped; more seeds or rows add to the same folder.
The report reads the results of the current code digest (or, if there are none, of the newest
digest present, and says so).

A dt beyond the stability bound (`wormenv.sim.integrator.stability_bound`) was refused by the
simulator until the adaptive step control, which takes it in pieces (`wormenv.sim.adaptive`);
the rows marked ``beyond bound`` lift that refusal where it still exists (a no-op since), and a
row the simulator refuses is reported ``refused``.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import platform
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from wormenv.sim.fidelity import FIDELITY_PRESETS

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_OUT = ROOT / "out" / "speed_accuracy"
#: bump when a measure's definition changes (invalidates the cache)
MEASURE_VERSION = 1

# the reference scene: benchmarks.validate_reference's run
SCENE_IC, SCENE_GAMMA = "8_worms", 2.0
STEPS = 40_000                 # paper-slow steps of 0.373 ms (alpha t = 126)
FRAME_STEPS = 200              # T_c and head speed every 200 paper steps (75 ms)
LK_STEPS = 10                  # pass-through check every 10 paper steps (3.7 ms)
RELAX_TIME = 0.1               # s, the noise-free relaxation
VERDICT_IC, VERDICT_GAMMAS = "30_worms", (0.125, 1.0)
TANGLED = 2.0                  # T* (eq. 18: tangled if T_c^e > 2)

# sources whose change changes a result
CODE_PATHS = ("wormenv/sim", "wormenv/topology", "wormenv/params.py", "wormenv/geometry.py")


@dataclass(frozen=True)
class Row:
    """One setting: ``base`` preset with ``changes`` to its Fidelity (and to the Scene)."""

    name: str
    group: str                 # reference | numerical | model | candidate
    changes: dict = field(default_factory=dict)
    scene: dict = field(default_factory=dict)
    base: str = "paper"
    beyond_bound: bool = False  # lift the simulator's dt check
    priority: int = 1
    verdict_priority: int = 9  # order of the 30-worm verdict runs (lower first; 9: none by default)
    note: str = ""

    def fidelity(self):
        from wormenv.sim.fidelity import as_fidelity
        return as_fidelity(self.base).replace(**self.changes, name=self.name)

    def describe(self) -> str:
        parts = [f"{k}={v}" for k, v in self.changes.items()]
        parts += [f"scene.{k}={v}" for k, v in self.scene.items()]
        text = self.base + (" + " + ", ".join(parts) if parts else "")
        return text + (" (beyond the dt bound)" if self.beyond_bound else "")


# The stability bound (integrator.stability_bound) is set by the contact stiffness of the
# ``paper`` model: dt_factor <= 1.1 at 41 edges, ~0.9 at 20 edges (the contact stiffness of a
# link pair grows like l0^2, its mass like l0), <= 0.6 with segment contact, <= 0.75 with
# vertex contact. Rows that would exceed it run at dt / 2 (a model row is compared with the
# reference at dt / 2 anyway).
# model rows flip what the paper preset has, so they stay differences when the preset changes
_PAPER = FIDELITY_PRESETS["paper"]
_OTHER_WALLS = "soft" if getattr(_PAPER, "walls", "soft") == "projection" else "projection"

_IMPLICIT = {"stiff_terms": "linear-implicit", "walls": "soft", "solver_tol": 1e-4}

ROWS = [
    Row("reference", "reference", {"dt_factor": 0.5}, priority=0, verdict_priority=3,
        note="paper at dt / 2: the reference"),
    Row("dt/4, 82 edges", "reference", {"dt_factor": 0.25, "n_edges": 82}, priority=0,
        note="the convergence check: dt / 4 and twice the edges"),
    Row("paper", "numerical", {}, priority=0, verdict_priority=0),
    Row("dt x0.25", "numerical", {"dt_factor": 0.25}, priority=1),
    Row("dt x1.1", "numerical", {"dt_factor": 1.1}, priority=1, note="largest dt below the bound"),
    Row("dt x2", "numerical", {"dt_factor": 2.0}, priority=1, note="refused: beyond the bound"),
    Row("dt x2 beyond bound", "numerical", {"dt_factor": 2.0}, beyond_bound=True, priority=3),
    Row("20 edges, dt/2", "numerical", {"n_edges": 20, "dt_factor": 0.5}, priority=1),
    Row("62 edges, dt/2", "numerical", {"n_edges": 62, "dt_factor": 0.5}, priority=1),
    Row("20 edges, dt x0.85", "numerical", {"n_edges": 20, "dt_factor": 0.85}, priority=1),
    Row("82 edges, dt/2", "numerical", {"n_edges": 82, "dt_factor": 0.5}, priority=1,
        note="self-contact skipped within 2 h_eff of arc length (|i - j| <= 2 here)"),
    Row("lagged", "numerical", {"integrator": "implicit-lagged"}, priority=1),
    Row("uniform noise", "numerical", {"noise_distribution": "uniform"}, priority=1),
    Row("sweeps 1", "numerical", {"integrator": "implicit-sweeps", "sweeps": 1}, priority=3),
    Row("sweeps 4", "numerical", {"integrator": "implicit-sweeps", "sweeps": 4}, priority=3),
    Row("CG 1e-4", "numerical", {"solver_tol": 1e-4}, priority=3),
    Row("CG 1e-6", "numerical", {"solver_tol": 1e-6}, priority=3),
    Row("CG 1e-10", "numerical", {"solver_tol": 1e-10}, priority=3),
    Row("lagged + uniform", "candidate", {"integrator": "implicit-lagged",
                                          "noise_distribution": "uniform"},
        priority=1, verdict_priority=1),
    Row("20 edges x0.85 + lagged + uniform", "candidate",
        {"n_edges": 20, "dt_factor": 0.85, "integrator": "implicit-lagged",
         "noise_distribution": "uniform"}, priority=1, verdict_priority=1),
    Row("20 edges x2 + lagged + uniform", "candidate",
        {"n_edges": 20, "dt_factor": 2.0, "integrator": "implicit-lagged",
         "noise_distribution": "uniform"}, beyond_bound=True, priority=3, verdict_priority=2),
    Row("fast preset", "candidate", {}, base="fast", priority=3, verdict_priority=2),
    # the stiff terms linearly implicit (Fidelity.stiff_terms): whole steps of 2-8 dt; with
    # soft walls, whose stiffness is in the solve (the projection is not), and the CG to 1e-4
    Row("implicit x2 + soft walls", "candidate", _IMPLICIT | {"dt_factor": 2.0}, priority=1,
        verdict_priority=2),
    Row("implicit x4 + soft walls", "candidate", _IMPLICIT | {"dt_factor": 4.0}, priority=1,
        verdict_priority=1),
    Row("implicit x8 + soft walls", "candidate", _IMPLICIT | {"dt_factor": 8.0}, priority=3),
    Row("fast + implicit x4", "candidate", _IMPLICIT | {"dt_factor": 4.0}, base="fast",
        priority=3, verdict_priority=2),
    Row("segment contact, dt/2", "model", {"contact_model": "segment", "dt_factor": 0.5},
        priority=2),
    Row("no link contact", "model", {"contact_model": "none"}, priority=2),
    Row("end rule split", "model", {"end_force": "split"}, priority=2),
    Row(f"twist {'off' if _PAPER.twist else 'on'}", "model", {"twist": not _PAPER.twist},
        priority=2),
    Row("vertex contact, dt/2", "model", {"vertex_contact": True, "dt_factor": 0.5}, priority=2),
    Row(f"{_OTHER_WALLS} walls", "model", {"walls": _OTHER_WALLS}, priority=2),
    # the projection with the outward velocity taken away (boundaries.stop_at_walls)
    Row("inelastic projection walls", "model", {"walls": "projection-inelastic"}, priority=2,
        verdict_priority=4),
    Row("no friction", "model", {"friction": False}, priority=2),
    Row("curvature bending", "model", {"bending": "curvature"}, priority=2),
]
ROW_BY_NAME = {r.name: r for r in ROWS}
REFERENCE, PAPER = "reference", "paper"
CONVERGENCE = ("reference", "dt/4, 82 edges", "dt x0.25", "82 edges, dt/2")
FINEST = "dt/4, 82 edges"
LAST = 4                       # rows of this priority run after the verdicts

CSV_COLUMNS = (
    "row", "group", "setting", "status", "seeds", "cpu_per_sim_s", "wall_per_sim_s",
    "speedup_vs_paper", "head_speed", "head_speed_se", "tc_end", "tc_end_se", "dtc_mean_abs",
    "dtc_floor", "pass_through_per_worm_s", "substepped_steps", "unstable_runs",
    "energy_rise", "tce_gamma_0.125", "tce_gamma_1", "verdict_seeds", "verdicts")


# ------------------------------------------------------------------------ keys and the cache
def code_digest() -> str:
    """sha1 over the sources a result depends on (CODE_PATHS), 12 hex digits."""
    h = hashlib.sha1()
    for rel in CODE_PATHS:
        path = ROOT / rel
        files = sorted(path.rglob("*.py")) if path.is_dir() else [path]
        for f in files:
            h.update(str(f.relative_to(ROOT)).encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:12]


def task_config(row: Row, kind: str, seed, digest: str, steps: int, gamma=None) -> dict:
    from wormenv.sim.boundaries import Scene
    return {"kind": kind, "fidelity": row.fidelity().replace(name="row").to_dict(),
            "scene": Scene(**row.scene).to_dict(), "beyond_bound": row.beyond_bound,
            "seed": seed, "steps": steps if kind == "trade" else None, "gamma": gamma,
            "code": digest, "measure_version": MEASURE_VERSION}


def task_key(config: dict) -> str:
    return hashlib.sha1(json.dumps(config, sort_keys=True).encode()).hexdigest()[:16]


def write_atomic(path: Path, data: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    tmp.write_text(json.dumps(data, indent=1, sort_keys=True))
    os.replace(tmp, path)


# ------------------------------------------------------------------------ the runs
@contextmanager
def dt_check(lifted: bool):
    """With ``lifted``, Batch's refusal of a dt beyond the stability bound is turned off (the
    bound is still computed); everything else about the start is checked as usual."""
    if not lifted:
        yield
        return
    import wormenv.sim.batch as batch
    original = batch.check_model

    def lenient(params, fidelity, scene, C):
        try:
            return original(params, fidelity, scene, C)
        except ValueError as exc:
            if "stability bound" not in str(exc):
                raise
            return batch.it.stability_bound(
                params.worm, C.wall_stiffness if C.wall_mode == 1 else 0.0, C.vertex_on,
                contact_model=fidelity.contact_model)

    batch.check_model = lenient
    try:
        yield
    finally:
        batch.check_model = original


def _pairs_lk(positions: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """Lk of worm pairs ``pairs`` (P, 2) of one (N, n, 3) frame (the topology kernel)."""
    from wormenv.topology.curves import pack_curves
    from wormenv.topology.linking import _link_pairs
    flat, offsets = pack_curves("positions", positions)
    out = np.empty(pairs.shape[0])
    _link_pairs(flat, offsets, pairs, out)
    return out


def trade_run(row: Row, seed: int, steps: int) -> dict:
    """One seed of the reference scene at the row's setting: the measures of the docstring."""
    from wormenv.errors import SimulationUnstable
    from wormenv.params import preset
    from wormenv.sim import Scene, Simulator
    from wormenv.topology import tangle_stats

    params = preset("paper-slow", drive__gamma=SCENE_GAMMA)
    with dt_check(row.beyond_bound):
        sim = Simulator.from_preset("paper-slow", ic=SCENE_IC, gamma=SCENE_GAMMA, seed=seed,
                                    fidelity=row.fidelity(), scene=Scene(**row.scene))
    ratio = params.dt / sim.dt
    n_total = max(1, int(round(steps * ratio)))
    lk_every = max(1, int(round(LK_STEPS * ratio)))
    per_frame = max(1, int(round(FRAME_STEPS / LK_STEPS)))
    r = sim.params.worm.link_contact_radius
    n = sim.n_worms
    pairs = np.ascontiguousarray(np.stack(np.triu_indices(n, 1), axis=1), dtype=np.int64)

    times, tc, heads = [], [], []

    def frame(x):
        times.append(sim.time)
        tc.append(float(tangle_stats(x, r).total_contact_link))
        heads.append(x[:, -1].copy())

    x = sim.positions
    frame(x)
    lk = _pairs_lk(x, pairs)
    events, checks, done, cpu, wall = 0, 0, 0, 0.0, 0.0
    status, message = "ok", ""
    try:
        while done < n_total:
            k = min(lk_every, n_total - done)
            c0, w0 = time.process_time(), time.perf_counter()
            sim.step(k)
            cpu += time.process_time() - c0
            wall += time.perf_counter() - w0
            done += k
            checks += 1
            x = sim.positions
            new = _pairs_lk(x, pairs)
            events += int(np.count_nonzero(np.abs(new - lk) > 0.5))
            lk = new
            if checks % per_frame == 0 or done == n_total:
                frame(x)
    except SimulationUnstable as exc:
        status, message = "unstable", str(exc)[:300]
    heads_a = np.array(heads)
    t = np.array(times)
    speed = (float(np.mean(np.linalg.norm(np.diff(heads_a, axis=0), axis=-1)
                           / np.diff(t)[:, None])) if len(t) > 1 else float("nan"))
    sim_time = done * sim.dt
    return {"status": status, "message": message, "dt": sim.dt, "dt_bound": sim.dt_bound,
            "n_vertices": sim.n_vertices, "n_worms": n, "steps_done": done,
            "steps_asked": n_total, "sim_time": sim_time, "cpu_s": cpu, "wall_s": wall,
            "head_speed": speed, "times": t.tolist(), "T_c": tc,
            "pass_through": events, "lk_checks": checks, "substepped": sim.substepped}


def relax_run(row: Row) -> dict:
    """The noise-free relaxation: energy rises (nJ, relative to the start) at the row's dt."""
    from wormenv.params import preset
    from wormenv.sim import Scene, Simulator

    params = preset("paper-slow", drive__force=0.0, drive__force_noise=0.0)
    worm = params.worm
    angle = 1.5 * np.pi                    # an arc turning through 1.5 pi, at rest length
    radius = worm.length / angle
    phi = np.linspace(-angle / 2, angle / 2, worm.n_vertices)
    radius *= worm.edge_length / (2 * radius * np.sin(angle / (2 * worm.n_edges)))
    x0 = np.zeros((1, worm.n_vertices, 3))
    x0[0, :, 0] = radius * np.sin(phi)
    x0[0, :, 1] = radius * np.cos(phi)
    x0[0, :, 2] = 0.48                     # slightly into the floor
    x0[0, :, 0] += 13.0 - x0[0, :, 0].max() + 0.04     # and past the wall at r = 13
    fid = row.fidelity().replace(noise=False)
    with dt_check(row.beyond_bound):
        sim = Simulator(params, x0, scene=Scene("dish", dish_radius=13.0, **row.scene),
                        fidelity=fid, seed=0)
    n = max(1, int(round(RELAX_TIME / sim.dt)))
    energies = [sim.energy()["total"]]
    status = "ok"
    from wormenv.errors import SimulationUnstable
    try:
        for _ in range(n):
            sim.step()
            energies.append(sim.energy()["total"])
    except SimulationUnstable:
        status = "unstable"
    e = np.array(energies)
    rises = np.clip(np.diff(e), 0.0, None)
    return {"status": status, "steps": len(e) - 1, "E0": float(e[0]), "E_end": float(e[-1]),
            "rise_sum": float(rises.sum() / e[0]), "rise_max": float(rises.max(initial=0.0) / e[0])}


def verdict_run(row: Row, gamma: float, seed: int) -> dict:
    """T_c^e (alpha t > 200 of a run to alpha t = 300), T_f(200), head speed: 30 worms."""
    from benchmarks.verdict_sim import t_c_equilibrium
    from wormenv.errors import SimulationUnstable
    from wormenv.sim import Scene

    c0 = time.process_time()
    try:
        with dt_check(row.beyond_bound):
            tce, tf, v, wall = t_c_equilibrium(row.fidelity(), gamma, seed, ic=VERDICT_IC,
                                               scene=Scene(**row.scene))
    except SimulationUnstable as exc:
        return {"status": "unstable", "message": str(exc)[:300],
                "cpu_s": time.process_time() - c0}
    return {"status": "ok", "T_c_e": tce, "T_f_200": tf, "head_speed": v, "wall_s": wall,
            "cpu_s": time.process_time() - c0}


# ------------------------------------------------------------------------ planning and running
def parse_seeds(items) -> list[int]:
    """``0..7``, ``0 1 2`` or ``0,1,2`` to a sorted list of seeds."""
    seeds = set()
    for item in items:
        for part in str(item).split(","):
            part = part.strip()
            if not part:
                continue
            if ".." in part:
                lo, hi = part.split("..")
                seeds.update(range(int(lo), int(hi) + 1))
            else:
                seeds.add(int(part))
    if not seeds or min(seeds) < 0:
        raise ValueError(f"seeds must be non-negative integers (e.g. 0..7), got {items!r}")
    return sorted(seeds)


def select_rows(names) -> list[Row]:
    if not names:
        return list(ROWS)
    rows = []
    groups = {r.group for r in ROWS}
    for name in names:
        if name in ROW_BY_NAME:
            rows.append(ROW_BY_NAME[name])
        elif name in groups:
            rows.extend(r for r in ROWS if r.group == name)
        else:
            raise ValueError(f"rows must be row names or groups {sorted(groups)}; "
                             f"rows: {[r.name for r in ROWS]}; got {name!r}")
    return list({r.name: r for r in rows}.values())


def refused(row: Row) -> str | None:
    """The ValueError message if the simulator refuses the row's setting, else None."""
    from wormenv.sim import Scene, Simulator
    try:
        with dt_check(row.beyond_bound):
            Simulator.from_preset("paper-slow", ic=SCENE_IC, gamma=SCENE_GAMMA, seed=0,
                                  fidelity=row.fidelity(), scene=Scene(**row.scene))
    except ValueError as exc:
        return str(exc)
    return None


def plan(rows, seeds, steps, digest, verdicts, verdict_seeds, verdict_rows=None):
    """(sort key, kind, row, seed, gamma, config) for every task, cheapest-first by priority:
    by row priority, then seeds in blocks of four, then the row order; verdicts last, then the
    rows of priority `LAST` and above."""
    tasks = []
    for i, row in enumerate(rows):
        rank = row.priority if row.priority < LAST else 1000 + row.priority   # after verdicts
        tasks.append(((rank, -1, i), "relax", row, None, None,
                      task_config(row, "relax", None, digest, steps)))
        for seed in seeds:
            tasks.append(((rank, seed // 4, i, seed), "trade", row, seed, None,
                          task_config(row, "trade", seed, digest, steps)))
    if verdicts:
        vrows = verdict_rows if verdict_rows is not None else [
            r for r in rows if r.verdict_priority < 9]
        for i, row in enumerate(vrows):
            for seed in verdict_seeds:
                for gamma in VERDICT_GAMMAS:
                    tasks.append(((100 + seed, row.verdict_priority, i, gamma), "verdict", row,
                                  seed, gamma, task_config(row, "verdict", seed, digest, None,
                                                           gamma)))
    tasks.sort(key=lambda t: t[0])
    return tasks


def run_tasks(tasks, out: Path, progress=True) -> int:
    from tqdm import tqdm

    results = out / "results"
    todo = [t for t in tasks if not (results / f"{task_key(t[5])}.json").is_file()]
    refusals = {}
    bar = tqdm(total=len(todo), unit="run", desc="speed_accuracy", disable=not progress,
               dynamic_ncols=True)
    done = 0
    for _, kind, row, seed, gamma, config in todo:
        bar.set_postfix_str(f"{kind} {row.name} seed {seed}" + (f" gamma {gamma}" if gamma else ""))
        if row.name not in refusals:
            refusals[row.name] = refused(row)
        start = datetime.now(timezone.utc).isoformat(timespec="seconds")
        if refusals[row.name]:
            result = {"status": "refused", "message": refusals[row.name]}
        elif kind == "trade":
            result = trade_run(row, seed, config["steps"])
        elif kind == "relax":
            result = relax_run(row)
        else:
            result = verdict_run(row, gamma, seed)
        record = {"config": config, "row": row.name, "group": row.group, "kind": kind,
                  "seed": seed, "gamma": gamma, "result": result, "started": start,
                  "finished": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                  "host": platform.node(), "load": os.getloadavg()}
        write_atomic(results / f"{task_key(config)}.json", record)
        done += 1
        bar.update(1)
    bar.close()
    return done


# ------------------------------------------------------------------------ the report
def load_records(out: Path, digest: str):
    """Records of ``digest``; if there are none, those of the newest digest present."""
    records = []
    for f in sorted((out / "results").glob("*.json")):
        try:
            records.append(json.loads(f.read_text()))
        except (OSError, json.JSONDecodeError):
            continue
    mine = [r for r in records if r["config"]["code"] == digest]
    if mine or not records:
        return mine, digest
    newest = max(records, key=lambda r: r["finished"])["config"]["code"]
    return [r for r in records if r["config"]["code"] == newest], newest


def _mean_se(values):
    a = np.asarray([v for v in values if v is not None and np.isfinite(v)], dtype=float)
    if a.size == 0:
        return float("nan"), float("nan")
    return float(a.mean()), float(a.std(ddof=1) / math.sqrt(a.size)) if a.size > 1 else float("nan")


def curves(records, grid):
    """(S, F) T_c of the stable runs interpolated onto the time grid."""
    rows = [np.interp(grid, r["result"]["times"], r["result"]["T_c"]) for r in records]
    return np.array(rows) if rows else np.empty((0, grid.size))


def curve_distance(a: np.ndarray, b: np.ndarray):
    """(time mean of |mean_a - mean_b|, time mean of the standard error of that difference)."""
    if len(a) == 0 or len(b) == 0:
        return float("nan"), float("nan")
    d = float(np.mean(np.abs(a.mean(0) - b.mean(0))))
    va = a.var(0, ddof=1) / len(a) if len(a) > 1 else np.full(a.shape[1], np.nan)
    vb = b.var(0, ddof=1) / len(b) if len(b) > 1 else np.full(b.shape[1], np.nan)
    return d, float(np.mean(np.sqrt(va + vb)))


def summarise(records, seeds=None, steps=STEPS, digest=None):
    """One dict per row (CSV_COLUMNS), in ROWS order, plus the T_c curves by row.

    Records are matched to rows by name; with ``digest`` (the current code) a record must also
    have the config the row has now (a row whose definition changed is measured again)."""
    from wormenv.params import preset
    by = {}
    for rec in records:
        row = ROW_BY_NAME.get(rec["row"])
        if row is None:
            continue
        if rec["kind"] == "trade" and rec["config"]["steps"] != steps:
            continue
        if seeds is not None and rec["kind"] == "trade" and rec["seed"] not in seeds:
            continue
        if digest is not None and rec["config"] != task_config(
                row, rec["kind"], rec["seed"], digest, rec["config"]["steps"], rec["gamma"]):
            continue
        by.setdefault(rec["row"], {}).setdefault(rec["kind"], []).append(rec)
    grid = np.arange(0, steps + 1, FRAME_STEPS) * preset("paper-slow").dt
    ok = {name: [r for r in kinds.get("trade", []) if r["result"]["status"] == "ok"]
          for name, kinds in by.items()}
    ref = curves(ok.get(REFERENCE, []), grid)
    cpu_rate = {}
    for name in by:
        runs = [r["result"] for r in by[name].get("trade", []) if r["result"].get("sim_time")]
        if runs:
            cpu_rate[name] = sum(r["cpu_s"] for r in runs) / sum(r["sim_time"] for r in runs)
    table = []
    for row in ROWS:
        if row.name not in by:
            continue
        kinds = by[row.name]
        trades = kinds.get("trade", [])
        good = ok[row.name]
        res = [r["result"] for r in trades]
        status = "ok"
        if not res:
            status = "not measured"
        elif all(r["status"] == "refused" for r in res):
            status = "refused"
        elif any(r["status"] == "unstable" for r in res):
            status = f"unstable in {sum(r['status'] == 'unstable' for r in res)} of {len(res)}"
        timed = [r for r in res if r.get("sim_time")]
        sim_t = sum(r["sim_time"] for r in timed)
        v, v_se = _mean_se([r["result"]["head_speed"] for r in good])
        ends = [r["result"]["T_c"][-1] for r in good]
        tce, tce_se = _mean_se(ends)
        mine = curves(good, grid)
        d, floor = curve_distance(mine, ref) if row.name != REFERENCE else (0.0, float("nan"))
        if row.name == REFERENCE and len(ref) > 1:         # its own standard error
            floor = float(np.mean(np.sqrt(ref.var(0, ddof=1) / len(ref))))
        worm_s = sum(g["result"]["n_worms"] * g["result"]["sim_time"] for g in good)
        events = sum(r["result"]["pass_through"] for r in good)
        relax = [r["result"] for r in kinds.get("relax", [])]
        verdicts = {g: [r["result"] for r in kinds.get("verdict", []) if r["gamma"] == g]
                    for g in VERDICT_GAMMAS}
        tce_g = {g: _mean_se([x["T_c_e"] for x in verdicts[g] if x["status"] == "ok"])[0]
                 for g in VERDICT_GAMMAS}
        vseeds = sorted({r["seed"] for r in kinds.get("verdict", [])})
        words = []
        for g in VERDICT_GAMMAS:
            vals = [x["T_c_e"] for x in verdicts[g] if x["status"] == "ok"]
            bad = sum(x["status"] != "ok" for x in verdicts[g])
            if vals:
                words.append(f"gamma {g:g}: " + ("tangled" if np.mean(vals) > TANGLED
                                                  else "untangled")
                             + (f" ({bad} unstable)" if bad else ""))
            elif bad:
                words.append(f"gamma {g:g}: {verdicts[g][0]['status']}")
        table.append({
            "row": row.name, "group": row.group, "setting": row.describe(), "status": status,
            "seeds": len(good), "cpu_per_sim_s": (sum(r["cpu_s"] for r in timed) / sim_t
                                                  if sim_t else float("nan")),
            "wall_per_sim_s": sum(r["wall_s"] for r in timed) / sim_t if sim_t else float("nan"),
            "speedup_vs_paper": (cpu_rate[PAPER] / cpu_rate[row.name]
                                 if PAPER in cpu_rate and row.name in cpu_rate else float("nan")),
            "head_speed": v, "head_speed_se": v_se, "tc_end": tce, "tc_end_se": tce_se,
            "dtc_mean_abs": d if len(mine) else float("nan"), "dtc_floor": floor,
            "pass_through_per_worm_s": events / worm_s if worm_s else float("nan"),
            "substepped_steps": sum(r.get("substepped", 0) for r in res),
            "unstable_runs": sum(r["status"] == "unstable" for r in res),
            "energy_rise": relax[0]["rise_sum"] if relax and relax[0].get("E0") else float("nan"),
            "tce_gamma_0.125": tce_g[0.125], "tce_gamma_1": tce_g[1.0],
            "verdict_seeds": len(vseeds), "verdicts": "; ".join(words)})
    return table, {name: curves(ok[name], grid) for name in ok}, grid


def convergence_table(curve_by_row) -> list[dict]:
    """Each convergence row against the reference and against the finest (`FINEST`)."""
    out = []
    fine = curve_by_row.get(FINEST, np.empty((0, 0)))
    ref = curve_by_row.get(REFERENCE, np.empty((0, 0)))
    for name in CONVERGENCE:
        c = curve_by_row.get(name)
        if c is None or len(c) == 0:
            continue
        out.append({"row": name, "seeds": len(c),
                    "vs_reference": curve_distance(c, ref) if name != REFERENCE else None,
                    "vs_finest": curve_distance(c, fine) if name != FINEST else None})
    return out


def _fmt(value, digits=2):
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "-"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def _sci(value):
    if value is None or not np.isfinite(value):
        return "-"
    return "0" if value == 0 else f"{value:.1e}"


def write_csv(table, path: Path) -> None:
    import csv
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=CSV_COLUMNS)
        w.writeheader()
        for row in table:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})


def markdown(table, conv, header: str) -> str:
    lines = [header, "",
             "| row | kind | seeds | CPU s / sim s | x paper | head speed mm/s | T_c end | "
             "mean \\|dT_c\\| (floor) | pass-through / worm / s | energy rise | "
             "T_c^e gamma 0.125 / 1 | status |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    missing = [r["row"] for r in table if r["status"] == "not measured"]
    for r in table:
        if r["status"] == "not measured":
            continue
        if r["status"] == "refused":
            lines.append(f"| {r['row']} | {r['group']} | - | - | - | - | - | - | - | - | - | "
                         f"refused (dt beyond the stability bound) |")
            continue
        tce = (f"{_fmt(r['tce_gamma_0.125'])} / {_fmt(r['tce_gamma_1'])} "
               f"({r['verdict_seeds']} seeds)" if r["verdict_seeds"] else "-")
        lines.append(
            f"| {r['row']} | {r['group']} | {r['seeds']} | {_fmt(r['cpu_per_sim_s'])} | "
            f"{_fmt(r['speedup_vs_paper'])} | {_fmt(r['head_speed'], 1)} +- "
            f"{_fmt(r['head_speed_se'], 1)} | {_fmt(r['tc_end'])} +- {_fmt(r['tc_end_se'])} | "
            f"{_fmt(r['dtc_mean_abs'])} ({_fmt(r['dtc_floor'])}) | "
            f"{_fmt(r['pass_through_per_worm_s'], 3)} | {_sci(r['energy_rise'])} | {tce} | "
            f"{r['status']}{'; ' + str(r['substepped_steps']) + ' substepped' if r['substepped_steps'] else ''} |")
    if missing:
        lines += ["", "Not measured yet (8-worm runs): " + ", ".join(missing) + "."]
    lines += ["", target_text(table)]
    if conv:
        lines += ["", "Convergence (mean |dT_c| over the run between seed means; in brackets the "
                  "sampling floor, the mean standard error of that difference):", "",
                  f"| row | seeds | vs reference (dt/2) | vs {FINEST} |",
                  "| --- | --- | --- | --- |"]
        for c in conv:
            a = c["vs_reference"]
            b = c["vs_finest"]
            lines.append(f"| {c['row']} | {c['seeds']} | "
                         f"{'-' if a is None else f'{_fmt(a[0])} ({_fmt(a[1])})'} | "
                         f"{'-' if b is None else f'{_fmt(b[0])} ({_fmt(b[1])})'} |")
    return "\n".join(lines) + "\n"


def target_text(table) -> str:
    """Which rows meet the issue's target: >= 10x paper per simulated second, mean |dT_c| <=
    0.2 and the paper's verdicts (rows without verdict runs cannot be named)."""
    by = {r["row"]: r for r in table}
    paper = by.get(PAPER)
    fast_enough = [r for r in table if r["group"] != "model"
                   and np.isfinite(r["speedup_vs_paper"]) and r["speedup_vs_paper"] >= 10]
    close = [r for r in fast_enough if np.isfinite(r["dtc_mean_abs"]) and r["dtc_mean_abs"] <= 0.2]
    same = [r for r in close if paper and paper["verdicts"] and r["verdicts"] == paper["verdicts"]]
    best = max((r for r in table if r["group"] != "model" and np.isfinite(r["speedup_vs_paper"])
                and r["status"] == "ok"), key=lambda r: r["speedup_vs_paper"], default=None)
    text = (f"Target (>= 10x paper, mean |dT_c| <= 0.2, the paper's verdicts): "
            f"{len(fast_enough)} rows >= 10x, {len(close)} of them within 0.2, "
            f"{len(same)} with the paper's verdicts"
            + (f" ({', '.join(r['row'] for r in same)})" if same else "") + ".")
    if best is not None:
        text += (f" Fastest stable row: {best['row']}, x{best['speedup_vs_paper']:.2f}, "
                 f"mean |dT_c| {_fmt(best['dtc_mean_abs'])}.")
    return text


def pareto_plot(table, path: Path, title: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 5), dpi=110)
    style = {"reference": ("k", "*"), "numerical": ("C0", "o"), "candidate": ("C2", "s"),
             "model": ("C3", "^")}
    floors, plotted = [], 0
    for r in table:
        x, y = r["cpu_per_sim_s"], r["dtc_mean_abs"]
        if not (np.isfinite(x) and np.isfinite(y)):
            continue
        plotted += 1
        c, m = style.get(r["group"], ("0.5", "x"))
        ax.scatter(x, y, color=c, marker=m, s=40, zorder=3)
        if np.isfinite(r["dtc_floor"]):     # the sampling floor of the row's error
            ax.errorbar(x, y, yerr=r["dtc_floor"], color=c, alpha=0.25, lw=1, capsize=0)
        ax.annotate(r["row"], (x, y), fontsize=6.5, xytext=(3, 3), textcoords="offset points")
        if np.isfinite(r["dtc_floor"]):
            floors.append(r["dtc_floor"])
    for g, (c, m) in style.items():
        ax.scatter([], [], color=c, marker=m, label=g + (" (model difference)" if g == "model"
                                                           else ""))
    ax.axhline(0.2, color="0.4", ls="--", lw=0.8, label="target 0.2")
    if floors:
        ax.axhline(float(np.median(floors)), color="0.6", ls=":", lw=0.8,
                   label="sampling floor (median)")
    if plotted:                      # an empty cache gives an empty plot, not a log-scale error
        ax.set_xscale("log")
    ax.set_xlabel("CPU seconds per simulated second (8 worms)")
    ax.set_ylabel("mean |T_c(t) - T_c,ref(t)| (seed means; bars: sampling floor)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)


def report(out: Path, digest: str, seeds=None, steps=STEPS, quiet=False, code=None) -> dict:
    """Write OUT/speed_accuracy.csv, .md and _pareto.png from the cached results (of the code
    digest ``code`` if given)."""
    records, used = load_records(out, code or digest)
    table, curve_by_row, _ = summarise(records, seeds, steps, digest if used == digest else None)
    conv = convergence_table(curve_by_row)
    loads = [r["load"][0] for r in records if r.get("load")]
    when = sorted(r["finished"] for r in records)
    header = (f"Code digest {used}{' (not the current code)' if used != digest else ''}; "
              f"{len(records)} results, {when[0] if when else '-'} to {when[-1] if when else '-'}"
              f" UTC; host {platform.node()}, {os.cpu_count()} cores, load average "
              f"{min(loads) if loads else 0:.1f}-{max(loads) if loads else 0:.1f}; "
              f"{steps} paper-slow steps of 8 worms at gamma = 2 per seed; stepping CPU "
              f"{sum(r['result'].get('cpu_s', 0.0) for r in records):.0f} s in all.")
    out.mkdir(parents=True, exist_ok=True)
    paths = {"csv": out / "speed_accuracy.csv", "md": out / "speed_accuracy.md",
             "png": out / "speed_accuracy_pareto.png"}
    write_csv(table, paths["csv"])
    paths["md"].write_text(markdown(table, conv, header))
    pareto_plot(table, paths["png"], f"speed against error, {len(records)} results, "
                                     f"load {min(loads) if loads else 0:.0f}-"
                                     f"{max(loads) if loads else 0:.0f}")
    if not quiet:
        print(paths["md"].read_text())
        print("wrote", *paths.values())
    return {"table": table, "convergence": conv, "paths": paths, "digest": used}


# ------------------------------------------------------------------------ command line
def add_arguments(ap: argparse.ArgumentParser) -> None:
    ap.add_argument("--out", default=str(DEFAULT_OUT),
                    help=f"results folder, the cache of runs (default {DEFAULT_OUT})")
    ap.add_argument("--rows", nargs="+", default=None,
                    help="row names or groups (reference, numerical, candidate, model); default all")
    ap.add_argument("--seeds", nargs="+", default=None,
                    help="seeds of the 8-worm runs, e.g. 0..7 or 0 1 2 (default 0..7; "
                         "--quick: 0 1); the report uses every seed in the cache")
    ap.add_argument("--steps", type=int, default=None,
                    help=f"paper-slow steps per 8-worm run (default {STEPS}; --quick: 2000)")
    ap.add_argument("--verdicts", action=argparse.BooleanOptionalAction, default=None,
                    help="the 30-worm verdict runs (alpha t = 300; the costliest; default on, "
                         "off with --quick)")
    ap.add_argument("--verdict-seeds", nargs="+", default=["0..1"], dest="verdict_seeds",
                    help="seeds of the verdict runs (default 0..1)")
    ap.add_argument("--verdict-rows", nargs="+", default=None, dest="verdict_rows",
                    help="rows that get verdict runs (default: those marked in ROWS)")
    ap.add_argument("--quick", action="store_true",
                    help="a small budget: 2 seeds, 2000 steps, rows paper and lagged, no verdicts")
    ap.add_argument("--report-only", action="store_true", dest="report_only",
                    help="no runs: write the CSV, Markdown and plot from the cache")
    ap.add_argument("--code", default=None,
                    help="report the results of this code digest (default: the current code's, "
                         "else the newest in the cache)")
    ap.add_argument("--list", action="store_true", help="list the rows and exit")
    ap.add_argument("--no-progress", action="store_true", dest="no_progress")


def run_from_args(args) -> int:
    if args.list:
        for r in ROWS:
            print(f"{r.name:36s} {r.group:10s} p{r.priority} {r.describe()}")
        return 0
    if args.steps is not None and args.steps < FRAME_STEPS:
        raise ValueError(f"steps must be >= {FRAME_STEPS}, got {args.steps}")
    quick = args.quick
    seeds = parse_seeds(args.seeds or (["0", "1"] if quick else ["0..7"]))
    steps = args.steps or (2000 if quick else STEPS)
    rows = select_rows(args.rows or ([PAPER, "lagged"] if quick else None))
    verdicts = (not quick) if args.verdicts is None else args.verdicts
    vrows = select_rows(args.verdict_rows) if args.verdict_rows else None
    out = Path(args.out)
    digest = code_digest()
    if not args.report_only:
        tasks = plan(rows, seeds, steps, digest, verdicts, parse_seeds(args.verdict_seeds),
                     vrows)
        run_tasks(tasks, out, progress=not args.no_progress)
    report(out, digest, steps=steps, code=args.code)
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_arguments(ap)
    return run_from_args(ap.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
