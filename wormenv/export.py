"""Trajectories out to the tools physicists look at filaments with: OVITO, ParaView, anything JSON.

:func:`export_trajectory` writes a :class:`~wormenv.sim.trajectory.Trajectory` as

- ``"xyz"``: extended XYZ, one block per frame, one "atom" per vertex with the per-atom columns
  ``worm`` (worm id), ``vertex`` (0 the tail, n-1 the head) and ``radius`` (mm); the comment line
  carries ``Time`` (s) and ``frame``. OVITO and ``ase.io.read`` read it; in OVITO, "Create bonds"
  with a cutoff of 1.5 edge lengths draws each worm's chain of links.
- ``"vtk"``: a VTK PolyData time series for ParaView: one ``.vtp`` file per frame (written by
  the ``vtk`` package's own XML PolyData writer), each worm one polyline, with per-point ``worm``,
  ``vertex``, ``radius`` and ``contact_degree`` (how many *other* worms come within contact range
  2r of that vertex, r the tube radius of the tangle measures), per-cell ``worm`` and the frame's
  time as field data ``TimeValue``, plus a ``.pvd`` collection at ``path`` that ParaView opens as
  one animated data set. ``vtk`` is the optional extra ``wormenv[export]``, imported only here.
- ``"json"``: times, positions (mm, rounded to 0.1 um), the head state and meta in one file.

>>> import numpy as np, tempfile, pathlib
>>> from wormenv.sim.trajectory import Trajectory
>>> from wormenv.export import export_trajectory
>>> x = np.zeros((2, 3, 5, 3)); x[..., 0] = np.arange(5); x[:, 1, :, 1] = 1.0; x[:, 2, :, 1] = 9.0
>>> traj = Trajectory(np.array([0.0, 0.1]), x)
>>> out = export_trajectory(traj, pathlib.Path(tempfile.mkdtemp()) / "run.xyz", format="xyz")
>>> out.read_text().splitlines()[0]
'15'
>>> contact_degree(x[0], r=0.625)[:, 0].tolist()     # worms 0 and 1 touch, worm 2 is alone
[1, 1, 0]
"""
from __future__ import annotations

import json
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np
from numba import njit

from wormenv._validate import check_choice, check_positive
from wormenv.geometry import point_segment_distance_sq
from wormenv.topology.contact import touching_pairs
from wormenv.topology.curves import pack_curves

FORMATS = ("xyz", "vtk", "json")
SUFFIXES = {"xyz": ".xyz", "vtk": ".pvd", "json": ".json"}


# --- contact degree per vertex ----------------------------------------------------------------
@njit(cache=True)
def _vertex_contact_degree(flat, offsets, pairs, cutoff_sq, degree):
    """degree[v] += 1 for each touching pair (i, j) and each vertex v of i within the cutoff of
    the polyline j (and the same from j to i). Only the pairs the broadphase found are visited."""
    for p in range(pairs.shape[0]):
        for side in range(2):
            a = pairs[p, side]
            b = pairs[p, 1 - side]
            for v in range(offsets[a], offsets[a + 1]):
                for s in range(offsets[b], offsets[b + 1] - 1):
                    if point_segment_distance_sq(flat[v, 0], flat[v, 1], flat[v, 2],
                                                 flat, s) < cutoff_sq:
                        degree[v] += 1
                        break


