"""``wormenv simulate``: a very short run end to end, and its input checks."""
from __future__ import annotations

import imageio.v3 as iio
import numpy as np
import pytest

from wormenv.cli import main
from wormenv.params import preset
from wormenv.sim.trajectory import Trajectory


def test_short_run_writes_trajectory_plot_and_video(tmp_path, capsys):
    out = tmp_path / "run.npz"
    code = main(["simulate", "--ic", "8_worms", "--gamma", "1.5", "--t-alpha", "0.6",
                 "--record-every", "0.01", "--seed", "3", "--out", str(out),
                 "--video", str(tmp_path / "run.gif"), "--quiet"])
    assert code == 0
    traj = Trajectory.load(out)
    params = preset("paper-slow")
    steps = round(0.6 / params.drive.alpha / params.dt)
    every = round(0.01 / params.dt)
    assert traj.times[-1] == pytest.approx(steps * params.dt)
    assert np.allclose(np.diff(traj.times)[:-1], every * params.dt)    # one frame per 27 steps
    assert len(traj) == -(-steps // every) + 1
    assert traj.n_worms == 8 and traj.dish_radius == pytest.approx(35.0)
    assert traj.meta["params"]["drive"]["gamma"] == 1.5 and traj.meta["seed"] == 3
    assert traj.meta["steps"] == steps and traj.meta["unstable"] is False
    assert set(traj.head_state) >= {"theta", "sign"}
    # the worms moved, the heads at least
    assert traj.mean_head_speed() > 1.0
    frames = iio.imread(tmp_path / "run.gif")
    assert frames.shape[0] == len(traj)
    text = capsys.readouterr().out
    assert "mean head speed" in text
    if "no T_c plot" not in text:
        assert (tmp_path / "run_tc.png").read_bytes()[:4] == b"\x89PNG"


def test_same_seed_same_file(tmp_path):
    runs = []
    for name in ("a.npz", "b.npz"):
        assert main(["simulate", "--ic", "random:3:30", "--time", "0.01", "--out",
                     str(tmp_path / name), "--no-video", "--no-plot", "--quiet"]) == 0
        runs.append(Trajectory.load(tmp_path / name))
    assert np.array_equal(runs[0].positions, runs[1].positions)
    assert runs[0].n_worms == 3 and runs[0].dish_radius == 30.0
    # a run continues from the last frame of a saved one
    assert main(["simulate", "--ic", str(tmp_path / "a.npz"), "--time", "0.005", "--out",
                 str(tmp_path / "c.npz"), "--no-video", "--no-plot", "--quiet"]) == 0
    cont = Trajectory.load(tmp_path / "c.npz")
    assert np.array_equal(cont.positions[0], runs[0].positions[-1])
    assert cont.dish_radius == 30.0


@pytest.mark.parametrize("extra, word", [
    (["--fidelity", "sloppy"], "fidelity"),
    (["--scene", "box"], "scene"),
    (["--out", "run.txt"], "out"),
    (["--ic", "7_worms"], "ic"),
    (["--ic", "random:x"], "ic"),
    (["--set", "worm__radius"], "--set"),
    (["--set", "worm__radius=-1"], "radius"),
    (["--gamma", "nan"], "gamma"),
    (["--t-alpha", "-3"], "t_alpha"),
    (["--video", "run.avi"], "video"),
])
def test_bad_input_exits_2_naming_the_option(tmp_path, capsys, extra, word):
    args = ["simulate", "--out", str(tmp_path / "x.npz"), "--quiet", "--t-alpha", "0.1"]
    code = main(args + extra)
    err = capsys.readouterr().err
    assert code == 2 and word in err
    assert not (tmp_path / "x.npz").exists()


def test_tangle_under_segment_contact_needs_and_gets_relaxing(tmp_path, capsys, reference_dir):
    args = ["simulate", "--ic", "21_worms_tangled_IC", "--fidelity", "accurate", "--scene",
            "free", "--time", "0.002", "--no-video", "--no-plot", "--quiet"]
    code = main(args + ["--out", str(tmp_path / "refused.npz")])
    assert code == 2 and "relax_overlaps" in capsys.readouterr().err
    out = tmp_path / "relaxed.npz"
    assert main(args + ["--out", str(out), "--relax-overlaps"]) == 0
    assert np.isfinite(Trajectory.load(out).positions).all()
