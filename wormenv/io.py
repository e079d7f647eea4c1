"""Readers for worm centrelines on disk: the authors' ``.mat`` files and our ``.npz`` trajectories.

Both come back in mm as ``(frames, N, n, 3)`` arrays, so the topology toolkit, the simulator's
initial conditions and the command line share one reader.

The authors' files (``../shared/reference/README.md``) store worm i's x, y, z over n vertices in
rows 3i..3i+2 of a 3N x n array (``W0``, an initial condition) or a 3N x n x frames array (``W``,
a stored run), in simulation units of 5/3 mm; ``diskR`` is the dish radius (stored as uint8).
"""
from __future__ import annotations

import os
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wormenv.params import SIM_LENGTH_MM


def jsonable(value, strict: bool = False):
    """numpy scalars and arrays to plain Python, so that meta and headers survive JSON.

    ``strict``: NaN and inf become ``None`` (JSON ``null``), so the text is standard JSON that
    any reader takes; result files use it ("never reached" is a NaN in memory). Without it they
    stay, for headers whose readers are ours (an open box is ``inf``).
    """
    if isinstance(value, dict):
        return {str(k): jsonable(v, strict) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v, strict) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist(), strict) if strict else value.tolist()
    if isinstance(value, np.generic):
        value = value.item()
    if strict and isinstance(value, float) and not np.isfinite(value):
        return None
    return value


@dataclass
class Centrelines:
    """Worm centrelines read from a file: ``positions`` is (frames, N, n, 3) in mm."""

    positions: np.ndarray
    times: np.ndarray | None = None      # s, one per frame, when the file has them
    dish_radius: float | None = None     # mm
    source: str = ""

    @property
    def n_frames(self) -> int:
        return self.positions.shape[0]


def _rows_to_worms(rows: np.ndarray, name: str) -> np.ndarray:
    """(3N, n[, F]) rows of x, y, z per worm -> (F, N, n, 3)."""
    if rows.ndim == 2:
        rows = rows[:, :, None]
    if rows.ndim != 3 or rows.shape[0] % 3 != 0 or rows.shape[1] < 2:
        raise ValueError(f"{name} must be a 3N x n (x frames) array, got shape {rows.shape}")
    n_worms = rows.shape[0] // 3
    worms = rows.reshape(n_worms, 3, rows.shape[1], rows.shape[2])   # (N, xyz, n, F)
    return np.ascontiguousarray(worms.transpose(3, 0, 2, 1), dtype=np.float64)


def _check_file(path) -> Path:
    """``path`` as a Path to an existing file, or a ValueError saying what it is instead."""
    if not isinstance(path, (str, os.PathLike)):
        raise ValueError(f"path must be a str or a path, got {type(path).__name__}")
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"path {path} is a directory, not a .mat or .npz file")
    if not path.is_file():
        raise ValueError(f"path {path} does not exist")
    return path


def read_mat(path: str | Path) -> Centrelines:
    """An authors' ``.mat`` file (``W`` trajectory or ``W0`` initial condition), in mm."""
    import scipy.io

    path = _check_file(path)
    try:
        data = scipy.io.loadmat(path, mat_dtype=True)
    except Exception as exc:      # scipy's MatReadError, ValueError, TypeError on junk files
        raise ValueError(f"path {path} is not a readable .mat file: {exc}") from None
    key = "W" if "W" in data else "W0" if "W0" in data else None
    if key is None:
        raise ValueError(f"path {path} holds neither 'W' nor 'W0' (keys: "
                         f"{sorted(k for k in data if not k.startswith('__'))})")
    positions = _rows_to_worms(np.asarray(data[key], dtype=np.float64), f"{path}:{key}")
    positions *= SIM_LENGTH_MM
    dish = float(np.asarray(data["diskR"]).ravel()[0]) * SIM_LENGTH_MM if "diskR" in data else None
    return Centrelines(positions=positions, dish_radius=dish, source=str(path))


def read_npz(path: str | Path) -> Centrelines:
    """A wormenv ``.npz`` (a Trajectory or a single frame): key ``positions`` in mm."""
    path = _check_file(path)
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise ValueError(f"path {path} is not a readable .npz file: {exc}") from None
    if not isinstance(data, np.lib.npyio.NpzFile):
        raise ValueError(f"path {path} holds one array, not an .npz archive with 'positions'")
    with data:
        if "positions" not in data:
            raise ValueError(f"path {path} has no 'positions' array (keys: {sorted(data.files)})")
        positions = np.asarray(data["positions"], dtype=np.float64)
        times = np.asarray(data["times"], dtype=np.float64) if "times" in data else None
        dish = float(data["dish_radius"]) if "dish_radius" in data else None
    if positions.ndim == 3:
        positions = positions[None]
    if positions.ndim != 4 or positions.shape[-1] != 3:
        raise ValueError(f"positions in {path} must be (frames, N, n, 3) or (N, n, 3), "
                         f"got {positions.shape}")
    return Centrelines(positions=np.ascontiguousarray(positions), times=times,
                       dish_radius=dish, source=str(path))


def read_centrelines(path: str | Path) -> Centrelines:
    """Read a ``.mat`` or ``.npz`` file of worm centrelines (mm)."""
    path = _check_file(path)
    suffix = path.suffix.lower()
    if suffix == ".mat":
        return read_mat(path)
    if suffix == ".npz":
        return read_npz(path)
    raise ValueError(f"path must end in .mat or .npz, got {path.name!r}")
