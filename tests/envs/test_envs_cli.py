"""``wormenv play``: gaits in the envs from the command line."""
from __future__ import annotations

from wormenv.cli import main


def test_play_meanfield_with_gif(tmp_path, capsys):
    gif = tmp_path / "mf.gif"
    assert main(["play", "--env", "MeanFieldTangle-v0", "--episodes", "2", "--gif", str(gif),
                 "--every", "10", "--set", "width=48", "--set", "height=48"]) == 0
    out = capsys.readouterr().out
    assert out.count("return") == 3 and "mean return" in out
    assert gif.stat().st_size > 0


def test_play_rejects_bad_arguments(capsys):
    assert main(["play", "--env", "MeanFieldTangle-v0", "--set", "loop_number=-1"]) == 2
    assert "loop_number" in capsys.readouterr().err
    assert main(["play", "--env", "CartPole-v1"]) == 2