def contact_degree(positions, r: float, pairs=None) -> np.ndarray:
    """(N, n) int: for each vertex, the number of other worms whose centreline is closer than 2r.

    ``positions`` is one frame (N, n, 3), mm; ``r`` the tube radius (two tubes of radius r touch
    below 2r, as in the contact link of eq. 2). ``pairs`` are the touching worm pairs if already
    known (``TangleStats.touching``); else one broadphase finds them, so no all-pairs work is done.
    """
    r = check_positive("r", r)
    flat, offsets = pack_curves("positions", positions)    # finite, real, (n_i, 3) curves
    lengths = np.diff(offsets)
    if np.any(lengths != lengths[0]):
        raise ValueError(f"positions must have shape (N, n, 3), every worm with the same n; "
                         f"got worms of {sorted(set(lengths.tolist()))} vertices")
    if pairs is None:
        pairs = touching_pairs(flat, offsets, r)
    pairs = np.ascontiguousarray(pairs, dtype=np.int64).reshape(-1, 2)
    degree = np.zeros(len(flat), dtype=np.int64)
    _vertex_contact_degree(flat, offsets, pairs, (2.0 * r) ** 2, degree)
    return degree.reshape(len(lengths), int(lengths[0]))


def _frames(n: int, progress: bool, desc: str):
    if not progress:
        return range(n)
    from tqdm import tqdm

    return tqdm(range(n), desc=desc, unit="frame")


# --- writers ----------------------------------------------------------------------------------
def _radius(traj) -> float:
    return float(traj.meta.get("params", {}).get("worm", {}).get("radius", 0.5))


def _write_xyz(traj, path: Path, progress: bool) -> Path:
    n_worms, n = traj.n_worms, traj.n_vertices
    worm = np.repeat(np.arange(n_worms), n)
    vertex = np.tile(np.arange(n), n_worms)
    radius = _radius(traj)
    header = "Properties=species:S:1:pos:R:3:worm:I:1:vertex:I:1:radius:R:1"
    with path.open("w") as fh:
        for i in _frames(len(traj), progress, "xyz"):
            pts = traj.positions[i].reshape(-1, 3)
            fh.write(f"{len(pts)}\n{header} Time={traj.times[i]:.9g} frame={i}\n")
            np.savetxt(fh, np.column_stack([pts, worm, vertex, np.full(len(pts), radius)]),
                       fmt="X %.6f %.6f %.6f %d %d %.6g")
    return path


def _vtk_modules():
    """The few vtk modules the writer needs, imported on first use: ``import vtk`` takes about a
    second, which neither ``import wormenv`` nor the CLI should pay for."""
    try:
        from vtkmodules.util.numpy_support import numpy_to_vtk, numpy_to_vtkIdTypeArray
        from vtkmodules.vtkCommonCore import vtkPoints
        from vtkmodules.vtkCommonDataModel import vtkCellArray, vtkPolyData
        from vtkmodules.vtkIOXML import vtkXMLPolyDataWriter
    except ImportError as exc:
        raise ImportError("format 'vtk' needs the vtk package (VTK 9): "
                          "pip install wormenv[export]  (or: pip install vtk)") from exc
    return numpy_to_vtk, numpy_to_vtkIdTypeArray, vtkPoints, vtkCellArray, vtkPolyData, \
        vtkXMLPolyDataWriter


def _named(numpy_to_vtk, name: str, values):
    array = numpy_to_vtk(np.ascontiguousarray(values), deep=True)
    array.SetName(name)
    return array


