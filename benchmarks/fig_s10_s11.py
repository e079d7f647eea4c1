"""Fig. S10 / S11: the untangled-to-tangled transition against gamma, ours beside the supplement's.

Reads a sweep folder of `wormenv sweep` simulate points (the spec is
``wormenv/sweep/examples/fig_s10_s11.yaml``: 30 and 100 worms, paper-s10, fidelity paper,
gamma 0.05-2, alpha t = 300), and prints per (worm count, gamma), over seeds:

- T_c^e, the mean of T_c over alpha t > 200 (eq. 18), and T_f at alpha t = 200 (eq. 19);
- v, the mean head speed; l = <l_0> over alpha t 50-100 (eq. 17); R = v / (alpha l) (eq. 15);
- the mean field's tangling index T at each run's own (gamma, R) (eq. 13, ``--n-traj``
  trajectories, D_R / alpha = 5 / 8.4 as the supplement's squares and stars), and whether it
  predicts the run's verdict (T > 2 <=> T_c^e > 2, eq. 14).

and checks the supplement's three claims (sec. 3, Figs. S10C-H, S11):

1. the transition lies near gamma ~ 1/2 (reported: the gamma at which the seed-mean T_c^e
   crosses 2, interpolated in log gamma);
2. runs have either T_c^e < 1.3 or T_c^e > 2.3 (reported: how many fall in between);
3. T_f(200 / alpha) > 1/2 exactly where T_c^e > 2 (eq. 20; reported: how many runs disagree).

    python -m benchmarks.fig_s10_s11 sweeps/s10_s11 --out docs/reproduce
"""
from __future__ import annotations

import argparse
import csv
import math
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from wormenv.sweep import SweepDir

#: The supplement's values, printed beside ours (sec. 2.5 and 3; Figs. S10, S11).
SUPPLEMENT = {"head_speed": 160.0, "alpha": 8.4, "loop_number": {"30_worms": 3.4,
                                                                 "100_worms": 3.5},
              "gamma_c": 0.5, "gap": (1.3, 2.3), "noise": 5.0 / 8.4}
TANGLED_TC = 2.0        # eq. 14 / sec. 3: tangled iff T_c^e > 2
TANGLED_TF = 0.5        # eq. 20


def load_runs(folder) -> list[dict]:
    """One dict per finished point: ic, gamma, seed and its measures."""
    runs = []
    for result in SweepDir(folder).results():
        m = result.get("measures") or {}
        label = result.get("label") or {}
        config = result.get("config") or {}
        runs.append({"ic": label.get("ic", config.get("ic")),
                     "gamma": float(label.get("gamma", config.get("gamma"))),
                     "seed": int(label.get("seed", config.get("seed", 0))),
                     "tc_e": m.get("tc_e"), "tf": m.get("tf"),
                     "head_speed": m.get("head_speed"), "spacing": m.get("spacing"),
                     "loop_number": m.get("loop_number"), "alpha": m.get("alpha"),
                     "unstable": m.get("unstable"),
                     "wall_s": (result.get("timing") or {}).get("simulate_s")})
    return sorted(runs, key=lambda r: (r["ic"], r["gamma"], r["seed"]))


def crossing_gamma(gammas, values, level: float = TANGLED_TC) -> float | None:
    """The first gamma at which ``values`` (ordered by gamma) cross ``level`` upwards,
    interpolated linearly in log gamma; None if they never do."""
    g = np.asarray(gammas, float)
    v = np.asarray(values, float)
    for i in range(len(g) - 1):
        if v[i] <= level < v[i + 1]:
            lg = math.log(g[i]) + (level - v[i]) * (math.log(g[i + 1]) - math.log(g[i])) / (
                v[i + 1] - v[i])
            return float(math.exp(lg))
    return None


