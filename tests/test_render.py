"""The top-view rasteriser and animation export."""
from __future__ import annotations

import imageio.v3 as iio
import numpy as np
import pytest

from wormenv.render import (BACKGROUND, HEAD_COLOUR, has_mp4_writer, render_frame, save_animation,
                            view_extent)
from wormenv.sim.trajectory import Trajectory

BG = np.round(np.asarray(BACKGROUND) * 255).astype(int)


def _pixel(x, y, extent, width, height):
    """Pixel (row, col) of the point (x, y) mm for a square extent and image."""
    x0, x1, y0, y1 = extent
    return int((y1 - y) / (y1 - y0) * height), int((x - x0) / (x1 - x0) * width)


def _worm(x0, x1, y, z, n=21):
    w = np.zeros((n, 3))
    w[:, 0] = np.linspace(x0, x1, n)
    w[:, 1] = y
    w[:, 2] = z
    return w


def test_worms_tails_heads_and_background():
    extent = (-10, 10, -10, 10)
    x = np.stack([_worm(-8, 8, 4, 1.0), _worm(8, -8, -4, 1.0)])
    img = render_frame(x, None, 200, 200, extent=extent, colours=np.array([[1, 0, 0], [0, 0, 1.0]]))
    assert img.shape == (200, 200, 3) and img.dtype == np.uint8
    assert np.array_equal(img[_pixel(0, 0, extent, 200, 200)], BG)    # between the worms
    r, g, b = img[_pixel(0, 4, extent, 200, 200)].astype(int)         # worm 0: red
    assert r > 150 and g < 90 and b < 90
    r, g, b = img[_pixel(0, -4, extent, 200, 200)].astype(int)        # worm 1: blue
    assert b > 150 and r < 90
    # head dots: dark, at the last vertex only
    head0 = img[_pixel(8, 4, extent, 200, 200)].astype(int)
    tail0 = img[_pixel(-8, 4, extent, 200, 200)].astype(int)
    assert head0.max() < 60 and tail0[0] > 150
    assert np.abs(img[_pixel(-8, -4, extent, 200, 200)].astype(int)
                  - np.round(np.asarray(HEAD_COLOUR) * 255)).max() < 40


def test_higher_worm_covers_lower_at_a_crossing():
    extent = (-10, 10, -10, 10)
    flat = _worm(-8, 8, 0, 1.0)
    upright = flat[:, [1, 0, 2]].copy()                                # along y, same height
    for z_low, z_high, top in ((1.0, 3.0, 1), (3.0, 1.0, 0)):
        x = np.stack([flat, upright])
        x[0, :, 2], x[1, :, 2] = z_low, z_high
        img = render_frame(x, None, 100, 100, extent=extent,
                           colours=np.array([[1, 0, 0], [0, 0, 1.0]]), heads=False)
        r, g, b = img[50, 50].astype(int)
        assert (b > r) == (top == 1)
        # the same with the worms listed the other way round
        img2 = render_frame(x[::-1], None, 100, 100, extent=extent,
                            colours=np.array([[0, 0, 1.0], [1, 0, 0]]), heads=False)
        assert np.array_equal(img2[50, 50], img[50, 50])


def test_joints_do_not_show():
    """Along a straight worm every row of the picture is constant: no beads at the vertices."""
    x = _worm(-9, 9, 0, 1.0, n=19)[None]
    img = render_frame(x, None, 160, 40, extent=(-10, 10, -2.5, 2.5), heads=False).astype(int)
    inner = img[:, 40:120]                      # well away from the round ends
    assert np.ptp(inner, axis=1).max() <= 1
    assert (inner != BG).any(axis=2).sum(axis=0).min() >= 6   # the tube is several pixels wide


def test_dish_ring_and_view():
    x = _worm(-5, 5, 0, 1.0)[None]
    img = render_frame(x, 20.0, 100, 100)
    extent = view_extent(x, 20.0)
    assert extent == pytest.approx((-20.8, 20.8, -20.8, 20.8))
    row, col = _pixel(0, 20.0, extent, 100, 100)
    ring = img[max(row - 1, 0):row + 2, col].astype(int)
    assert (np.abs(ring - BG).max(axis=1) > 40).any()
    # without a dish the view fits the worms
    lo_x, hi_x, lo_y, hi_y = view_extent(x)
    assert lo_x < -5 and hi_x > 5 and lo_y < 0 < hi_y


@pytest.mark.parametrize("kwargs, word", [
    (dict(positions=np.zeros((2, 5))), "positions"),
    (dict(positions=np.full((1, 3, 3), np.nan)), "NaN"),
    (dict(width=3), "width"),
    (dict(dish_radius=-1.0), "dish_radius"),
    (dict(colours=np.zeros((2, 3))), "colours"),
    (dict(z_range=(2.0, 1.0)), "z_range"),
    (dict(extent=(1, 0, 0, 1)), "extent"),
])
def test_bad_input(kwargs, word):
    args = dict(positions=_worm(-5, 5, 0, 1.0)[None])
    args.update(kwargs)
    with pytest.raises(ValueError, match=word):
        render_frame(**args)


def _orbiting(frames=12):
    t = np.linspace(0, 1, frames)
    base = np.stack([_worm(-5, 5, 0, 1.0, n=11), _worm(-5, 5, 3, 1.5, n=11)])
    pos = np.stack([base + np.array([8 * np.cos(6 * s), 8 * np.sin(6 * s), 0]) for s in t])
    return Trajectory(t, pos, {}, {"dish_radius": 20.0})


def test_save_animation_gif(tmp_path):
    traj = _orbiting()
    path = save_animation(traj, tmp_path / "a.gif", width=64, height=64, every=2)
    frames = iio.imread(path)
    assert frames.shape[0] == 6 and frames.shape[1:3] == (64, 64)
    assert not np.array_equal(frames[0], frames[-1])          # the worms moved
    with pytest.raises(ValueError, match="path"):
        save_animation(traj, tmp_path / "a.avi")


@pytest.mark.skipif(not has_mp4_writer(), reason="imageio-ffmpeg is not installed")
def test_save_animation_mp4(tmp_path):
    path = save_animation(_orbiting(), tmp_path / "a.mp4", width=64, height=64)
    assert path.stat().st_size > 1000
    assert iio.imread(path, index=0, plugin="FFMPEG").shape[:2] == (64, 64)
