"""Fig. S9A and S9E of the supplement from our own tangling runs, beside the authors' data.

- **(A)** l_0(t), the tangle spacing of eq. 17 (mean distance from each head to the nearest
  point of another worm), over a tangling run: Fig. 4D's middle-column tangling run, the
  30-worm dish at gamma = 1 and v = 160 mm/s (preset ``paper-s10``), ``paper`` fidelity, to
  alpha t = 300, and l = <l_0> over alpha t in [50, 100] (sec. 2.4.4) with R = v / (alpha l).
  The supplement: l_0 fluctuates and falls once clusters form; l = 7-10 h for tight tangles;
  R = 3.4 at v = 160 mm/s, alpha = 8.4 /s means l = 5.6 mm = 11.2 h for that run. Beside it
  the authors' stored 8-worm run (results/worm_sim_output.mat) and eq. 17 applied to their
  21-worm tangle (the start of the fast runs, whose R = 0.9 at v = 900 mm/s, alpha = 250 /s
  has l = 3.3 mm by sec. 2.5).
- **(E)** T_c(r), the total contact link per worm against the tube radius r in (0, 2.5 h], of
  the end states of those runs (all 30 worms, and the largest cluster of worms touching at
  r = 1.25 h, as the authors cut their 21-worm tangle of Fig. S9C from the run of (A)), beside
  the authors' 21-worm tangle (T_c = 4.8 at 1.25 h in Fig. S9C), with the vertex and the
  segment contact test (docs/topology.md). Also the end states of the fast tangling gait
  (gamma = 2, ``paper-fast``) run from the authors' tangle for alpha t = 300: a tangle our
  simulator has kept tangled, where the slow 30-worm runs may not tangle at all; and the
  30-worm tangling gait at the ``paper-slow`` head force (110 mm/s), which tangles in the
  Fig. S10/S11 sweep (docs/sweep.md), as a second tangling run for (A).

The runs are `benchmarks.fig_s12_ou`'s ``slow_tangling`` and ``fast_tangling`` runs with the
constant q and its extra ``paper_slow_tangling`` (the same cache, ``out/fig_s12_ou/runs``): whatever that benchmark has run is
reused, the rest is run here, resumable per seed.

    python -m benchmarks.fig_s9 --seeds 0..3                  # run what is missing, report
    python -m benchmarks.fig_s9 --quick                       # seed 0, alpha t = 20
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from benchmarks import fig_s12_ou as s12

REFERENCE = Path(__file__).resolve().parents[1].parent / "shared" / "reference" / "tangle_code"
CASE = "slow_tangling"                      # Fig. S9A's run (Fig. 4D, middle column)
#: end states for (E): the run of (A), and the fast tangling gait (gamma = 2) run from the
#: authors' 21-worm tangle for alpha t = 300 (Fig. 4D, right column)
E_CASES = (CASE, "paper_slow_tangling", "fast_tangling")
LABEL = {CASE: "slow, 30 worms", "paper_slow_tangling": "paper-slow 110 mm/s, 30 worms",
         "fast_tangling": "fast, 21-worm tangle"}
A_CASES = (CASE, "paper_slow_tangling")      # the 30-worm tangling runs of (A)
H = 0.5                                     # worm radius h, mm (WormParams().radius)
R_EFF_H = 1.25                              # h_eff / h: the tube radius of T_c
RMAX_H = 2.5
RADII_H = (0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 2.5)
DISTANCES = ("vertex", "segment")
SUPPLEMENT = {"l_tight_h": (7.0, 10.0), "l_R34_mm": 160.0 / (8.4 * 3.4),
              "l_fast_mm": 3.3, "T_c_S9C": 4.8, "ultrasound_T_c": (1.7, 3.0)}


def tc_of_r(curves, distance: str) -> tuple[np.ndarray, np.ndarray]:
    """The exact T_c(r) staircase on (0, RMAX_H h] (`contact_link_against_radius`)."""
    from wormenv.topology.cli import contact_link_against_radius

    return contact_link_against_radius(curves, RMAX_H * H, distance=distance)


def tc_at(radii, t_c, r: float) -> float:
    """T_c at radius r from the staircase: pairs whose contact radius is below r."""
    k = np.searchsorted(radii[1:-1], r, side="left")
    return float(t_c[k])


def touching_cluster(x: np.ndarray, r: float = R_EFF_H * H, distance: str = "vertex"):
    """Indices of the largest cluster of worms whose tubes of radius r touch (any Lk)."""
    from wormenv.topology import tangle_stats
    from wormenv.topology.stats import tangle_graph_components

    stats = tangle_stats(x, r, distance=distance)
    labels = tangle_graph_components(len(x), np.asarray(stats.touching, dtype=np.int64))
    biggest = np.argmax(np.bincount(labels))
    return np.nonzero(labels == biggest)[0]


def spacing_summary(alpha_t, l0, v, alpha) -> dict:
    at, l0 = np.asarray(alpha_t), np.asarray(l0)
    window = (at >= 50) & (at <= 100)
    if not window.any():                     # short (--quick) runs: the first half
        window = at <= at[-1] / 2
    late = at > s12.late_window(float(at[-1]))
    ell = float(l0[window].mean())
    return {"l": ell, "l_h": ell / H, "l_late": float(l0[late].mean()) if late.any() else None,
            "l_min": float(l0.min()), "l_max": float(l0.max()),
            "R": v / (alpha * ell) if v else None}


def authors() -> dict | None:
    """The authors' stored 8-worm run (l_0(t)) and 21-worm tangle (l_0, T_c(r))."""
    if not REFERENCE.is_dir():
        return None
    from wormenv.io import read_centrelines
    from wormenv.params import SIM_TIME_S, preset
    from wormenv.topology import tangle_spacing

    alpha = preset("paper-slow").drive.alpha
    run = read_centrelines(REFERENCE / "results" / "worm_sim_output.mat").positions
    times = np.arange(run.shape[0]) * 4.0 / 200 * SIM_TIME_S   # 201 frames over 4 sim time units
    l0 = np.array([tangle_spacing(x) for x in run])
    stored = {"alpha_t": (alpha * times).tolist(), "l_0": l0.tolist(),
              **spacing_summary(alpha * times, l0, None, alpha)}
    tangle = read_centrelines(REFERENCE / "initial_conditions"
                              / "21_worms_tangled_IC.mat").positions[0]
    out = {"stored": stored, "tangle": {"n_worms": len(tangle), "l_0": tangle_spacing(tangle),
                                        "l_0_sym": tangle_spacing(tangle, symmetric=True)}}
    for d in DISTANCES:
        radii, t_c = tc_of_r(tangle, d)
        out["tangle"][d] = {"radii": radii.tolist(), "t_c": t_c.tolist(),
                            "at": {f: tc_at(radii, t_c, f * H) for f in RADII_H}}
    return out