def check_claims(runs: list[dict]) -> dict:
    """The supplement's claims, counted over ``runs`` (those with T_c^e and T_f)."""
    scored = [r for r in runs if r["tc_e"] is not None]
    lo, hi = SUPPLEMENT["gap"]
    in_gap = [r for r in scored if lo <= r["tc_e"] <= hi]
    both = [r for r in scored if r["tf"] is not None]
    disagree = [r for r in both if (r["tf"] > TANGLED_TF) != (r["tc_e"] > TANGLED_TC)]
    crossing = {}
    for ic in sorted({r["ic"] for r in scored}):
        gammas = sorted({r["gamma"] for r in scored if r["ic"] == ic})
        means = [np.mean([r["tc_e"] for r in scored if r["ic"] == ic and r["gamma"] == g])
                 for g in gammas]
        crossing[ic] = crossing_gamma(gammas, means)
    return {"runs": len(scored), "in_gap": in_gap, "tf_checked": len(both),
            "tf_disagree": disagree, "gamma_c": crossing}


def mean_field_index(runs: list[dict], n_traj: int, seed: int = 0) -> None:
    """Adds the mean field's tangling index T at each run's (gamma, R) (in place)."""
    from wormenv.meanfield import tangling_index

    for r in runs:
        if r["loop_number"] is None or n_traj <= 0:
            r["mf_index"] = None
            continue
        r["mf_index"] = tangling_index(r["gamma"], r["loop_number"],
                                       noise=SUPPLEMENT["noise"], n_traj=n_traj,
                                       seed=seed).mean


def _fmt(values, digits=2) -> str:
    vals = [v for v in values if v is not None]
    if not vals:
        return "-"
    if len(vals) == 1:
        return f"{vals[0]:.{digits}f}"
    return f"{np.mean(vals):.{digits}f} +- {np.std(vals, ddof=1):.{digits}f}"


