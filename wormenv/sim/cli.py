"""``wormenv simulate``: run the rod simulator from the command line.

    wormenv simulate --preset paper-slow --ic 8_worms --gamma 2 --t-alpha 200 --out run.npz

writes the trajectory (``run.npz``), a T_c(t) plot (``run_tc.png``) and a video (``run.mp4``
when an ffmpeg writer is installed, else ``run.gif``), with a progress bar on stderr. The run
goes in chunks, so that a numerical blow-up still leaves the frames recorded before it on disk
(exit status 3).
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from wormenv._validate import check_finite, check_int, check_positive

FIDELITIES = ("fast", "paper", "accurate")
SCENES = ("dish", "free", "periodic")
EXIT_UNSTABLE = 3


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "simulate", help="run the 3D rod simulator; write the trajectory, a T_c(t) plot, a video",
        description="Simulate active worms (supplement sec. 2.2-2.3) from a preset and an initial "
                    "condition; write the trajectory (.npz), the total contact link T_c(t) at "
                    "r = 1.25 h as a plot, and an animation.")
    p.add_argument("--preset", default="paper-slow", help="parameter preset: paper-slow | paper-fast | paper-s10 "
                   "(paper-slow at Fig. S10's 160 mm/s)")
    p.add_argument("--ic", default="8_worms",
                   help="initial condition: 8_worms, 30_worms, 30_worms_tight, 100_worms, "
                        "21_worms_tangled_IC, random:N (N random worms in the 8_worms dish, or "
                        "random:N:R in a dish of R mm), or a .mat / .npz file (its last frame)")
    p.add_argument("--gamma", type=float, default=None,
                   help="chirality number gamma = alpha / (2 pi lambda) (default: the preset's)")
    length = p.add_mutually_exclusive_group()
    length.add_argument("--t-alpha", type=float, default=None, dest="t_alpha",
                        help="duration in units of 1/alpha (alpha t; default 200)")
    length.add_argument("--time", type=float, default=None, help="duration in seconds")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--fidelity", default="paper", help=f"one of {', '.join(FIDELITIES)}")
    p.add_argument("--scene", default="dish", help=f"one of {', '.join(SCENES)}")
    p.add_argument("--relax-overlaps", action="store_true", dest="relax_overlaps",
                   help="first separate interpenetrating worm tubes (scenes.relax_overlaps): "
                        "needed to start accurate (segment contact) from 21_worms_tangled_IC")
    p.add_argument("--record-every", type=float, default=None, dest="record_every",
                   help="seconds between recorded frames (default: about 200 frames)")
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", dest="changes",
                   help="change a parameter, e.g. --set worm__friction=0.2 --set dt=2e-4 "
                        "(repeatable; names as in wormenv.params.Params.replace)")
    p.add_argument("--out", default="run.npz", help="trajectory file (.npz; default run.npz)")
    p.add_argument("--video", default=None,
                   help="animation path (.mp4 or .gif; default next to --out)")
    p.add_argument("--no-video", action="store_true", dest="no_video", help="write no animation")
    p.add_argument("--no-plot", action="store_true", dest="no_plot", help="write no T_c(t) plot")
    p.add_argument("--tc-radius", type=float, default=None, dest="tc_radius",
                   help="tube radius r of T_c in mm (default h_eff = 1.25 h)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=simulate_command)


def _parse_changes(items: list[str]) -> dict:
    """NAME=VALUE strings to keyword arguments (numbers, true/false, or strings)."""
    changes = {}
    for item in items:
        name, sep, raw = item.partition("=")
        if not sep or not name:
            raise ValueError(f"--set must look like NAME=VALUE, got {item!r}")
        try:
            value = json.loads(raw)
        except json.JSONDecodeError:
            value = raw
        changes[name.strip()] = value
    return changes


def _initial_condition(spec: str, params, seed: int):
    """An InitialCondition from a name, random:N[:R], or a .mat / .npz path."""
    from wormenv.sim import initial

    if spec.startswith("random:"):
        parts = spec.split(":")[1:]
        if not 1 <= len(parts) <= 2:
            raise ValueError(f"ic must look like random:N or random:N:R, got {spec!r}")
        try:
            n_worms = int(parts[0])
            radius = float(parts[1]) if len(parts) == 2 else \
                initial.named_initial_condition("8_worms", params.worm).dish_radius
        except ValueError:
            raise ValueError(f"ic must look like random:N or random:N:R, got {spec!r}") from None
        # a stream of its own, so the layout does not shift the simulation's noise
        rng = np.random.default_rng([seed, 1])
        return initial.random_worms(n_worms, radius, params.worm, rng, name=spec)
    path = Path(spec)
    if path.suffix.lower() in (".mat", ".npz"):
        from wormenv.io import read_centrelines

        data = read_centrelines(path)
        return initial.InitialCondition(data.positions[-1], data.dish_radius, path.stem)
    if spec not in initial.NAMED:
        raise ValueError(f"ic must be one of {list(initial.NAMED)}, random:N[:R], or a .mat/.npz "
                         f"file, got {spec!r}")
    from wormenv.sim.scenes import named_initial_condition

    return named_initial_condition(spec, params.worm)


def _outputs(args) -> tuple[Path, Path | None, Path | None]:
    out = Path(args.out)
    if out.suffix != ".npz":
        raise ValueError(f"out must end in .npz, got {out.name!r}")
    plot = None if args.no_plot else out.with_name(out.stem + "_tc.png")
    video = None
    if not args.no_video:
        from wormenv.render import has_mp4_writer

        video = Path(args.video) if args.video else out.with_suffix(
            ".mp4" if has_mp4_writer() else ".gif")
        if video.suffix.lower() not in (".gif", ".mp4"):
            raise ValueError(f"video must end in .gif or .mp4, got {video.name!r}")
        if video.suffix.lower() == ".mp4" and not has_mp4_writer():
            raise ValueError("video: .mp4 needs imageio-ffmpeg (pip install imageio-ffmpeg); "
                             "give a .gif path")
    return out, plot, video


def simulate_command(args) -> int:
    from wormenv.errors import SimulationUnstable
    from wormenv.params import preset
    from wormenv.sim import Simulator
    from wormenv.sim.trajectory import Trajectory

    if args.fidelity not in FIDELITIES:
        raise ValueError(f"fidelity must be one of {list(FIDELITIES)}, got {args.fidelity!r}")
    if args.scene not in SCENES:
        raise ValueError(f"scene must be one of {list(SCENES)}, got {args.scene!r}")
    seed = check_int("seed", args.seed, lo=0)
    out, plot, video = _outputs(args)
    changes = _parse_changes(args.changes)
    if args.gamma is not None:
        changes["drive__gamma"] = check_finite("gamma", args.gamma)
    params = preset(args.preset, **changes)
    if args.time is not None:
        duration = check_positive("time", args.time)
    else:
        t_alpha = 200.0 if args.t_alpha is None else check_positive("t_alpha", args.t_alpha)
        duration = t_alpha / params.drive.alpha
    ic = _initial_condition(args.ic, params, seed)
    if getattr(args, "relax_overlaps", False):
        from wormenv.sim.scenes import relax_overlaps
        ic = relax_overlaps(ic, params.worm)
    sim = Simulator(params, ic, scene=args.scene, fidelity=args.fidelity, seed=seed)

    n_steps = max(1, int(round(duration / sim.dt)))
    if args.record_every is not None:
        every = max(1, int(round(check_positive("record_every", args.record_every) / sim.dt)))
    else:
        every = max(1, n_steps // 200)
    # chunks of whole recording intervals: a blow-up loses at most one chunk
    n_frames = -(-n_steps // every)
    per_chunk = max(1, -(-n_frames // 50))
    from tqdm import tqdm

    bar = tqdm(total=n_steps, unit="step", desc="simulate", disable=args.quiet, file=sys.stderr)
    parts, done, status = [], 0, 0
    start = time.perf_counter()
    try:
        while done < n_steps:
            chunk = min(per_chunk * every, n_steps - done)
            parts.append(sim.run(chunk * sim.dt, every_steps=min(every, chunk)))
            done += chunk
            bar.update(chunk)
            bar.set_postfix(t_alpha=f"{sim.time * params.drive.alpha:.0f}")
    except SimulationUnstable as exc:
        print(f"wormenv simulate: unstable at t = {sim.time:.4g} s: {exc}", file=sys.stderr)
        status = EXIT_UNSTABLE
    finally:
        bar.close()
    wall = time.perf_counter() - start
    if not parts:
        print("wormenv simulate: nothing recorded before the blow-up", file=sys.stderr)
        return EXIT_UNSTABLE
    traj = Trajectory.concatenate(parts)
    traj.meta.update(preset=args.preset, cli=sys.argv[1:] if sys.argv else [],
                     wall_time_s=wall, steps=done, unstable=bool(status))
    traj.save(out)
    steps_per_s = done / wall if wall > 0 else float("inf")
    us = 1e6 * wall / (done * sim.n_worms * sim.n_vertices)
    print(f"{out}: {len(traj)} frames, {sim.n_worms} worms, {done} steps "
          f"(alpha t = {traj.times[-1] * params.drive.alpha:.1f}) in {wall:.1f} s "
          f"({steps_per_s:.0f} steps/s, {us:.3f} us per vertex-step)")
    if len(traj) > 1:
        print(f"  mean head speed {traj.mean_head_speed():.1f} mm/s, mean edge strain "
              f"{100 * traj.edge_strain()[1:].mean():.2f} %")
    if plot is not None:
        try:
            stats = traj.tangle_stats(args.tc_radius, frames=max(1, len(traj) // 100))
        except ModuleNotFoundError as exc:
            print(f"  no T_c plot: {exc}", file=sys.stderr)
        else:
            traj.plot_tangle(plot, args.tc_radius, stats=stats,
                             title=f"{args.ic}, gamma = {params.drive.gamma:g}, seed {seed}")
            print(f"  T_c at the end {stats['T_c'][-1]:.3f}, T_f {stats['T_f'][-1]:.3f} -> {plot}")
    if video is not None:
        from wormenv.render import save_animation

        save_animation(traj, video, progress=not args.quiet)
        print(f"  video -> {video}")
    return status
