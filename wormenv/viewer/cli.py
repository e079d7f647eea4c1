"""``wormenv view``: a trajectory as a standalone 3D viewer page (and, optionally, a still of
it); ``wormenv export``: the same trajectory for OVITO, ParaView or JSON (`wormenv.export`).

The commands live here, above both the simulator (which loads the file) and the exporters, so
that `wormenv.export` imports nothing of the simulator."""
from __future__ import annotations

import sys
from pathlib import Path

from wormenv.export import FORMATS
from wormenv.viewer import COLOUR_MODES


def register(subparsers) -> None:
    _register_export(subparsers)
    p = subparsers.add_parser(
        "view", help="write a standalone HTML 3D viewer of a trajectory (three.js, offline)",
        description="Write one self-contained HTML page that shows a run as 3D tubes, with an "
                    "orbit camera, play/pause, a time slider and a T_c(t) strip.")
    p.add_argument("file", help="a trajectory .npz (or an authors' .mat run)")
    p.add_argument("--out", default=None, help="page path (default: FILE with .html)")
    p.add_argument("--agent", type=int, action="append", default=None,
                   help="worm to highlight (repeat for several; default: the worms an agent "
                        "controlled, from the file)")
    p.add_argument("--colour", choices=COLOUR_MODES, default="worm", help="initial colouring")
    p.add_argument("--radius", type=float, default=None,
                   help="tube radius r in mm of T_c and the contact degree (default 1.25 h)")
    p.add_argument("--stats-every", type=int, default=None,
                   help="T_c every k-th frame (default: about 500 samples)")
    p.add_argument("--every", type=int, default=1, help="keep every k-th frame (default 1)")
    p.add_argument("--knots", action="store_true",
                   help="find each worm's knotted arc (about 100 frames typed; slow) for the "
                        "'knotted portion' colouring")
    p.add_argument("--screenshot", default=None,
                   help="also save a PNG still of the page (needs chromium and playwright)")
    p.set_defaults(func=_view)


def _view(args) -> int:
    from wormenv.sim.trajectory import Trajectory
    from wormenv.viewer import write_viewer

    traj = Trajectory.load(args.file)
    if args.every != 1:
        traj = traj.subsample(args.every)
    out = Path(args.out) if args.out else Path(args.file).with_suffix(".html")
    page = write_viewer(traj, out, agents=args.agent, r=args.radius,
                        stats_every=args.stats_every, colour=args.colour, knots=args.knots,
                        title=f"wormenv: {Path(args.file).name}", progress=True)
    print(f"wrote {page} ({page.stat().st_size / 1e6:.1f} MB, {len(traj)} frames, "
          f"{traj.n_worms} worms)")
    if args.screenshot:
        from wormenv.viewer.browser import browser_unavailable, screenshot

        reason = browser_unavailable()
        if reason:
            raise ValueError(f"screenshot: {reason}")
        print(f"wrote {screenshot(page, args.screenshot)}")
    return 0


def _register_export(subparsers) -> None:
    p = subparsers.add_parser(
        "export",
        help="write a trajectory as extended XYZ (OVITO), VTK PolyData (ParaView) or JSON",
        description="Export a wormenv trajectory .npz (or an authors' .mat run) for other tools.")
    p.add_argument("file", help="a trajectory .npz (or an authors' .mat)")
    p.add_argument("--format", choices=FORMATS, required=True)
    p.add_argument("--out", default=None,
                   help="output path (default: FILE with .xyz, .pvd or .json)")
    p.add_argument("--radius", type=float, default=None,
                   help="tube radius r in mm of the contact degree (vtk; default 1.25 h)")
    p.set_defaults(func=_cli_export)


def _cli_export(args) -> int:
    from wormenv.export import SUFFIXES, export_trajectory
    from wormenv.sim.trajectory import Trajectory

    traj = Trajectory.load(args.file)
    out = Path(args.out) if args.out else Path(args.file).with_suffix(SUFFIXES[args.format])
    try:
        written = export_trajectory(traj, out, args.format, r=args.radius, progress=True)
    except ImportError as exc:     # an optional writer (vtk) is not installed: say which, no trace
        print(f"wormenv export: error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {written} ({len(traj)} frames, {traj.n_worms} worms)")
    return 0
