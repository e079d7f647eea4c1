"""``wormenv demo``: the main job, the paper's story end to end in about two minutes.

1. Mean field: the tangling index T of a tangling and an untangling gait, and a coarse phase
   diagram T(gamma, R) with the T* = 2 line (supplement sec. 2.4, Fig. 4C).
2. Rod simulation: 8 worms with the slow preset, a tangling gait (gamma = 2) and an untangling
   one (gamma = 0.125), the total contact link per worm T_c(t) of both (Fig. 3E).
3. Topology: the tangle measures of the last frame of each run, and of the authors' stored run
   when ``../shared/reference`` is there.
4. Gaits against learned policies: the gaits gamma = 0.1 and 2 on WormTangle-v0 over a few
   seeds (``train.evaluate``), a brief PPO run on MeanFieldTangle-v0 (``train.ppo``) beside the
   pretrained model shipped in ``agents/pretrained/meanfield_tangle`` (300k steps), the paired
   comparison table, the plots and a side-by-side video of the gait and the pretrained policy.

Everything is written to ``--out`` (default ``out/demo``): plots, the trajectories, a gif.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

PRETRAINED = "meanfield_tangle"      # agents/pretrained/<name>, shown in section 4
REFERENCE_RUN = Path(__file__).resolve().parents[2] / "shared" / "reference" / "tangle_code" \
    / "results" / "worm_sim_output.mat"


def register(subparsers) -> None:
    p = subparsers.add_parser("demo", help="the main job: mean field, rod simulation, topology",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("--out", default="out/demo", help="output folder (default out/demo)")
    p.add_argument("--t-alpha", type=float, default=126.0,
                   help="simulated time in units of 1/alpha (default 126, the stored run's length)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--quick", action="store_true", help="a much shorter run, for smoke tests")
    p.set_defaults(func=run_demo)


def _say(text: str) -> None:
    print(text, flush=True)


def _mean_field(out: Path, quick: bool, seed: int) -> dict:
    from wormenv.meanfield import phase_diagram, tangling_index
    from wormenv.meanfield.plot import plot_phase_diagram

    _say("== 1. Mean-field tangling index (eq. 13), D_R/alpha = 0.4, r/l = 1/3, L/l = 25")
    n_traj = 200 if quick else 2000
    result = {}
    for label, gamma, R in (("tangling gait", 2.0, 2.6), ("untangling gait", 0.2, 1.09)):
        t = tangling_index(gamma, R, n_traj=n_traj, seed=seed)
        verdict = "tangles" if t.mean > 2 else "untangles"
        _say(f"   {label:16s} gamma={gamma:<5g} R={R:<5g} T = {t.mean:.2f} +- {t.sem:.2f}"
             f"  -> {verdict} (T* = 2)")
        result[label] = {"gamma": gamma, "R": R, "T": t.mean, "stderr": t.sem}
    n = 8 if quick else 16
    diagram = phase_diagram(np.geomspace(0.05, 20, n), np.linspace(0.5, 4.0, n),
                            n_traj=100 if quick else 400, seed=seed, progress=not quick)
    plot_phase_diagram(diagram, out / "phase_diagram.png")
    _say(f"   phase diagram ({n} x {n}) -> {out / 'phase_diagram.png'}")
    return result


def _rod_runs(out: Path, t_alpha: float, quick: bool, seed: int) -> dict:
    from wormenv.render import save_animation
    from wormenv.sim import Simulator

    _say(f"\n== 2. Rod simulation: paper-slow, 8 worms in the dish, alpha t = {t_alpha:g}")
    runs = {}
    for gamma in (2.0, 0.125):
        sim = Simulator.from_preset("paper-slow", ic="8_worms", gamma=gamma, seed=seed)
        start = time.perf_counter()
        traj = sim.run(t_alpha / sim.params.drive.alpha, progress=not quick)
        wall = time.perf_counter() - start
        stats = traj.tangle_stats()
        traj.save(out / f"run_gamma{gamma:g}.npz")
        tail = stats["T_c"][-max(1, len(stats["T_c"]) // 5):]
        _say(f"   gamma={gamma:<6g} {sim.steps:6d} steps in {wall:5.1f} s; mean head speed "
             f"{traj.mean_head_speed():6.1f} mm/s; T_c at the end {stats['T_c'][-1]:.2f} "
             f"(mean of the last fifth {tail.mean():.2f}), T_f {stats['T_f'][-1]:.2f}")
        runs[gamma] = (traj, stats, wall)
    _plot_runs(runs, out / "contact_link.png")
    _say(f"   T_c(t) of both runs -> {out / 'contact_link.png'}")
    gif = save_animation(runs[2.0][0], out / "run_gamma2.gif", max_frames=60 if quick else 200)
    _say(f"   animation of the tangling run -> {gif}")
    from wormenv.viewer import write_viewer
    from wormenv.viewer.graph import save_frame_and_graph
    _say(f"   3D viewer (open in a browser) -> {write_viewer(runs[2.0][0], out / 'run.html')}; "
         f"last frame beside its tangle graph -> "
         f"{save_frame_and_graph(runs[2.0][0], out / 'run_gamma2_graph.png')}")
    return {str(g): {"T_c_end": float(s["T_c"][-1]), "T_f_end": float(s["T_f"][-1]),
                     "mean_head_speed": float(t.mean_head_speed()), "wall_s": w}
            for g, (t, s, w) in runs.items()}


def _plot_runs(runs: dict, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.6), dpi=120)
    for gamma, (traj, stats, _) in runs.items():
        alpha = traj.meta["params"]["drive"]["alpha"]
        colour = "tab:purple" if gamma > 0.5 else "tab:green"
        ax.plot(alpha * stats["time"], stats["T_c"], color=colour,
                label=f"gamma = {gamma:g} ({'tangling' if gamma > 0.5 else 'untangling'} gait)")
    ax.axhline(2.0, color="0.5", ls="--", lw=1, label="T_c = 2")
    ax.set_xlabel("alpha t")
    ax.set_ylabel("total contact link per worm T_c")
    ax.legend(frameon=False, fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _topology(runs: dict) -> dict:
    from wormenv.topology import tangle_stats
    from wormenv.io import read_centrelines

    _say("\n== 3. Topology (r = 1.25 h): the tangle measures of the last frames")
    result = {}
    for gamma, traj in runs.items():
        s = tangle_stats(traj.frame(len(traj) - 1), traj.contact_radius())
        _say(f"   gamma={gamma:<6g} T_c={s.total_contact_link:.2f}  <d>={s.mean_degree:.2f}  "
             f"T_f={s.tangled_fraction:.2f}  clusters={[len(c) for c in s.clusters]}")
        result[str(gamma)] = {"T_c": s.total_contact_link, "T_f": s.tangled_fraction}
    if REFERENCE_RUN.is_file():
        frames = read_centrelines(REFERENCE_RUN).positions
        s = tangle_stats(frames[-1], 0.625)
        _say(f"   authors' stored run (gamma=2), last frame: T_c={s.total_contact_link:.2f} "
             f"<d>={s.mean_degree:.2f} T_f={s.tangled_fraction:.2f}")
        result["reference"] = {"T_c": s.total_contact_link, "T_f": s.tangled_fraction}
    else:
        _say(f"   (authors' stored run not found at {REFERENCE_RUN}: skipped)")
    return result


def run_demo(args) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t_alpha = 12.0 if args.quick else args.t_alpha
    start = time.perf_counter()
    summary = {"mean_field": _mean_field(out, args.quick, args.seed)}
    rod = _rod_runs(out, t_alpha, args.quick, args.seed)
    summary["rod"] = {g: v for g, v in rod.items()}
    trajectories = {float(g): _load(out / f"run_gamma{float(g):g}.npz") for g in rod}
    summary["topology"] = _topology(trajectories)
    summary["learning"] = _learning(out, args.quick, args.seed)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    _say(f"\nDone in {time.perf_counter() - start:.0f} s; summary -> {out / 'summary.json'}")
    return 0


def _learning(out: Path, quick: bool, seed: int) -> dict:
    """Section 4: scripted gaits and a briefly trained PPO policy, on the same seeds."""
    import shutil

    from agents import load_policy, load_pretrained, pretrained_models
    from train import evaluate, ppo

    _say("\n== 4. Gaits against learned policies (train.evaluate, train.ppo)")
    episodes = 2 if quick else 4
    gaits = {"gait_gamma_0.1": 0.1, "gait_gamma_2": 2.0}
    config = {"env_id": "WormTangle-v0"}
    worm = evaluate.evaluate_policies(gaits, config, range(10_000, 10_000 + episodes),
                                      progress=not quick)
    rows = evaluate.table_rows(worm, "WormTangle-v0", reference="gait_gamma_2")
    evaluate.write_tables(rows, out / "eval_worm")
    curves = evaluate.plot_curves(worm, "WormTangle-v0", out / "eval_worm" / "curves.png")
    _say(f"   WormTangle-v0, the agent's worm on each gait among gamma = 2 worms, "
         f"seeds 10000-{10_000 + episodes - 1}:")
    _say(evaluate.format_markdown(rows, ("policy", "episodes", "return_mean", "return_sem",
                                         "diff_return_mean", "diff_return_sem", "T_c_final",
                                         "T_c_late", "T_f_final", "effort", "blowups")))
    _say(f"   T_c(t) per policy -> {curves}")

    run = out / "ppo_meanfield"
    shutil.rmtree(run, ignore_errors=True)
    steps = 8192 if quick else 100_000
    train_config = ppo.make_config("MeanFieldTangle-v0", seed=seed, overrides=[
        f"eval_freq={steps // 4}", "eval_episodes=20", "final_eval_episodes=0",
        "gammas=[0.1, 2.0]"])
    train_config["n_timesteps"] = steps
    start = time.perf_counter()
    ppo.train(train_config, run, progress_bar=not quick)
    _say(f"   PPO on MeanFieldTangle-v0: {train_config['n_timesteps']} steps in "
         f"{time.perf_counter() - start:.0f} s -> {run} (learning curve {run / 'learning_curve.png'})")
    n = 20 if quick else 100
    policies = {"ppo": load_policy(run)}
    shown = "ppo"
    if PRETRAINED in pretrained_models():       # the shipped 300k-step model
        policies["pretrained"] = load_pretrained(PRETRAINED)
        shown = "pretrained"
    policies.update({**gaits, "straight": "straight", "random": "random"})
    video = {"gait_gamma_2": [], shown: []}
    mf = evaluate.evaluate_policies(policies, {"env_id": "MeanFieldTangle-v0"},
                                    range(10_000, 10_000 + n), progress=False, video=video)
    mf_rows = evaluate.table_rows(mf, "MeanFieldTangle-v0", reference="gait_gamma_2")
    evaluate.write_tables(mf_rows, out / "eval_meanfield")
    plot = evaluate.plot_score_vs_gamma(mf_rows, gaits, "MeanFieldTangle-v0",
                                        out / "eval_meanfield" / "score_vs_gamma.png")
    gif = evaluate.write_side_by_side(video["gait_gamma_2"], video[shown],
                                      out / "eval_meanfield" / "side_by_side.gif", every=1)
    _say(f"   MeanFieldTangle-v0, return = final eq. 13 count, seeds 10000-{10_000 + n - 1}, "
         f"differences paired by seed against the gamma = 2 gait ('pretrained': "
         f"agents/pretrained/{PRETRAINED}, see its README):")
    _say(evaluate.format_markdown(mf_rows, ("policy", "episodes", "return_mean", "return_sem",
                                            "diff_return_mean", "diff_return_sem", "effort")))
    _say(f"   score against gamma -> {plot}")
    _say(f"   video, gait gamma = 2 (left) and {shown} (right), seed 10000 -> {gif}")
    return {"worm_tangle": rows, "meanfield": mf_rows, "plot": str(plot), "video": str(gif)}


def _load(path: Path):
    from wormenv.sim import Trajectory
    return Trajectory.load(path)
