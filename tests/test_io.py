"""wormenv.io reads the authors' files in mm and our .npz trajectories."""
import numpy as np
import pytest

from wormenv.io import read_centrelines


def test_reference_initial_condition_in_mm(reference_dir):
    c = read_centrelines(reference_dir / "initial_conditions" / "8_worms.mat")
    assert c.positions.shape == (1, 8, 42, 3)
    assert c.dish_radius == pytest.approx(35.0)              # diskR 21 sim units
    edges = np.linalg.norm(np.diff(c.positions[0], axis=1), axis=2)
    assert edges.mean() == pytest.approx(40 / 41, rel=0.01)  # 40 mm in 41 edges
    heads = c.positions[0, :, -1, 0]
    assert np.all(np.sign(heads[::2]) == -np.sign(heads[1::2]))   # heads alternate


def test_reference_run_frames(reference_dir):
    c = read_centrelines(reference_dir / "results" / "worm_sim_output.mat")
    assert c.positions.shape == (201, 8, 42, 3)
    assert np.all(np.isfinite(c.positions))


def test_npz_round_trip(tmp_path):
    pos = np.random.default_rng(0).normal(size=(5, 3, 10, 3))
    np.savez(tmp_path / "t.npz", positions=pos, times=np.arange(5.0), dish_radius=12.0)
    c = read_centrelines(tmp_path / "t.npz")
    np.testing.assert_array_equal(c.positions, pos)
    assert c.dish_radius == 12.0 and c.times.shape == (5,)
    np.savez(tmp_path / "f.npz", positions=pos[0])
    assert read_centrelines(tmp_path / "f.npz").positions.shape == (1, 3, 10, 3)


@pytest.mark.parametrize("name, content", [("a.txt", "x"), ("missing.npz", None)])
def test_bad_paths(tmp_path, name, content):
    if content is not None:
        (tmp_path / name).write_text(content)
    with pytest.raises(ValueError, match="path"):
        read_centrelines(tmp_path / name)


def test_npz_without_positions(tmp_path):
    np.savez(tmp_path / "x.npz", other=np.zeros(3))
    with pytest.raises(ValueError, match="positions"):
        read_centrelines(tmp_path / "x.npz")
