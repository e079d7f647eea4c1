"""Gait parameters alpha, lambda, v from tracked 2D head trajectories (supplement sec. 2.4.3).

The supplement's procedure: low-pass filter the positions, take central differences for the
velocity v_i = (x_{i+1} - x_{i-1}) / 2 dt and the heading theta_i = arg v_i, low-pass filter
the (unwrapped) heading too, and read off

    alpha = < ((theta_{i+1} - theta_i) / dt)^2 >^{1/2},    v = < v_i . v_i >^{1/2}.

The supplement gives no formula for lambda; here it is the number of turning-direction switches
per unit time, a switch being a change in the sign of the smoothed turning rate that goes past
+-``switch_threshold`` * alpha (hysteresis, so that jitter around zero is not counted). With the
spacing l, gamma = alpha / (2 pi lambda) and R = v / (alpha l) follow (wormenv.params).

The filter is a zero-phase Butterworth low-pass (scipy.signal, forward-backward) standing in
for MATLAB's ``lowpass``. ``cutoff`` is a time, as the supplement quotes it (1/omega = 15 ms
for fast untangling gaits, 1.5 s for tangling ones): the pass band ends at 1 / cutoff Hz.

Readers: TrackMate spot-table CSV exports (one header row, or the four of TrackMate >= 7) and
plain ``t,x,y`` CSV files.
"""
from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import signal

from wormenv._validate import as_points, check_positive, check_range
from wormenv.params import chirality_number, loop_number

FILTER_ORDER = 4
MIN_SAMPLES = 32


@dataclass(frozen=True)
class GaitEstimate:
    """alpha (rad/s), flip_rate lambda (1/s) and speed v (length/s) of one track.

    ``gamma`` is alpha / (2 pi lambda); ``loop_number`` R = v / (alpha l) is set only when the
    spacing l was given. ``n_switches`` turning reversals were seen in ``duration`` seconds.
    """

    alpha: float
    flip_rate: float
    speed: float
    gamma: float
    loop_number: float | None
    spacing: float | None
    n_switches: int
    duration: float

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def low_pass(values: np.ndarray, dt: float, cutoff: float) -> np.ndarray:
    """Zero-phase Butterworth low-pass along axis 0, pass band up to 1 / cutoff Hz."""
    sos = signal.butter(FILTER_ORDER, 1.0 / cutoff, btype="low", fs=1.0 / dt, output="sos")
    return signal.sosfiltfilt(sos, values, axis=0)


def count_switches(turning_rate: np.ndarray, threshold: float) -> int:
    """Sign changes of ``turning_rate`` that cross from beyond +threshold to beyond -threshold
    (or back): the turning-direction switches."""
    state = 0
    n = 0
    for w in turning_rate[np.abs(turning_rate) > threshold]:
        s = 1 if w > 0 else -1
        if state and s != state:
            n += 1
        state = s
    return n