def ours(records, out: Path) -> list[dict]:
    rows = []
    for rec in sorted(records, key=lambda r: (E_CASES.index(r["config"]["case"]["name"]),
                                              r["config"]["seed"])):
        if rec["result"]["status"] != "ok":
            continue
        res = rec["result"]
        x = s12.end_state(out, rec)
        cluster = touching_cluster(x)
        row = {"case": rec["config"]["case"]["name"], "seed": rec["config"]["seed"],
               "alpha_t_end": res["alpha_t_end"],
               "alpha_t": res["series"]["alpha_t"], "l_0": res["series"]["l_0"],
               "v": res["speed"]["mean"], "cluster_size": int(len(cluster)), "n_worms": len(x),
               **spacing_summary(res["series"]["alpha_t"], res["series"]["l_0"],
                                 res["speed"]["mean"], res["alpha"])}
        for label, curves in (("all", x), ("cluster", x[cluster])):
            for d in DISTANCES:
                radii, t_c = tc_of_r(curves, d)
                row[f"{label}_{d}"] = {"radii": radii.tolist(), "t_c": t_c.tolist(),
                                       "at": {f: tc_at(radii, t_c, f * H) for f in RADII_H}}
        rows.append(row)
    return rows


def _f(x, digits=2):
    return "-" if x is None or not np.isfinite(x) else f"{x:.{digits}f}"


