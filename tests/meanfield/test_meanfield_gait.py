"""Gait fits (sec. 2.4.3) on simulated tracks, the TrackMate / t,x,y readers, and bad input."""
from __future__ import annotations

import csv
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from wormenv.cli import main as wormenv_main
from wormenv.meanfield.gait import (Track, estimate_gait, estimate_track_gait,
                                    read_trackmate_csv, read_tracks, read_xy_csv)
from wormenv.meanfield.heads import simulate_heads
from wormenv.params import chirality_number

# the slow simulations' gait (sec. 2.5, purple triangle): v = 110 mm/s, alpha = 8.4/s,
# lambda = 0.7/s; sampled at 100 frames/s
ALPHA, LAM, SPEED, DT = 8.4, 0.7, 110.0, 0.01


def simulated_track(duration, seed, rotational_noise=0.04):
    """A head track in mm and s from eq. 8 (l = 1 mm, so R = v / alpha in mm)."""
    h = simulate_heads(chirality_number(ALPHA, LAM), SPEED / ALPHA,
                       noise=rotational_noise / ALPHA, t=ALPHA * duration, n=1,
                       dt=ALPHA * DT, seed=seed)
    switches = int(np.count_nonzero(np.diff(h.turning[0])))
    return h.time / ALPHA, h.position[0].copy(), switches


@pytest.fixture(scope="module")
def long_track():
    return simulated_track(1500.0, seed=2)


def test_fit_recovers_alpha_lambda_v_within_10_percent(long_track):
    t, xy, switches = long_track
    noisy = xy + 0.1 * np.random.default_rng(0).standard_normal(xy.shape)   # 0.1 mm jitter
    e = estimate_gait(noisy, DT, cutoff=0.1, spacing=5.0)
    assert e.alpha == pytest.approx(ALPHA, rel=0.10)
    assert e.speed == pytest.approx(SPEED, rel=0.10)
    assert e.flip_rate == pytest.approx(LAM, rel=0.10)
    assert e.flip_rate == pytest.approx(switches / t[-1], rel=0.10)    # this track's own rate
    assert e.gamma == pytest.approx(e.alpha / (2 * math.pi * e.flip_rate))
    assert e.loop_number == pytest.approx(e.speed / (e.alpha * 5.0))
    assert e.loop_number == pytest.approx(SPEED / (ALPHA * 5.0), rel=0.10)
    assert all(math.isfinite(v) for v in (e.alpha, e.flip_rate, e.speed, e.gamma))


def test_fit_recovers_the_fast_tangling_gait_within_10_percent():
    """Sec. 2.5's purple diamond (v = 900 mm/s, alpha = 250/s, lambda = 20/s, D_R = 7/s),
    filmed at 1000 frames/s with 0.01 mm jitter and filtered at 3 ms: the same estimator, a
    gait 30 times faster. (gamma and R are ratios of the estimates, so their errors add.)"""
    alpha, lam, speed, dt, duration = 250.0, 20.0, 900.0, 0.001, 60.0
    h = simulate_heads(chirality_number(alpha, lam), speed / alpha, noise=7.0 / alpha,
                       t=alpha * duration, dt=alpha * dt, seed=7)
    xy = h.position[0] + 0.01 * np.random.default_rng(3).standard_normal(h.position[0].shape)
    e = estimate_gait(xy, dt, cutoff=0.003, spacing=3.3)
    assert e.alpha == pytest.approx(alpha, rel=0.10)
    assert e.flip_rate == pytest.approx(lam, rel=0.10)
    assert e.speed == pytest.approx(speed, rel=0.10)
    assert e.gamma == pytest.approx(chirality_number(alpha, lam), rel=0.15)
    assert e.loop_number == pytest.approx(speed / (alpha * 3.3), rel=0.15)


def test_estimates_depend_weakly_on_the_cutoff(long_track):
    """Fig. S8: gamma and R barely move over a range of filter cutoffs."""
    _, xy, _ = long_track
    noisy = xy + 0.1 * np.random.default_rng(1).standard_normal(xy.shape)
    fits = [estimate_gait(noisy, DT, cutoff=c, spacing=5.0) for c in (0.07, 0.1, 0.15)]
    for name in ("gamma", "loop_number"):
        values = [getattr(f, name) for f in fits]
        assert max(values) / min(values) < 1.10, (name, values)


HEADER4 = [
    ["LABEL", "ID", "TRACK_ID", "QUALITY", "POSITION_X", "POSITION_Y", "POSITION_Z",
     "POSITION_T", "FRAME", "RADIUS", "VISIBILITY"],
    ["Label", "Spot ID", "Track ID", "Quality", "X", "Y", "Z", "T", "Frame", "Radius",
     "Visibility"],
    ["Label", "Spot ID", "Track ID", "Quality", "X", "Y", "Z", "T", "Frame", "R", "Visibility"],
    ["", "", "", "(quality)", "(mm)", "(mm)", "(mm)", "(sec)", "", "(mm)", ""],
]


def write_trackmate(path, tracks, dt, *, four_rows=True, drop=()):
    """A TrackMate spot-table CSV (TrackMate 7 layout) with rows in shuffled order and one spot
    outside any track; ``drop`` removes (track, frame) spots (missing detections)."""
    rows, spot = [], 0
    for track_id, xy in tracks.items():
        for frame, (x, y) in enumerate(xy):
            if (track_id, frame) in drop:
                continue
            rows.append([f"ID{spot}", spot, track_id, 1.0, repr(float(x)), repr(float(y)), 0.0,
                         repr(frame * dt), frame, 0.5, 1])
            spot += 1
    rows.append([f"ID{spot}", spot, "", 1.0, 3.0, 4.0, 0.0, 0.0, 0, 0.5, 1])
    order = np.random.default_rng(5).permutation(len(rows))
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerows(HEADER4 if four_rows else HEADER4[:1])
        w.writerows(rows[k] for k in order)