def estimate_gait(track, dt: float, cutoff: float, spacing: float | None = None, *,
                  switch_threshold: float = 0.5) -> GaitEstimate:
    """alpha, lambda, v (and gamma; R when ``spacing`` is given) from a head track.

    ``track`` is (n, 2) positions sampled every ``dt`` seconds; ``cutoff`` the filter time
    (seconds, > 2 dt). Raises ValueError for NaN / inf samples, a track shorter than
    max(32 samples, 4 cutoffs), one that does not move, does not turn, or never switches
    turning direction (lambda would be 0 and gamma infinite).
    """
    xy = as_points("track", track, dim=2, min_points=MIN_SAMPLES)
    dt = check_positive("dt", dt)
    cutoff = check_positive("cutoff", cutoff)
    if cutoff <= 2.0 * dt:
        raise ValueError(f"cutoff must exceed 2 dt = {2 * dt:g} s (the Nyquist limit), "
                         f"got {cutoff:g}")
    threshold = check_range("switch_threshold", switch_threshold, 0.0, 1.0, lo_open=True,
                            hi_open=True)
    if spacing is not None:
        spacing = check_positive("spacing", spacing)
    n = xy.shape[0]
    duration = (n - 1) * dt
    if duration < 4.0 * cutoff:
        raise ValueError(f"track is too short: {n} samples ({duration:g} s) but the filter "
                         f"needs at least 4 cutoffs ({4 * cutoff:g} s)")
    smooth = low_pass(xy, dt, cutoff)
    vel = (smooth[2:] - smooth[:-2]) / (2.0 * dt)
    speed2 = np.sum(vel * vel, axis=1)
    scale = max(float(np.ptp(xy, axis=0).max()), 1e-300)
    if not np.all(speed2 > (1e-9 * scale / dt) ** 2):
        raise ValueError("track does not move (zero smoothed velocity somewhere): the heading "
                         "is undefined")
    speed = math.sqrt(float(speed2.mean()))
    theta = low_pass(np.unwrap(np.arctan2(vel[:, 1], vel[:, 0])), dt, cutoff)
    omega = np.diff(theta) / dt
    # drop the filter's edge transients where there is room to
    margin = min(int(round(cutoff / dt)), omega.size // 8)
    if margin:
        omega = omega[margin:-margin]
    alpha = math.sqrt(float(np.mean(omega * omega)))
    if not alpha > 1e-9 / dt:
        raise ValueError("track has no turning (alpha = 0): the gait cannot be fitted")
    switches = count_switches(omega, threshold * alpha)
    if switches == 0:
        raise ValueError("track has no turning-direction switch, so lambda cannot be "
                         "estimated (gamma would be infinite): use a longer track")
    observed = omega.size * dt
    rate = switches / observed
    return GaitEstimate(alpha=alpha, flip_rate=rate, speed=speed,
                        gamma=chirality_number(alpha, rate),
                        loop_number=None if spacing is None else loop_number(speed, alpha, spacing),
                        spacing=spacing, n_switches=switches, duration=observed)


# --- readers -------------------------------------------------------------------------------
@dataclass(frozen=True)
class Track:
    """One tracked head: times ``t`` (m,), positions ``xy`` (m, 2) and, from TrackMate, the
    frame numbers ``frame`` (m,) (None for plain t,x,y files)."""

    t: np.ndarray
    xy: np.ndarray
    frame: np.ndarray | None = None

    def uniform(self, dt: float | None = None) -> tuple[np.ndarray, float]:
        """Positions on a uniform time grid and its step.

        With ``dt`` None the step is the median spacing of ``t``. With ``dt`` given, times are
        ``frame * dt`` when frame numbers are known (so an uncalibrated TrackMate export, whose
        POSITION_T counts frames, works), else ``t`` must be on a grid of ``dt``. Missing frames
        (gaps that are whole multiples of the step) are filled by linear interpolation;
        irregular sampling raises ValueError.
        """
        t = self.t
        if dt is not None and self.frame is not None:
            t = self.frame * check_positive("dt", dt)
        if t.size < 2:
            raise ValueError("a track needs at least 2 time points")
        steps = np.diff(t)
        if not np.all(steps > 0):
            raise ValueError("track times must be strictly increasing (duplicate frames?)")
        step = float(np.median(steps)) if dt is None else check_positive("dt", dt)
        ratio = steps / step
        if np.any(np.abs(ratio - np.rint(ratio)) > 0.01) or np.any(np.rint(ratio) < 1):
            raise ValueError(f"track is not sampled on a uniform grid of {step:g} s; pass dt")
        grid = t[0] + step * np.arange(int(round((t[-1] - t[0]) / step)) + 1)
        xy = np.column_stack([np.interp(grid, t, self.xy[:, k]) for k in range(2)])
        return xy, step


def _float(text: str) -> float | None:
    try:
        return float(text)
    except (TypeError, ValueError):
        return None


def read_trackmate_csv(path) -> dict[int, Track]:
    """Tracks from a TrackMate spot-table CSV export, keyed by TRACK_ID, sorted by frame.

    Accepts the one-row header of old exports and the four rows (keys, names, short names,
    units) of TrackMate >= 7. Spots that belong to no track are skipped. Times are POSITION_T
    (seconds when the image was calibrated; otherwise frames: pass dt to ``Track.uniform``).
    """
    path = Path(path)
    with path.open(newline="", encoding="utf-8-sig") as fh:
        rows = list(csv.reader(fh))
    header = None
    for k, row in enumerate(rows):
        keys = [c.strip().upper() for c in row]
        if "POSITION_X" in keys and "POSITION_Y" in keys:
            header, start = keys, k + 1
            break
    if header is None:
        raise ValueError(f"{path}: not a TrackMate spot table (no POSITION_X / POSITION_Y "
                         f"header)")
    need = ("TRACK_ID", "POSITION_X", "POSITION_Y")
    missing = [c for c in need if c not in header]
    if missing:
        raise ValueError(f"{path}: TrackMate table lacks column(s) {missing}")
    col = {name: header.index(name) for name in header}
    time_col = col.get("POSITION_T", col.get("FRAME"))
    if time_col is None:
        raise ValueError(f"{path}: TrackMate table has neither POSITION_T nor FRAME")
    data: dict[int, list] = {}
    for row in rows[start:]:
        if len(row) < len(header):
            continue
        x = _float(row[col["POSITION_X"]])
        if x is None:               # the extra header rows of TrackMate >= 7
            continue
        track_id = _float(row[col["TRACK_ID"]])
        if track_id is None:        # a spot not in any track
            continue
        y = _float(row[col["POSITION_Y"]])
        t = _float(row[time_col])
        frame = _float(row[col["FRAME"]]) if "FRAME" in col else t
        if y is None or t is None or frame is None:
            raise ValueError(f"{path}: unreadable spot row {row!r}")
        data.setdefault(int(track_id), []).append((frame, t, x, y))
    if not data:
        raise ValueError(f"{path}: no spots assigned to tracks")
    tracks = {}
    for track_id, spots in sorted(data.items()):
        arr = np.array(sorted(spots), dtype=float)
        tracks[track_id] = Track(t=arr[:, 1].copy(), xy=np.ascontiguousarray(arr[:, 2:4]),
                                 frame=arr[:, 0].copy())
    return tracks


def read_xy_csv(path) -> dict[int, Track]:
    """A plain CSV of t, x, y (header optional; named columns t, x, y are found by name)."""
    path = Path(path)
    with path.open(newline="", encoding="utf-8-sig") as fh:
        rows = [r for r in csv.reader(fh) if r and any(c.strip() for c in r)]
    if not rows:
        raise ValueError(f"{path}: empty file")
    idx = (0, 1, 2)
    if _float(rows[0][0]) is None:
        names = [c.strip().lower() for c in rows[0]]
        if all(n in names for n in ("t", "x", "y")):
            idx = tuple(names.index(n) for n in ("t", "x", "y"))
        rows = rows[1:]
    try:
        arr = np.array([[float(r[i]) for i in idx] for r in rows], dtype=float)
    except (ValueError, IndexError) as exc:
        raise ValueError(f"{path}: expected numeric t,x,y rows ({exc})") from None
    if arr.shape[0] < 2:
        raise ValueError(f"{path}: needs at least 2 rows of t,x,y")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{path}: contains NaN or inf")
    arr = arr[np.argsort(arr[:, 0], kind="stable")]
    return {0: Track(t=arr[:, 0].copy(), xy=np.ascontiguousarray(arr[:, 1:3]))}


def read_tracks(path) -> dict[int, Track]:
    """TrackMate spot table or plain t,x,y CSV, whichever the file is."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"tracks file {path} does not exist")
    with path.open(encoding="utf-8-sig") as fh:
        head = fh.read(4096).upper()
    if "POSITION_X" in head:
        return read_trackmate_csv(path)
    return read_xy_csv(path)


def estimate_track_gait(track: Track, cutoff: float, *, dt: float | None = None,
                        spacing: float | None = None, **kwargs) -> GaitEstimate:
    """``estimate_gait`` on a Track read from a file (resampled onto a uniform grid)."""
    xy, step = track.uniform(dt)
    return estimate_gait(xy, step, cutoff, spacing, **kwargs)