def tables(rows, ref) -> str:
    lines = ["(A) tangle spacing, eq. 17 (l = <l_0> over alpha t in [50, 100])", "",
             "| run | l (mm) | l / h | R = v / (alpha l) | l_0 over alpha t > 200 (mm) | "
             "l_0 range (mm) |", "|" + " --- |" * 6]
    se = (lambda a: a.std(ddof=1) / np.sqrt(a.size) if a.size > 1 else float("nan"))
    for case in E_CASES:
        mine = [r for r in rows if r["case"] == case]
        for r in mine:
            lines.append(f"| ours, {LABEL[case]}, seed {r['seed']} (v = {r['v']:.0f} mm/s) "
                         f"| {_f(r['l'])} | {_f(r['l_h'], 1)} | {_f(r['R'])} | {_f(r['l_late'])} "
                         f"| {_f(r['l_min'])}-{_f(r['l_max'])} |")
        if mine:
            ls = np.array([r["l"] for r in mine])
            rs = np.array([r["R"] for r in mine])
            lines.append(f"| **ours, {LABEL[case]}, mean +- s.e. ({len(mine)} seeds)** "
                         f"| {ls.mean():.2f} +- {_f(se(ls))} | {ls.mean() / H:.1f} "
                         f"| {rs.mean():.2f} +- {_f(se(rs))} | | |")
    if ref:
        st = ref["stored"]
        lines.append(f"| authors' stored 8-worm run (gamma = 2, 110 mm/s) | {_f(st['l'])} "
                     f"| {_f(st['l_h'], 1)} | | | {_f(st['l_min'])}-{_f(st['l_max'])} |")
        tg = ref["tangle"]
        lines.append(f"| authors' 21-worm tangle (eq. 17 on the start of the fast runs) "
                     f"| {_f(tg['l_0'])} | {_f(tg['l_0'] / H, 1)} | | | |")
    lo, hi = SUPPLEMENT["l_tight_h"]
    lines.append(f"| supplement: tight tangles / the R = 3.4 run / the fast runs (sec. 2.4.4, "
                 f"2.5) | {lo * H:.1f}-{hi * H:.1f} / {SUPPLEMENT['l_R34_mm']:.2f} / "
                 f"{SUPPLEMENT['l_fast_mm']:.1f} | {lo:.0f}-{hi:.0f} / "
                 f"{SUPPLEMENT['l_R34_mm'] / H:.1f} / {SUPPLEMENT['l_fast_mm'] / H:.1f} "
                 f"| 3.4 / 0.9 | | |")
    lines += ["", "(E) T_c(r), r in units of h", ""]
    head = "| tangle | test | worms | " + " | ".join(f"{f:g} h" for f in RADII_H) + " |"
    lines += [head, "|" + " --- |" * (3 + len(RADII_H))]

    def row_text(name, d, n, at):
        return (f"| {name} | {d} | {n} | "
                + " | ".join(f"{at[f]:.2f}" for f in RADII_H) + " |")

    for d in DISTANCES:
        for case in E_CASES:
            mine = [r for r in rows if r["case"] == case]
            for label in ("cluster", "all"):
                what = "largest touching cluster" if label == "cluster" else "all worms"
                for r in mine:
                    n = r["cluster_size"] if label == "cluster" else r["n_worms"]
                    lines.append(row_text(f"ours, {LABEL[case]}, seed {r['seed']}, end (alpha t = "
                                          f"{r['alpha_t_end']:.0f}), {what}", d, n,
                                          r[f"{label}_{d}"]["at"]))
                if len(mine) > 1:
                    mean = {f: float(np.mean([r[f"{label}_{d}"]["at"][f] for r in mine]))
                            for f in RADII_H}
                    lines.append(row_text(f"**ours, {LABEL[case]}, mean of {len(mine)} seeds, "
                                          f"{what}**", d, "", mean))
        if ref:
            lines.append(row_text("**authors' 21-worm tangle**", d, ref["tangle"]["n_worms"],
                                  ref["tangle"][d]["at"]))
    lines.append(f"| supplement, Fig. S9C | | 21 | | | | {SUPPLEMENT['T_c_S9C']} | | | |")
    return "\n".join(lines)


