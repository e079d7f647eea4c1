"""The phase-diagram command and figure."""
from __future__ import annotations

import argparse

import numpy as np
import pytest

from wormenv.cli import build_parser, main
from wormenv.meanfield.cli import _floats
from wormenv.meanfield.plot import plot_phase_diagram
from wormenv.meanfield.tangling import GAIT_POINTS, phase_diagram


def test_subcommands_are_registered_with_func():
    parser = build_parser()
    for argv in (["phase-diagram", "--out", "x.png"], ["fit-gait", "tracks.csv"]):
        assert callable(parser.parse_args(argv).func)


def test_phase_diagram_command_writes_figure_and_grid(tmp_path, capsys):
    out, grid = tmp_path / "pd.png", tmp_path / "pd.npz"
    rc = main(["phase-diagram", "--out", str(out), "--gammas", "0.1,0.5", "2",
               "--loop-numbers", "lin:1:3:3", "--n-traj", "40", "--jobs", "2", "--quiet",
               "--save", str(grid), "--lattice", "triangular"])
    assert rc == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    data = np.load(grid)
    assert data["mean"].shape == (3, 3) and np.all(np.isfinite(data["mean"]))
    assert "T crosses 2" in capsys.readouterr().out


def test_phase_diagram_command_rejects_bad_values(tmp_path, capsys):
    assert main(["phase-diagram", "--out", str(tmp_path / "x.png"), "--gammas", "0,1",
                 "--n-traj", "10", "--quiet"]) == 2
    assert "gammas" in capsys.readouterr().err
    with pytest.raises(argparse.ArgumentTypeError):
        _floats("geom:1:2")


def test_phase_diagram_command_says_where_the_line_is_off_the_grid(tmp_path, capsys):
    """Rows that never cross T = 2 are reported in words, not as gamma = inf; the axes may be
    given in any order."""
    out = tmp_path / "pd.png"
    assert main(["phase-diagram", "--out", str(out), "--gammas", "0.1", "0.05",
                 "--loop-numbers", "3,2", "--n-traj", "40", "--jobs", "1", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "inf" not in text
    assert text.count("T stays below 2 up to gamma = 0.1") == 2
    assert main(["phase-diagram", "--out", str(out), "--gammas", "3,5", "--loop-numbers",
                 "1.1", "--n-traj", "150", "--jobs", "1", "--quiet"]) == 0
    assert "T > 2 already at gamma = 3" in capsys.readouterr().out


def test_plot_has_contour_and_gait_points(tmp_path):
    d = phase_diagram([0.05, 0.3, 2.0, 6.0], [1.0, 2.0, 3.0], n_traj=100, seed=0, jobs=1)
    fig = plot_phase_diagram(d, tmp_path / "f.svg")
    ax = fig.axes[0]
    assert ax.get_xscale() == "log"
    assert len(ax.collections) >= 2              # the colour mesh and the T = 2 contour
    points = {line.get_marker(): np.c_[line.get_xdata(), line.get_ydata()]
              for line in ax.lines}
    # the four tangling gaits as circles, the four untangling ones as squares (sec. 2.5)
    assert sorted(map(tuple, points["o"])) == sorted((g, r) for g, r, t in GAIT_POINTS if t)
    assert sorted(map(tuple, points["s"])) == sorted((g, r) for g, r, t in GAIT_POINTS if not t)
    (legend,) = fig.legends                      # below the axes, hiding no cell
    assert [t.get_text() for t in legend.get_texts()] == ["tangling gait (sec. 2.5)",
                                                          "untangling gait"]
    assert (tmp_path / "f.svg").stat().st_size > 0
