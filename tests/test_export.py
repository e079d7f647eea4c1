"""Exports read back with the libraries the other tools use: ase (extended XYZ), vtk (.vtp)."""
from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from wormenv.cli import main
from wormenv.export import contact_degree, export_trajectory
from wormenv.sim.trajectory import Trajectory
from wormenv.viewer import example_trajectory


@pytest.fixture(scope="module")
def traj():
    return example_trajectory(n_worms=5, n_frames=4, n_vertices=12, seed=7)


def _brute_degree(x, r):
    """Per vertex: other worms with some segment closer than 2r (every vertex-segment pair)."""
    n_worms, n, _ = x.shape
    out = np.zeros((n_worms, n), dtype=int)
    a, b = x[:, :-1], x[:, 1:]
    for i in range(n_worms):
        for j in range(n_worms):
            if i == j:
                continue
            p = x[i][:, None, :]                                   # (n, 1, 3)
            d = b[j] - a[j]
            t = np.clip(np.sum((p - a[j]) * d, -1) / np.sum(d * d, -1), 0, 1)
            dist = np.linalg.norm(p - (a[j] + t[..., None] * d), axis=-1).min(axis=1)
            out[i] += dist < 2 * r
    return out


def test_contact_degree_parallel_and_crossing_worms():
    s = np.linspace(0, 10, 11)
    x = np.zeros((3, 11, 3))
    x[0, :, 0] = s                      # along x
    x[1, :, 0] = s
    x[1, :, 1] = 1.0                    # parallel, 1 mm away: touches along its whole length
    x[2, :, 0] = 5.0
    x[2, :, 1] = s - 5.0
    x[2, :, 2] = 3.0                    # crosses above at x = 5, 3 mm up: never within 2r
    deg = contact_degree(x, r=0.625)
    assert deg[0].tolist() == [1] * 11 and deg[1].tolist() == [1] * 11
    assert deg[2].tolist() == [0] * 11
    x[2, :, 2] = 0.5                    # now 0.5 mm above worm 0 at its vertex 5 only
    deg = contact_degree(x, r=0.625)
    assert deg[0, 5] == 2 and deg[0, 0] == 1
    assert deg[2].max() == 2 and deg[2, 0] == 0    # its middle touches both, its ends neither


def test_contact_degree_matches_brute_force(traj):
    for f in range(len(traj)):
        np.testing.assert_array_equal(contact_degree(traj.positions[f], 1.5),
                                      _brute_degree(traj.positions[f], 1.5))


def test_xyz_reads_back_with_ase(tmp_path, traj):
    ase_io = pytest.importorskip("ase.io", reason="ase (test extra) reads extended XYZ")
    path = export_trajectory(traj, tmp_path / "run.xyz")
    frames = ase_io.read(path, index=":", format="extxyz")
    assert len(frames) == len(traj)
    for f, atoms in enumerate(frames):
        np.testing.assert_allclose(atoms.positions, traj.positions[f].reshape(-1, 3), atol=1e-6)
        assert atoms.arrays["worm"].tolist() == np.repeat(np.arange(5), 12).tolist()
        assert atoms.arrays["vertex"].tolist() == np.tile(np.arange(12), 5).tolist()
        np.testing.assert_allclose(atoms.arrays["radius"], 0.5)
        assert atoms.info["Time"] == pytest.approx(traj.times[f])
        assert atoms.info["frame"] == f


def _read_vtp(file):
    """One .vtp frame read back by vtk's own XML PolyData reader, as numpy arrays."""
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

    reader = vtkXMLPolyDataReader()
    reader.SetFileName(str(file))
    reader.Update()
    poly = reader.GetOutput()
    lines = poly.GetLines()
    pd, cd, fd = poly.GetPointData(), poly.GetCellData(), poly.GetFieldData()
    return {"points": vtk_to_numpy(poly.GetPoints().GetData()),
            "n_lines": poly.GetNumberOfLines(), "n_cells": poly.GetNumberOfCells(),
            "offsets": vtk_to_numpy(lines.GetOffsetsArray()),
            "connectivity": vtk_to_numpy(lines.GetConnectivityArray()),
            "point": {pd.GetArrayName(k): vtk_to_numpy(pd.GetArray(k))
                      for k in range(pd.GetNumberOfArrays())},
            "cell": {cd.GetArrayName(k): vtk_to_numpy(cd.GetArray(k))
                     for k in range(cd.GetNumberOfArrays())},
            "field": {fd.GetArrayName(k): vtk_to_numpy(fd.GetArray(k))
                      for k in range(fd.GetNumberOfArrays())}}