@pytest.fixture(scope="module")
def two_tracks():
    a = simulated_track(60.0, seed=3)[1]
    b = simulated_track(60.0, seed=4)[1] + 50.0
    return {0: a, 7: b}


def test_trackmate_round_trip(tmp_path, two_tracks):
    path = tmp_path / "spots.csv"
    write_trackmate(path, two_tracks, DT)
    tracks = read_tracks(path)
    assert sorted(tracks) == [0, 7]
    for k, xy in two_tracks.items():
        np.testing.assert_array_equal(tracks[k].xy, xy)
        np.testing.assert_allclose(tracks[k].t, DT * np.arange(len(xy)), rtol=0, atol=1e-12)
        direct = estimate_gait(xy, DT, 0.1)
        via_file = estimate_track_gait(tracks[k], 0.1)
        assert via_file.alpha == pytest.approx(direct.alpha, rel=1e-9)
        assert via_file.flip_rate == pytest.approx(direct.flip_rate, rel=1e-9)
        assert via_file.speed == pytest.approx(direct.speed, rel=1e-9)


def test_uncalibrated_trackmate_times_with_dt(tmp_path, two_tracks):
    """POSITION_T in frames (no calibration): --dt turns frame numbers into seconds."""
    path = tmp_path / "frames.csv"
    write_trackmate(path, two_tracks, 1.0)
    track = read_trackmate_csv(path)[7]
    e = estimate_track_gait(track, 0.1, dt=DT)
    assert e.alpha == pytest.approx(estimate_gait(two_tracks[7], DT, 0.1).alpha, rel=1e-9)


def test_trackmate_one_header_row_and_missing_frames(tmp_path, two_tracks):
    path = tmp_path / "old.csv"
    write_trackmate(path, two_tracks, DT, four_rows=False, drop={(0, 100), (0, 101), (7, 5)})
    tracks = read_trackmate_csv(path)
    xy, step = tracks[0].uniform()
    assert step == pytest.approx(DT) and xy.shape == two_tracks[0].shape
    np.testing.assert_allclose(xy[100], (two_tracks[0][99] * 2 + two_tracks[0][102]) / 3)
    e = estimate_track_gait(tracks[0], 0.1)
    assert e.alpha == pytest.approx(estimate_gait(two_tracks[0], DT, 0.1).alpha, rel=0.01)


def test_plain_txy_csv_and_cli(tmp_path, two_tracks, capsys):
    xy = two_tracks[0]
    path = tmp_path / "head.csv"
    np.savetxt(path, np.c_[DT * np.arange(len(xy)), xy], delimiter=",", header="t,x,y",
               comments="")
    (track,) = read_xy_csv(path).values()
    np.testing.assert_allclose(track.xy, xy, rtol=1e-15)
    assert wormenv_main(["fit-gait", str(path), "--cutoff", "0.1", "--spacing", "5"]) == 0
    out = capsys.readouterr().out
    e = estimate_gait(xy, DT, 0.1, 5.0)
    assert f"{e.alpha:10.4g}" in out and f"{e.loop_number:.3g}" in out


def _circle(n=2000, dt=DT):
    a = ALPHA * dt * np.arange(n)
    return np.c_[np.cos(a), np.sin(a)] * SPEED / ALPHA


@pytest.mark.parametrize("track,match", [
    (np.where(np.arange(400)[:, None] == 7, np.nan, _circle(400)), "NaN"),
    (_circle(20), "at least"),
    (_circle(30 + 10), "at least|short"),
    (np.c_[np.arange(2000.0), np.zeros(2000)], "no turning"),
    (_circle(2000), "switch"),
    (np.ones((2000, 2)), "does not move"),
])
def test_bad_tracks_raise_value_error(track, match):
    with pytest.raises(ValueError, match=match):
        estimate_gait(track, DT, 0.1)


def test_bad_arguments_raise_value_error(two_tracks):
    xy = two_tracks[0]
    with pytest.raises(ValueError, match="cutoff"):
        estimate_gait(xy, DT, 0.015)
    with pytest.raises(ValueError, match="dt"):
        estimate_gait(xy, 0.0, 0.1)
    with pytest.raises(ValueError, match="spacing"):
        estimate_gait(xy, DT, 0.1, spacing=-1.0)
    with pytest.raises(ValueError, match="uniform"):
        Track(t=np.array([0.0, 0.01, 0.025, 0.04]), xy=np.zeros((4, 2))).uniform()
    with pytest.raises(ValueError, match="does not exist"):
        read_tracks("/nonexistent/tracks.csv")


def test_cli_reports_bad_file(tmp_path, capsys):
    path = tmp_path / "bad.csv"
    path.write_text("t,x,y\n0,1,nan\n1,2,3\n")
    assert wormenv_main(["fit-gait", str(path)]) == 2
    assert "NaN" in capsys.readouterr().err


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2 ** 32 - 1), n=st.integers(10, 400),
       scale=st.floats(1e-6, 1e3), cutoff=st.floats(0.021, 2.0))
def test_random_tracks_give_finite_estimates_or_value_error(seed, n, scale, cutoff):
    """Never a NaN: random walks either fit (all numbers finite and positive) or raise."""
    xy = scale * np.cumsum(np.random.default_rng(seed).standard_normal((n, 2)), axis=0)
    try:
        e = estimate_gait(xy, DT, cutoff)
    except ValueError:
        return
    for v in (e.alpha, e.flip_rate, e.speed, e.gamma):
        assert math.isfinite(v) and v > 0