def table(runs: list[dict]) -> str:
    """Markdown: one row per (ic, gamma), mean +- sd over seeds, the seeds' T_c^e listed."""
    lines = ["| worms | gamma | seeds | T_c^e | T_c^e per seed | T_f(200) | v mm/s | l mm | R | "
             "mean-field T at (gamma, R) | verdicts: sim / mean field |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for ic in sorted({r["ic"] for r in runs}, key=lambda s: int(s.split("_")[0])):
        for g in sorted({r["gamma"] for r in runs if r["ic"] == ic}):
            rs = [r for r in runs if r["ic"] == ic and r["gamma"] == g]
            per = ", ".join("-" if r["tc_e"] is None else f"{r['tc_e']:.2f}" for r in rs)
            sim_v = "".join("-" if r["tc_e"] is None else ("T" if r["tc_e"] > TANGLED_TC else "u")
                            for r in rs)
            mf_v = "".join("-" if r.get("mf_index") is None else
                           ("T" if r["mf_index"] > 2 else "u") for r in rs)
            lines.append(
                f"| {ic.split('_')[0]} | {g:g} | {len(rs)} | {_fmt([r['tc_e'] for r in rs])} | "
                f"{per} | {_fmt([r['tf'] for r in rs])} | "
                f"{_fmt([r['head_speed'] for r in rs], 1)} | {_fmt([r['spacing'] for r in rs])} | "
                f"{_fmt([r['loop_number'] for r in rs])} | "
                f"{_fmt([r.get('mf_index') for r in rs])} | {sim_v} / {mf_v} |")
    return "\n".join(lines)


def claims_text(claims: dict) -> str:
    lo, hi = SUPPLEMENT["gap"]
    gap = ", ".join(f"{r['ic'].split('_')[0]} worms gamma {r['gamma']:g} seed {r['seed']}: "
                    f"{r['tc_e']:.2f}" for r in claims["in_gap"]) or "none"
    dis = ", ".join(f"{r['ic'].split('_')[0]} worms gamma {r['gamma']:g} seed {r['seed']} "
                    f"(T_c^e {r['tc_e']:.2f}, T_f {r['tf']:.2f})"
                    for r in claims["tf_disagree"]) or "none"
    cross = "; ".join(f"{ic.split('_')[0]} worms: "
                      + ("never crosses 2" if g is None else f"gamma_c = {g:.2f}")
                      for ic, g in claims["gamma_c"].items())
    return "\n".join([
        f"1. Transition (supplement: gamma_c close to {SUPPLEMENT['gamma_c']:g}): the seed-mean "
        f"T_c^e crosses 2 at {cross} (log-gamma interpolation).",
        f"2. Gap (supplement: every run has T_c^e < {lo} or > {hi}): "
        f"{len(claims['in_gap'])} of {claims['runs']} runs fall in [{lo}, {hi}]: {gap}.",
        f"3. Eq. 20 (T_f(200/alpha) > 1/2 <=> T_c^e > 2): {len(claims['tf_disagree'])} of "
        f"{claims['tf_checked']} runs disagree: {dis}."])


def plot(runs: list[dict], path: Path) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), constrained_layout=True)
    for ic, marker in (("30_worms", "s"), ("100_worms", "*")):
        rs = [r for r in runs if r["ic"] == ic]
        if not rs:
            continue
        for ax, key, level in ((axes[0], "tc_e", TANGLED_TC), (axes[1], "tf", TANGLED_TF)):
            pts = [(r["gamma"], r[key], r["tc_e"]) for r in rs if r[key] is not None]
            if not pts:
                continue
            g, y = np.asarray([p[0] for p in pts]), np.asarray([p[1] for p in pts])
            # a run that ended early (unstable) has T_f(200) but no T_c^e: grey
            color = ["grey" if tc is None else "purple" if tc > TANGLED_TC else "green"
                     for _, _, tc in pts]
            ax.scatter(g, y, marker=marker, c=color, s=40 if marker == "s" else 70,
                       alpha=0.8, label=f"{ic.split('_')[0]} worms")
            gs = sorted(set(g))
            ax.plot(gs, [np.mean(y[g == v]) for v in gs], color="grey", lw=0.8,
                    ls="-" if marker == "s" else "--")
            ax.axhline(level, color="k", lw=0.6, ls=":")
    lo, hi = SUPPLEMENT["gap"]
    axes[0].axhspan(lo, hi, color="orange", alpha=0.12, label="supplement's gap 1.3-2.3")
    for ax, label in ((axes[0], "T_c^e (eq. 18)"), (axes[1], "T_f at alpha t = 200 (eq. 19)")):
        ax.set_xscale("log")
        ax.set_xlabel("chirality number gamma")
        ax.set_ylabel(label)
        ax.axvline(SUPPLEMENT["gamma_c"], color="k", lw=0.6, ls="--")
    axes[0].legend(fontsize=7)
    fig.suptitle("Fig. S11 reproduced: paper-s10, fidelity paper (purple: T_c^e > 2; grey: ended early)", fontsize=9)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def write_csv(runs: list[dict], path: Path) -> Path:
    keys = ["ic", "gamma", "seed", "tc_e", "tf", "head_speed", "spacing", "loop_number",
            "mf_index", "alpha", "unstable", "wall_s"]
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys, extrasaction="ignore")
        w.writeheader()
        for r in runs:
            w.writerow({k: r.get(k) for k in keys})
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("sweep", help="the sweep folder (wormenv sweep ... --out DIR)")
    ap.add_argument("--out", default=None, help="folder for fig_s10_s11.csv/.md/.png")
    ap.add_argument("--n-traj", type=int, default=400,
                    help="mean-field trajectories per run for T at its (gamma, R); 0: skip")
    args = ap.parse_args(argv)
    runs = load_runs(args.sweep)
    if not runs:
        raise SystemExit(f"no finished points in {args.sweep}")
    mean_field_index(runs, args.n_traj)
    claims = check_claims(runs)
    text = (f"Fig. S10/S11 from {args.sweep} ({len(runs)} runs, "
            f"{datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC)\n\n{table(runs)}\n\n"
            f"Supplement: v = {SUPPLEMENT['head_speed']:g} mm/s at alpha = "
            f"{SUPPLEMENT['alpha']:g} /s; R = 3.4 (30 worms), 3.5 (100 worms).\n\n"
            f"{claims_text(claims)}\n")
    print(text)
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        write_csv(runs, out / "fig_s10_s11.csv")
        (out / "fig_s10_s11_table.md").write_text(text)
        print("wrote", plot(runs, out / "fig_s10_s11.png"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