def test_vtk_series_reads_back_with_vtk(tmp_path, traj):
    pytest.importorskip("vtkmodules.vtkIOXML", reason="vtk (export extra) reads .vtp back")
    path = export_trajectory(traj, tmp_path / "run", format="vtk", r=1.5)
    assert path.suffix == ".pvd"
    datasets = ET.parse(path).getroot().find("Collection").findall("DataSet")
    assert [float(d.get("timestep")) for d in datasets] == pytest.approx(traj.times, rel=1e-9)
    assert len(datasets) == len(traj) == 4
    worm, vertex = np.repeat(np.arange(5), 12), np.tile(np.arange(12), 5)
    for f, d in enumerate(datasets):
        assert d.get("file") == f"run/run_{f:05d}.vtp"
        vtp = _read_vtp(path.parent / d.get("file"))
        assert vtp["points"].shape == (5 * 12, 3)
        np.testing.assert_array_equal(vtp["points"],
                                      traj.positions[f].reshape(-1, 3).astype(np.float32))
        # one polyline per worm, through its vertices tail to head, and no other cells
        assert vtp["n_lines"] == vtp["n_cells"] == 5
        assert vtp["offsets"].tolist() == [12 * w for w in range(6)]
        assert vtp["connectivity"].tolist() == list(range(60))
        assert set(vtp["point"]) == {"worm", "vertex", "radius", "contact_degree"}
        assert vtp["point"]["worm"].tolist() == worm.tolist()
        assert vtp["point"]["vertex"].tolist() == vertex.tolist()
        np.testing.assert_array_equal(vtp["point"]["radius"], np.float32(0.5))
        expected = _brute_degree(traj.positions[f], 1.5)
        np.testing.assert_array_equal(vtp["point"]["contact_degree"].reshape(5, 12), expected)
        assert vtp["cell"]["worm"].tolist() == list(range(5))
        assert vtp["field"]["TimeValue"].tolist() == [traj.times[f]]
    # the frames differ, so a stale array carried over from one frame to the next would show
    assert not np.array_equal(_read_vtp(path.parent / datasets[0].get("file"))["points"],
                              _read_vtp(path.parent / datasets[-1].get("file"))["points"])
    assert any(_brute_degree(traj.positions[f], 1.5).any() for f in range(len(traj)))


def test_vtk_missing_names_the_extra(tmp_path, traj, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "vtkmodules.vtkIOXML", None)     # as if vtk were absent
    with pytest.raises(ImportError, match=r"pip install wormenv\[export\]"):
        export_trajectory(traj, tmp_path / "run.pvd")
    assert not (tmp_path / "run").exists() and not (tmp_path / "run.pvd").exists()
    traj.save(tmp_path / "t.npz")
    assert main(["export", str(tmp_path / "t.npz"), "--format", "vtk"]) == 2
    assert "pip install wormenv[export]" in capsys.readouterr().err


def test_importing_the_exporter_and_the_cli_does_not_import_vtk():
    code = ("import sys, wormenv, wormenv.export, wormenv.cli; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('vtk', 'vtkmodules')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_json_round_trip(tmp_path, traj):
    path = export_trajectory(traj, tmp_path / "run.json")
    doc = json.loads(path.read_text())
    assert doc["n_worms"] == 5 and doc["units"]["length"] == "mm"
    np.testing.assert_allclose(doc["positions"], traj.positions, atol=1e-4)
    assert doc["head_state"]["controlled"][0][0] is True


def test_export_command_and_errors(tmp_path, traj, capsys):
    traj.save(tmp_path / "run.npz")
    assert main(["export", str(tmp_path / "run.npz"), "--format", "xyz"]) == 0
    assert (tmp_path / "run.xyz").read_text().startswith("60\n")
    if importlib.util.find_spec("vtkmodules") is not None:      # vtk: the export extra
        assert main(["export", str(tmp_path / "run.npz"), "--format", "vtk"]) == 0
        assert (tmp_path / "run.pvd").is_file()
        assert len(list((tmp_path / "run").glob("*.vtp"))) == 4
        assert "wrote" in capsys.readouterr().out
    with pytest.raises(ValueError, match="format"):
        export_trajectory(traj, tmp_path / "run.bin")
    with pytest.raises(ValueError, match="format must be one of"):
        export_trajectory(traj, tmp_path / "run.xyz", format="pdb")
    with pytest.raises(ValueError, match="r must be"):
        contact_degree(traj.positions[0], r=-1)
    assert main(["export", str(tmp_path / "nope.npz"), "--format", "json"]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_trajectory_round_trips_through_npz_then_export(tmp_path):
    x = np.zeros((1, 2, 3, 3))
    x[0, :, :, 0] = np.arange(3)
    x[0, 1, :, 1] = 4.0
    t = Trajectory(np.array([0.0]), x)
    text = export_trajectory(t, tmp_path / "a.xyz").read_text().splitlines()
    assert text[0] == "6" and text[2].split()[:4] == ["X", "0.000000", "0.000000", "0.000000"]
