"""``wormenv tangle`` and ``wormenv tangle-radius`` on .npz files made here and the authors'
.mat files.

Most tests drive the subcommands through a parser of their own built by ``register`` (what
``wormenv.cli`` does), so that they do not import every other subpackage's commands; the
error-path test goes through ``wormenv.cli.main``, which turns ValueErrors into messages.
"""
from __future__ import annotations

import argparse
import re

import numpy as np
import pytest

from wormenv.io import read_centrelines
from wormenv.params import WormParams
from wormenv.topology import tangle_stats
from wormenv.topology.cli import contact_link_against_radius, register


def main(argv):
    parser = argparse.ArgumentParser(prog="wormenv")
    register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    return args.func(args)


def hopf_worms():
    t = np.linspace(0.0, 2.0 * np.pi, 25)
    a = np.stack([np.cos(t), np.sin(t), 0 * t], axis=1)
    b = np.stack([1.0 + np.cos(t), 0 * t, np.sin(t)], axis=1)
    c = np.stack([np.linspace(10, 20, 25), np.zeros(25), np.zeros(25)], axis=1)
    return np.stack([a, b, c])


def test_tangle_prints_the_stats_of_a_frame(tmp_path, capsys):
    path = tmp_path / "frame.npz"
    np.savez(path, positions=hopf_worms())
    assert main(["tangle", str(path), "--radius", "0.5"]) == 0
    out = capsys.readouterr().out
    expected = tangle_stats(hopf_worms(), 0.5).total_contact_link
    assert f"total_contact_link         {expected:.6g}" in out
    assert "tangle_spacing_l0" in out and "absolute_writhe_per_worm" in out


def test_tangle_prints_a_table_over_frames(tmp_path, capsys):
    frames = np.stack([hopf_worms(), hopf_worms() + np.array([0.0, 0.0, 0.0])])
    frames[0, 1] += np.array([0.0, 50.0, 0.0])    # frame 0: the rings are apart
    path = tmp_path / "traj.npz"
    np.savez(path, positions=frames, times=np.array([0.0, 0.5]))
    assert main(["tangle", str(path), "--radius", "0.5"]) == 0
    lines = capsys.readouterr().out.splitlines()
    rows = [line.split() for line in lines[2:]]
    assert [r[0] for r in rows] == ["0", "1"]
    assert float(rows[0][2]) == 0.0 and float(rows[1][2]) == pytest.approx(2 / 3, abs=1e-4)
    assert main(["tangle", str(path), "--frame", "-1"]) == 0
    assert "frame 1 of 2" in capsys.readouterr().out


def test_tangle_reports_bad_input_cleanly(tmp_path, capsys):
    from wormenv.cli import main

    assert main(["tangle", str(tmp_path / "missing.npz")]) == 2
    assert "does not exist" in capsys.readouterr().err
    path = tmp_path / "frame.npz"
    np.savez(path, positions=hopf_worms())
    assert main(["tangle", str(path), "--radius", "-1"]) == 2
    assert "radius must be > 0" in capsys.readouterr().err
    assert main(["tangle", str(path), "--frame", "3"]) == 2
    assert "frame must be an integer in [-1, 0]" in capsys.readouterr().err


def test_contact_link_against_radius_is_the_staircase_of_tangle_stats():
    rng = np.random.default_rng(30)
    worms = np.cumsum(rng.normal(size=(10, 30, 3)), axis=1) * 0.7
    radii, t_c = contact_link_against_radius(worms, 2.0)
    assert radii[0] == 0.0 and radii[-1] == 2.0 and np.all(np.diff(radii) >= 0)
    assert np.all(np.diff(t_c) >= 0)
    for r in (0.1, 0.4, 0.9, 1.7):
        k = np.searchsorted(radii, r, side="left") - 1
        assert t_c[k] == pytest.approx(tangle_stats(worms, r).total_contact_link, abs=1e-12)


def test_tangle_radius_writes_a_figure(reference_dir, tmp_path, capsys):
    out = tmp_path / "tc_r.png"
    path = reference_dir / "initial_conditions" / "21_worms_tangled_IC.mat"
    assert main(["tangle-radius", str(path), "--out", str(out)]) == 0
    assert out.stat().st_size > 10_000
    text = capsys.readouterr().out
    # the printed staircase values are tangle_stats at those radii, and jump between h and 1.25 h
    frame = read_centrelines(path).positions[-1]
    printed = {float(f): float(v) for f, v in
               re.findall(r"T_c\(r = ([0-9.]+) h = [0-9.]+ mm\) = ([0-9.]+)", text)}
    for factor in (1.0, 1.25):
        assert printed[factor] == pytest.approx(
            tangle_stats(frame, factor * WormParams().radius).total_contact_link, abs=5e-5)
    assert printed[1.0] < 1.0 < 4.0 < printed[1.25]


def test_tangle_table_on_the_stored_run(reference_dir, capsys):
    path = reference_dir / "results" / "worm_sim_output.mat"
    assert main(["tangle", str(path), "--every", "50"]) == 0
    rows = [line.split() for line in capsys.readouterr().out.splitlines()[2:]]
    assert [int(r[0]) for r in rows] == [0, 50, 100, 150, 200]
    assert float(rows[0][2]) == 0.0 and float(rows[-1][2]) > 2.0
