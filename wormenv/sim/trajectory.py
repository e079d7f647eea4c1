"""Recorded runs: positions over time, the head drive's state, and what a physicist asks of them.

A :class:`Trajectory` holds ``times`` (F,) in s, ``positions`` (F, N, n, 3) in mm (vertex 0 the
tail, the last vertex the head), ``head_state`` {name: (F, N)} and a JSON-able ``meta`` dict
(the simulator puts ``dish_radius``, ``dt``, ``params``, ``seed``, ... there). It saves to one
``.npz`` with the keys of docs/sim_api.md, which :func:`wormenv.io.read_centrelines` reads too.

Measures over frames: head speeds from frame-to-frame displacements (as the reference numbers
were measured), edge strain, and the tangle measures T_c, T_f and the mean degree of
:mod:`wormenv.topology` at a contact radius r (default h_eff = 1.25 h).
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from wormenv._validate import check_int, check_positive
from wormenv.io import jsonable  # noqa: F401  (meta to JSON; re-exported)


@dataclass
class Trajectory:
    """Frames of a run: ``times`` (F,), ``positions`` (F, N, n, 3), ``head_state`` {name: (F, N)}."""

    times: np.ndarray
    positions: np.ndarray
    head_state: dict = field(default_factory=dict)
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        pos = np.asarray(self.positions)
        if pos.ndim != 4 or pos.shape[-1] != 3 or pos.shape[2] < 2 or pos.shape[1] < 1:
            raise ValueError(f"positions must have shape (frames, N, n, 3), got {pos.shape}")
        pos = np.ascontiguousarray(pos, dtype=np.float64)
        if not np.all(np.isfinite(pos)):
            raise ValueError("positions contains NaN or inf")
        times = np.ascontiguousarray(np.asarray(self.times, dtype=np.float64).reshape(-1))
        if times.shape[0] != pos.shape[0]:
            raise ValueError(f"times must have one entry per frame ({pos.shape[0]}), "
                             f"got {times.shape[0]}")
        if not np.all(np.isfinite(times)):
            raise ValueError("times contains NaN or inf")
        if np.any(np.diff(times) < 0):
            raise ValueError("times must be non-decreasing")
        head = {}
        for name, arr in dict(self.head_state or {}).items():
            arr = np.ascontiguousarray(np.asarray(arr))
            if arr.shape != pos.shape[:2]:
                raise ValueError(f"head_state[{name!r}] must have shape {pos.shape[:2]} "
                                 f"(frames, N), got {arr.shape}")
            head[str(name)] = arr
        if not isinstance(self.meta, dict):
            raise ValueError(f"meta must be a dict, got {type(self.meta).__name__}")
        self.positions, self.times, self.head_state = pos, times, head
        self.meta = jsonable(dict(self.meta))

    # --- shape and access ---------------------------------------------------------------------
    def __len__(self) -> int:
        return self.positions.shape[0]

    @property
    def n_worms(self) -> int:
        return self.positions.shape[1]

    @property
    def n_vertices(self) -> int:
        return self.positions.shape[2]

    @property
    def dish_radius(self) -> float | None:
        value = self.meta.get("dish_radius")
        return None if value is None else float(value)

    def frame(self, i: int) -> np.ndarray:
        """A fresh (N, n, 3) copy of frame ``i`` (negative counts from the end)."""
        i = check_int("i", i, lo=-len(self), hi=len(self) - 1)
        return self.positions[i].copy()

    def subsample(self, every: int) -> "Trajectory":
        """Every ``every``-th frame, the last one always kept."""
        every = check_int("every", every, lo=1)
        idx = np.arange(0, len(self), every)
        if idx[-1] != len(self) - 1:
            idx = np.append(idx, len(self) - 1)
        return Trajectory(self.times[idx], self.positions[idx],
                          {k: v[idx] for k, v in self.head_state.items()}, dict(self.meta))

    @classmethod
    def concatenate(cls, parts: list["Trajectory"]) -> "Trajectory":
        """Join runs recorded one after the other; a frame repeated at a seam is kept once."""
        parts = list(parts)
        if not parts:
            raise ValueError("parts must hold at least one Trajectory")
        times, pos, head = [parts[0].times], [parts[0].positions], {
            k: [v] for k, v in parts[0].head_state.items()}
        for prev, part in zip(parts, parts[1:]):
            if part.positions.shape[1:] != prev.positions.shape[1:]:
                raise ValueError(f"parts must share (N, n, 3): {prev.positions.shape[1:]} "
                                 f"vs {part.positions.shape[1:]}")
            if set(part.head_state) != set(head):
                raise ValueError("parts must share the same head_state names")
            start = 1 if part.times[0] == prev.times[-1] else 0
            if part.times[start:start + 1].size and part.times[start] < prev.times[-1]:
                raise ValueError("parts must be in time order")
            times.append(part.times[start:])
            pos.append(part.positions[start:])
            for k in head:
                head[k].append(part.head_state[k][start:])
        return cls(np.concatenate(times), np.concatenate(pos),
                   {k: np.concatenate(v) for k, v in head.items()}, dict(parts[-1].meta))

    # --- files --------------------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Write an ``.npz``: times, positions, dish_radius (if any), head_<name>, meta (JSON)."""
        path = Path(path)
        if path.suffix != ".npz":
            raise ValueError(f"path must end in .npz, got {path.name!r}")
        arrays = {"times": self.times, "positions": self.positions,
                  "meta": np.array(json.dumps(self.meta))}
        if self.dish_radius is not None:
            arrays["dish_radius"] = np.array(self.dish_radius)
        for name, arr in self.head_state.items():
            arrays[f"head_{name}"] = arr
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(path, **arrays)
        return path

    @classmethod
    def load(cls, path: str | Path) -> "Trajectory":
        """Read a Trajectory ``.npz``, or an authors' ``.mat`` run (see :meth:`from_mat`)."""
        path = Path(path)
        if not path.is_file():
            raise ValueError(f"path {path} does not exist")
        if path.suffix.lower() == ".mat":
            return cls.from_mat(path)
        with np.load(path, allow_pickle=False) as data:
            if "positions" not in data:
                raise ValueError(f"path {path} has no 'positions' array")
            positions = data["positions"]
            if positions.ndim == 3:
                positions = positions[None]
            times = data["times"] if "times" in data else np.arange(len(positions), dtype=float)
            meta = json.loads(str(data["meta"])) if "meta" in data else {}
            if "dish_radius" in data:
                meta["dish_radius"] = float(data["dish_radius"])
            head = {k[5:]: data[k] for k in data.files if k.startswith("head_")}
        return cls(times, positions, head, meta)

    @classmethod
    def from_mat(cls, path: str | Path, frame_interval: float | None = None) -> "Trajectory":
        """An authors' ``.mat`` run (``W``: 3N x n x F) in mm; frames ``frame_interval`` s apart.

        The stored reference run has 201 frames over 40 000 steps of 0.373 ms, so the default
        interval is 200 paper-slow steps (74.5 ms) when the file has more than one frame.
        """
        from wormenv.io import read_mat
        from wormenv.params import preset

        data = read_mat(path)
        if frame_interval is None:
            frame_interval = 200 * preset("paper-slow").dt
        frame_interval = check_positive("frame_interval", frame_interval)
        times = frame_interval * np.arange(data.n_frames)
        meta = {"source": str(path)}
        if data.dish_radius is not None:
            meta["dish_radius"] = data.dish_radius
        return cls(times, data.positions, {}, meta)

    # --- measures -----------------------------------------------------------------------------
    def head_speeds(self) -> np.ndarray:
        """(F - 1, N) head speeds in mm/s from frame-to-frame displacements of the head vertex."""
        if len(self) < 2:
            raise ValueError("head speeds need at least 2 frames")
        dt = np.diff(self.times)
        if np.any(dt <= 0):
            raise ValueError("head speeds need strictly increasing times")
        step = np.linalg.norm(np.diff(self.positions[:, :, -1, :], axis=0), axis=-1)
        return step / dt[:, None]

    def mean_head_speed(self, start: int = 0) -> float:
        """Mean head speed (mm/s) over all worms and the frame intervals from ``start`` on."""
        start = check_int("start", start, lo=0, hi=len(self) - 2)
        return float(np.mean(self.head_speeds()[start:]))

    def edge_lengths(self) -> np.ndarray:
        """(F, N, n - 1) link lengths, mm."""
        return np.linalg.norm(np.diff(self.positions, axis=2), axis=-1)

    def edge_strain(self, rest_length: float | None = None) -> np.ndarray:
        """(F,) mean strain |e| / l0 - 1 per frame; l0 from ``meta['params']`` unless given."""
        if rest_length is None:
            worm = self.meta.get("params", {}).get("worm", {})
            if "length" in worm and "n_edges" in worm:
                rest_length = worm["length"] / worm["n_edges"]
            else:
                raise ValueError("rest_length is needed: meta has no params.worm length/n_edges")
        rest_length = check_positive("rest_length", rest_length)
        return self.edge_lengths().mean(axis=(1, 2)) / rest_length - 1.0

    def contact_radius(self) -> float:
        """The tube radius r of the tangle measures: h_eff of link contact from meta, else 0.625 mm."""
        worm = self.meta.get("params", {}).get("worm", {})
        return float(worm.get("radius", 0.5)) * float(worm.get("link_contact_radius_factor", 1.25))

    def tangle_stats(self, r: float | None = None, frames=None,
                     distance: str = "segment") -> dict:
        """T_c, T_f and the mean degree <d> at tube radius ``r`` for the chosen frames.

        Returns {"frame": (K,), "time": (K,), "T_c": (K,), "T_f": (K,), "mean_degree": (K,)};
        ``frames`` is None (all), an int step, or a sequence of frame indices; ``distance`` the
        contact test of `wormenv.topology.tangle_stats` (segment, vertex or midpoint).
        """
        from wormenv import topology

        r = self.contact_radius() if r is None else check_positive("r", r)
        if frames is None:
            idx = np.arange(len(self))
        elif isinstance(frames, (int, np.integer)) and not isinstance(frames, bool):
            step = check_int("frames", frames, lo=1)
            idx = np.arange(0, len(self), step)
            if idx[-1] != len(self) - 1:
                idx = np.append(idx, len(self) - 1)
        else:
            idx = np.asarray(frames, dtype=np.int64).reshape(-1)
            if idx.size == 0 or idx.min() < -len(self) or idx.max() >= len(self):
                raise ValueError(f"frames must index 0..{len(self) - 1}, got {frames!r}")
            idx = idx % len(self)
        out = {name: np.empty(idx.size) for name in ("T_c", "T_f", "mean_degree")}
        for k, i in enumerate(idx):
            stats = topology.tangle_stats(self.positions[i], r, distance=distance)
            out["T_c"][k] = stats.total_contact_link
            out["T_f"][k] = stats.tangled_fraction
            out["mean_degree"][k] = stats.mean_degree
        out["frame"] = idx
        out["time"] = self.times[idx]
        return out

    def export(self, path, format: str | None = None, **options):
        """Write the frames for OVITO / ParaView / a browser: ``format`` xyz (extended XYZ),
        vtk (a .pvd time series of .vtp PolyData) or json; see
        `wormenv.export.export_trajectory`."""
        from wormenv.export import export_trajectory

        return export_trajectory(self, path, format, **options)

    def plot_tangle(self, path: str | Path, r: float | None = None, frames=None,
                    stats: dict | None = None, title: str | None = None) -> Path:
        """Save a T_c(t) (and T_f) plot; the time axis is alpha t when meta knows alpha."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        stats = self.tangle_stats(r, frames) if stats is None else stats
        alpha = self.meta.get("params", {}).get("drive", {}).get("alpha")
        t = stats["time"] * alpha if alpha else stats["time"]
        fig, ax = plt.subplots(figsize=(6, 3.5), dpi=100)
        ax.plot(t, stats["T_c"], color="C0", label="$T_c$")
        ax.axhline(2.0, color="0.5", ls="--", lw=0.8, label="$T^*=2$")
        ax.set_xlabel(r"$\alpha t$" if alpha else "t (s)")
        ax.set_ylabel("$T_c$")
        ax2 = ax.twinx()
        ax2.plot(t, stats["T_f"], color="C1", lw=0.9, label="$T_f$")
        ax2.set_ylim(-0.02, 1.02)
        ax2.set_ylabel("$T_f$")
        lines = ax.get_lines() + ax2.get_lines()
        ax.legend(lines, [l.get_label() for l in lines], loc="upper left", fontsize=8)
        ax.set_title(title or f"{self.n_worms} worms, r = "
                     f"{self.contact_radius() if r is None else r:.3g} mm")
        fig.tight_layout()
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path)
        plt.close(fig)
        return path

    def __repr__(self) -> str:
        span = f"{self.times[0]:.4g}-{self.times[-1]:.4g} s" if len(self) else "empty"
        return (f"Trajectory(frames={len(self)}, n_worms={self.n_worms}, "
                f"n_vertices={self.n_vertices}, times={span})")