def _write_vtk(traj, path: Path, progress: bool, r: float | None) -> Path:
    (numpy_to_vtk, numpy_to_vtkIdTypeArray, vtkPoints, vtkCellArray, vtkPolyData,
     vtkXMLPolyDataWriter) = _vtk_modules()
    r = traj.contact_radius() if r is None else check_positive("r", r)
    n_worms, n = traj.n_worms, traj.n_vertices
    # the topology is the same in every frame: one polyline per worm through its n vertices in
    # order (tail to head); only the points, the contact degree and the time change per frame
    lines = vtkCellArray()
    lines.SetData(numpy_to_vtkIdTypeArray(np.arange(n_worms + 1, dtype=np.int64) * n, deep=True),
                  numpy_to_vtkIdTypeArray(np.arange(n_worms * n, dtype=np.int64), deep=True))
    poly = vtkPolyData()
    poly.SetLines(lines)
    point_data = poly.GetPointData()
    point_data.AddArray(_named(numpy_to_vtk, "worm", np.repeat(np.arange(n_worms), n)
                               .astype(np.int32)))
    point_data.AddArray(_named(numpy_to_vtk, "vertex", np.tile(np.arange(n), n_worms)
                               .astype(np.int32)))
    point_data.AddArray(_named(numpy_to_vtk, "radius",
                               np.full(n_worms * n, _radius(traj), dtype=np.float32)))
    poly.GetCellData().AddArray(_named(numpy_to_vtk, "worm", np.arange(n_worms, dtype=np.int32)))
    writer = vtkXMLPolyDataWriter()
    writer.SetInputData(poly)
    writer.SetDataModeToAppended()
    writer.EncodeAppendedDataOff()          # raw binary, zlib-compressed (the writer's default)

    folder = path.with_suffix("")
    folder.mkdir(parents=True, exist_ok=True)
    entries = []
    for i in _frames(len(traj), progress, "vtk"):
        frame = traj.positions[i]
        points = vtkPoints()
        points.SetData(numpy_to_vtk(frame.reshape(-1, 3).astype(np.float32), deep=True))
        poly.SetPoints(points)
        point_data.AddArray(_named(numpy_to_vtk, "contact_degree",   # replaces the last frame's
                                   contact_degree(frame, r).reshape(-1).astype(np.int32)))
        poly.GetFieldData().AddArray(_named(numpy_to_vtk, "TimeValue",
                                            np.array([traj.times[i]], dtype=np.float64)))
        name = folder / f"{folder.name}_{i:05d}.vtp"
        writer.SetFileName(str(name))
        if writer.Write() != 1:
            raise OSError(f"vtk could not write {name}")
        entries.append(f'    <DataSet timestep="{traj.times[i]:.9g}" group="" part="0" '
                       f'file={quoteattr(folder.name + "/" + name.name)}/>')
    path.write_text('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n'
                    "  <Collection>\n" + "\n".join(entries) + "\n  </Collection>\n</VTKFile>\n")
    return path


def _write_json(traj, path: Path) -> Path:
    from wormenv.io import jsonable

    doc = {"format": "wormenv-trajectory", "version": 1, "units": {"time": "s", "length": "mm"},
           "n_worms": traj.n_worms, "n_vertices": traj.n_vertices,
           "times": traj.times.tolist(), "positions": np.round(traj.positions, 4).tolist(),
           "head_state": jsonable(traj.head_state), "meta": traj.meta}
    path.write_text(json.dumps(doc, separators=(",", ":")))
    return path


def export_trajectory(traj, path, format: str | None = None, *, r: float | None = None,
                      progress: bool = False) -> Path:
    """Write ``traj`` to ``path`` as ``format`` ("xyz", "vtk" or "json"; default from the suffix).

    For "vtk", ``path`` is the ``.pvd`` collection and the per-frame ``.vtp`` files go to a folder
    of the same name beside it; ``r`` is the tube radius of the contact degree (default the
    trajectory's contact radius, h_eff = 1.25 h). Returns the path written.
    """
    path = Path(path)
    if format is None:
        by_suffix = {v: k for k, v in SUFFIXES.items()} | {".vtp": "vtk", ".vtk": "vtk"}
        if path.suffix.lower() not in by_suffix:
            raise ValueError(f"format is needed for path {path.name!r}: one of {FORMATS}, or a "
                             f"path ending in {', '.join(SUFFIXES.values())}")
        format = by_suffix[path.suffix.lower()]
    format = check_choice("format", format, FORMATS)
    if format == "vtk" and path.suffix.lower() != ".pvd":
        path = path.with_suffix(".pvd")
    path.parent.mkdir(parents=True, exist_ok=True)
    if format == "xyz":
        return _write_xyz(traj, path, progress)
    if format == "vtk":
        return _write_vtk(traj, path, progress, r)
    return _write_json(traj, path)
