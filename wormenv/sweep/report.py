"""``wormenv sweep report DIR``: the result files of a sweep as a CSV, a Markdown table and plots.

- ``results.csv``: one row per point (finished or failed): its grid values, every scalar
  measure, attempts, time, host, and the last error of a failed point.
- ``results.md``: the spread over seeds of each setting (mean +- sd, n), then every point.
- plots: for ``simulate``, T_c^e (eq. 18) and T_f at alpha t = 200 (eq. 20) against gamma, one
  series per worm count, and T_c(t) of every run; for ``train`` / ``evaluate``, the return of
  each setting over its seeds with the scripted gaits for comparison.
"""
from __future__ import annotations

import csv
import io
import math
from collections import defaultdict
from pathlib import Path

import numpy as np

from wormenv.sweep.runner import SweepDir, atomic_write_bytes

#: The measures whose spread over seeds the Markdown table shows, per kind (prefixes for the RL
#: kinds, whose policy names depend on the gaits compared).
SIMULATE_SUMMARY = ("tc_e", "tf", "head_speed", "spacing", "loop_number",
                    "final_total_contact_link")
RL_PREFIXES = ("return_", "advantage_vs_")
MEASURE_TITLES = {"tc_e": "T_c^e", "tf": "T_f(alpha t=200)", "head_speed": "head speed mm/s",
                  "spacing": "l mm (alpha t 50-100)", "loop_number": "R = v/(alpha l)",
                  "final_total_contact_link": "T_c end"}


