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


def test_play_worm_env_gives_gamma_to_every_worm(capsys, monkeypatch):
    import gymnasium as gym

    made = []
    real_make = gym.make

    def recording_make(env_id, **kwargs):
        env = real_make(env_id, **kwargs)
        made.append(env.unwrapped)
        return env

    monkeypatch.setattr(gym, "make", recording_make)
    assert main(["play", "--env", "WormTangle-v0", "--gamma", "0.1", "--episodes", "1",
                 "--set", "n_worms=3", "--set", "duration=0.01"]) == 0
    assert made[-1].world.params.drive.gamma == 0.1      # the scripted worms too
    assert "gait gamma = 0.1" in capsys.readouterr().out
    assert main(["play", "--env", "WormTangle-v0", "--episodes", "1", "--set", "n_worms=3",
                 "--set", "duration=0.01", "--set", "gamma=0.5"]) == 0
    assert made[-1].world.params.drive.gamma == 0.5
    assert "gait gamma = 0.5" in capsys.readouterr().out  # the agent follows the env's gamma