def plots(rows, ref, img_dir: Path) -> list[Path]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    img_dir.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(5.0, 3.0))
    for r in (r for r in rows if r["case"] in A_CASES):
        ax.plot(r["alpha_t"], np.asarray(r["l_0"]) / H, lw=0.8, alpha=0.7,
                ls="-" if r["case"] == CASE else "--",
                label=f"{'160' if r['case'] == CASE else '110'} mm/s s{r['seed']} "
                      f"(l = {r['l_h']:.1f} h)")
    if ref:
        st = ref["stored"]
        ax.plot(st["alpha_t"], np.asarray(st["l_0"]) / H, color="k", lw=0.8, ls=":",
                label=f"authors' stored 8-worm run (l = {st['l_h']:.1f} h)")
    ax.axvspan(50, 100, color="0.9", zorder=0)
    ax.axhspan(*SUPPLEMENT["l_tight_h"], color="tab:purple", alpha=0.12, zorder=0,
               label="supplement: 7-10 h (tight tangles)")
    ax.set_xlabel("alpha t")
    ax.set_ylabel("l_0 / h (eq. 17)")
    ax.set_title("Fig. S9A: tangle spacing of 30-worm tangling runs (gamma 1; solid 160, "
                 "dashed 110 mm/s)", fontsize=7)
    ax.legend(fontsize=5.5, ncol=2)
    fig.tight_layout()
    first = img_dir / "fig_s9a_l0.png"
    fig.savefig(first, dpi=100)
    plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(7.0, 2.9), sharey=True)
    for ax, d in zip(axes, DISTANCES):
        for r in rows:
            c = r[f"cluster_{d}"]
            ax.step(np.asarray(c["radii"]) / H, c["t_c"], where="post", lw=0.8, alpha=0.8,
                    ls={"fast_tangling": "--", CASE: "-"}.get(r["case"], ":"),
                    label=f"{LABEL[r['case']].split(',')[0]} s{r['seed']}: "
                          f"{r['cluster_size']}-worm cluster")
        if ref:
            t = ref["tangle"][d]
            ax.step(np.asarray(t["radii"]) / H, t["t_c"], where="post", color="k", lw=1.4,
                    label="authors' 21-worm tangle")
        ax.plot([R_EFF_H], [SUPPLEMENT["T_c_S9C"]], "k*", ms=8, label="Fig. S9C: 4.8")
        ax.axvline(R_EFF_H, color="0.6", ls="--", lw=0.7)
        ax.set_xlabel("tube radius r / h")
        ax.set_title(f"Fig. S9E, {d} test", fontsize=8)
    axes[0].set_ylabel("T_c")
    axes[0].legend(fontsize=5.5)
    fig.tight_layout()
    second = img_dir / "fig_s9e_tc_of_r.png"
    fig.savefig(second, dpi=100)
    plt.close(fig)
    return [first, second]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", nargs="+", default=None, help="default 0..3; --quick: 0")
    ap.add_argument("--alpha-t", type=float, default=None, dest="alpha_t",
                    help="run length in alpha t (default 300; --quick: 20)")
    ap.add_argument("--cases", nargs="+", default=None, choices=E_CASES,
                    help=f"which runs (default all: {', '.join(E_CASES)})")
    ap.add_argument("--fidelity", default="paper")
    ap.add_argument("--quick", action="store_true", help="seed 0, alpha t = 20")
    ap.add_argument("--out", default=str(s12.DEFAULT_OUT),
                    help="the fig_s12_ou cache to reuse and extend")
    ap.add_argument("--report-only", action="store_true", dest="report_only",
                    help="no runs: report the seeds already in the cache")
    ap.add_argument("--plots", default=None, help="folder for the PNGs (default OUT/img)")
    ap.add_argument("--no-progress", action="store_true", dest="no_progress")
    args = ap.parse_args(argv)
    seeds = s12.parse_seeds(args.seeds or (["0"] if args.quick else ["0..3"]))
    alpha_t = args.alpha_t if args.alpha_t is not None else (20.0 if args.quick else 300.0)
    if not alpha_t > s12.SPEED_START:
        raise ValueError(f"alpha_t must be > {s12.SPEED_START:g}, got {alpha_t:g}")
    out = Path(args.out)
    cases = [c for c in E_CASES if c in (args.cases or E_CASES)]
    configs = s12.plan(cases, ["const"], seeds, alpha_t, args.fidelity)
    if args.report_only:
        records = [r for r in (s12.load_run(out, c) for c in configs) if r is not None]
    else:
        records = s12.run_all(configs, out, progress=not args.no_progress)
    rows = ours(records, out)
    ref = authors()
    text = tables(rows, ref)
    print(text)
    print(s12.budget_text(records))
    summary = {"ours": rows, "authors": ref, "budget": s12.budget_text(records),
               "supplement": SUPPLEMENT}
    s12.write_atomic(out / "fig_s9.json", json.dumps(summary, default=float))
    s12.write_atomic(out / "fig_s9.md", text + "\n")
    plots(rows, ref, Path(args.plots) if args.plots else out / "img")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