def _scalar(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def load_rows(sweep_dir) -> tuple[str | None, list[dict], list[str], list[str]]:
    """(kind, rows, label names, measure names) of every result and failure in ``sweep_dir``."""
    sweep = SweepDir(sweep_dir)
    results, failures = sweep.results(), sweep.failures()
    done = {r["key"] for r in results}
    kinds = {r["kind"] for r in results + failures}
    if len(kinds) > 1:
        raise ValueError(f"dir {str(sweep_dir)!r} mixes sweep kinds {sorted(kinds)}")
    labels, measures, rows = [], [], []
    for r in results + [f for f in failures if f["key"] not in done]:
        for name in r["label"]:
            if name not in labels:
                labels.append(name)
        row = {"key": r["key"], "status": r["status"], **r["label"]}
        for name, value in r.get("measures", {}).items():
            if name in r["label"]:               # the grid's value names the point
                continue
            if _scalar(value) or value is None:
                row[name] = value
                if name not in measures and name not in ("unstable",):
                    measures.append(name)
        row["unstable"] = r.get("measures", {}).get("unstable")
        row["attempts"] = r["attempts"]
        row["elapsed_s"] = r.get("timing", {}).get("elapsed_s")
        row["cpu_s"] = r.get("timing", {}).get("cpu_s")
        row["host"] = r.get("host")
        row["error"] = (f"{r['errors'][-1]['type']}: {r['errors'][-1]['message']}"
                        if r["status"] != "ok" and r.get("errors") else None)
        rows.append(row)
    rows.sort(key=lambda row: [str(row.get(n)) if not _scalar(row.get(n)) else f"{row[n]:020.9f}"
                               for n in labels])
    return (kinds.pop() if kinds else None), rows, labels, measures


def summary_measures(kind: str, measures: list[str]) -> list[str]:
    if kind == "simulate":
        return [m for m in SIMULATE_SUMMARY if m in measures]
    return [m for m in measures if m.startswith(RL_PREFIXES)]


def group_by_setting(rows: list[dict], labels: list[str], group_extra=()) -> dict:
    """{setting (tuple of (name, value) without seed): [rows]} of the finished rows."""
    names = [n for n in labels if n != "seed"] + [n for n in group_extra if n not in labels]
    groups = defaultdict(list)
    for row in rows:
        if row["status"] == "ok":
            groups[tuple((n, row.get(n)) for n in names)].append(row)
    return dict(groups)


def spread(values) -> tuple[float, float, int] | None:
    """(mean, sd with ddof 1 (0 for one value), n) of the finite values, None if there are none."""
    x = np.array([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if not len(x):
        return None
    return float(x.mean()), float(x.std(ddof=1)) if len(x) > 1 else 0.0, len(x)


def _fmt(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def _setting_text(setting) -> str:
    return ", ".join(f"{n}={_fmt(v)}" for n, v in setting) or "(one setting)"


def _hours(rows, key) -> str:
    values = [r[key] for r in rows if r["status"] == "ok" and r.get(key) is not None]
    return f"{sum(values) / 3600:.3g}" if values else "(not recorded)"


def markdown(kind: str, rows: list[dict], labels: list[str], measures: list[str]) -> str:
    """The spread-over-seeds table, then the per-point table."""
    extra = ("n_worms",) if kind == "simulate" else ()
    shown = summary_measures(kind, measures)
    groups = group_by_setting(rows, labels, extra)
    names = [n for n in labels if n != "seed"] + [n for n in extra if n not in labels]
    lines = [f"# sweep report ({kind})", "",
             f"{sum(r['status'] == 'ok' for r in rows)} points finished, "
             f"{sum(r['status'] != 'ok' for r in rows)} failed. Compute of the finished "
             f"points: {_hours(rows, 'cpu_s')} CPU-hours, {_hours(rows, 'elapsed_s')} hours of "
             f"task wall time.", "",
             "## Spread over seeds (mean +- sd, n)", "",
             "| " + " | ".join(names + ["n"] + [MEASURE_TITLES.get(m, m) for m in shown]) + " |",
             "|" + "---|" * (len(names) + 1 + len(shown))]
    for setting, members in groups.items():
        cells = [_fmt(v) for _, v in setting] + [str(len(members))]
        for m in shown:
            s = spread(r.get(m) for r in members)
            cells.append("" if s is None else f"{s[0]:.3g} +- {s[1]:.2g} ({s[2]})")
        lines.append("| " + " | ".join(cells) + " |")
    if kind == "simulate" and "tc_e" in measures:
        lines += ["", "T_c^e > 2 is tangled, < 2 untangled (eq. 18); the paper's runs give "
                      "either < 1.3 or > 2.3."]
    cols = ["key"] + labels + [m for m in measures if not m.startswith("sem_")] + ["attempts",
                                                                                 "status"]
    lines += ["", "## Points", "", "| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for row in rows:
        lines.append("| " + " | ".join(_fmt(row.get(c)) for c in cols) + " |")
    for row in rows:
        if row["error"]:
            lines.append(f"\nfailed {row['key']}: {row['error']}")
    return "\n".join(lines) + "\n"


def _csv_text(rows: list[dict], labels: list[str], measures: list[str]) -> str:
    cols = ["key", "status"] + labels + measures + ["unstable", "attempts", "elapsed_s", "cpu_s",
                                                    "host", "error"]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({c: "" if row.get(c) is None else row.get(c) for c in cols})
    return buf.getvalue()


def _save(fig, path: Path) -> Path:
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=120, bbox_inches="tight")
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())


def plot_simulate(sweep_dir, rows: list[dict], out: Path) -> list[Path]:
    """T_c^e and T_f against gamma (one series per worm count) and T_c(t) of every run."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    ok = [r for r in rows if r["status"] == "ok" and r.get("gamma") is not None]
    if ok and any(r.get("tc_e") is not None or r.get("tf") is not None for r in ok):
        fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
        for n_worms in sorted({r["n_worms"] for r in ok}):
            mine = [r for r in ok if r["n_worms"] == n_worms]
            for ax, m, line in ((axes[0], "tc_e", 2.0), (axes[1], "tf", 0.5)):
                pts = [(r["gamma"], r[m]) for r in mine if r.get(m) is not None]
                if not pts:
                    continue
                g, v = np.array(pts).T
                dots = ax.plot(g, v, "o", alpha=0.5, ms=4)[0]
                gs = np.unique(g)
                ax.plot(gs, [v[g == x].mean() for x in gs], "-", color=dots.get_color(),
                        label=f"{n_worms} worms (mean)")
                ax.axhline(line, color="0.5", ls="--", lw=0.8)
        gammas = sorted({r["gamma"] for r in ok})
        for ax, title in ((axes[0], "T_c^e: mean T_c over alpha t > 200 (eq. 18)"),
                          (axes[1], "T_f at alpha t = 200 (eq. 20)")):
            ax.set_xscale("log")
            ax.set_xticks(gammas, [f"{g:g}" for g in gammas])
            ax.minorticks_off()
            ax.set_xlabel("chirality number gamma")
            ax.set_title(title, fontsize=9)
            ax.legend(fontsize=8)
        axes[1].set_ylim(-0.05, 1.05)
        written.append(_save(fig, out / "tc_e_tf_vs_gamma.png"))
    full = {r["key"]: r for r in SweepDir(sweep_dir).results()}
    series = [(r, full[r["key"]]["measures"]["series"]) for r in ok
              if "series" in full.get(r["key"], {}).get("measures", {})]
    if series:
        fig, ax = plt.subplots(figsize=(6, 3.6))
        gammas = sorted({r["gamma"] for r, _ in series})
        cmap = plt.get_cmap("viridis")
        for r, s in series:
            c = cmap(gammas.index(r["gamma"]) / max(1, len(gammas) - 1))
            ax.plot(s["alpha_t"], s["total_contact_link"], color=c, lw=0.8)
        for g in gammas:
            ax.plot([], [], color=cmap(gammas.index(g) / max(1, len(gammas) - 1)),
                    label=f"gamma = {g:g}")
        ax.axhline(2.0, color="0.5", ls="--", lw=0.8)
        ax.set_xlabel("alpha t")
        ax.set_ylabel("T_c, total contact link per worm")
        ax.legend(fontsize=8)
        written.append(_save(fig, out / "tc_t.png"))
    return written


def plot_returns(kind: str, rows: list[dict], labels: list[str], out: Path) -> list[Path]:
    """Return of the trained (or evaluated) policy per setting: every seed, mean +- sd, gaits."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    main = "return_ppo" if kind == "train" else "return_policy"
    groups = group_by_setting(rows, labels)
    if not groups:
        return []
    fig, ax = plt.subplots(figsize=(max(4, 1.6 * len(groups)), 3.6))
    gaits = sorted({k for r in rows for k in r if k.startswith("return_gait")})
    for i, (setting, members) in enumerate(groups.items()):
        vals = [r[main] for r in members if r.get(main) is not None]
        ax.plot([i] * len(vals), vals, "o", color="C0", alpha=0.5, ms=4)
        s = spread(vals)
        if s:
            ax.errorbar([i + 0.15], [s[0]], yerr=[s[1]], fmt="s", color="C0", capsize=3)
    for j, g in enumerate(gaits):
        s = spread(r.get(g) for r in rows if r["status"] == "ok")
        if s:
            ax.axhline(s[0], color=f"C{j + 1}", ls="--", lw=0.8, label=g[len("return_"):])
    ax.set_xticks(range(len(groups)), [_setting_text(s) for s in groups], fontsize=7)
    ax.set_xlim(-0.5, len(groups) - 0.5)
    ax.set_ylabel(f"mean evaluation return ({main[len('return_'):]})")
    if gaits:
        ax.legend(fontsize=8)
    return [_save(fig, out / "returns.png")]


def write_report(sweep_dir, out=None) -> list[Path]:
    """Write results.csv, results.md and the plots into ``out`` (default DIR/report)."""
    sweep_dir = Path(sweep_dir)
    kind, rows, labels, measures = load_rows(sweep_dir)
    if kind is None:
        raise ValueError(f"dir {str(sweep_dir)!r} holds no results yet (results/*.json)")
    out = Path(out) if out else sweep_dir / "report"
    written = [atomic_write_bytes(out / "results.csv", _csv_text(rows, labels, measures).encode()),
               atomic_write_bytes(out / "results.md",
                                  markdown(kind, rows, labels, measures).encode())]
    if kind == "simulate":
        written += plot_simulate(sweep_dir, rows, out)
    else:
        written += plot_returns(kind, rows, labels, out)
    return written
