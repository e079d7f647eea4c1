"""Every public entry point against the inputs a demanding user tries (issue 9).

One table, one row per (entry point, argument): ``call`` takes the value to put in that
argument; ``good`` is a valid value. Each row is run against the bad inputs of its kind:

- arrays: NaN, inf, a wrong shape, a wrong dtype (strings, objects), complex values, None and
  a ragged list must raise a ValueError that names the argument; Fortran-ordered,
  non-contiguous, float32 and integer copies of ``good`` must give the same result as ``good``
  (they are converted to C-contiguous float64 at the boundary, so the kernels compile once);
- scalars: NaN, inf, None, complex and a string must raise a ValueError naming the argument;
- ``kwargs`` rows: an unknown keyword must raise a ValueError that is also a TypeError with
  Python's "unexpected keyword argument" wording (wormenv._validate.UnknownArgumentError).

To cover a new entry point, add a row.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
import pytest

import wormenv  # noqa: F401  (registers the env ids)
from wormenv import io, meanfield, params, render, topology
from wormenv._validate import UnknownArgumentError


# --- valid inputs ------------------------------------------------------------------------------
def _walk(n, seed, dim=3, step=1.0):
    rng = np.random.default_rng(seed)
    return np.cumsum(rng.normal(scale=step, size=(n, dim)), axis=0)


CURVE_A = _walk(12, 0)
CURVE_B = _walk(10, 1) + 0.5
SCENE = np.stack([_walk(8, s) * 0.5 + [3.0 * s, 0, 0] for s in range(3)])   # (3, 8, 3)
CIRCLE = np.c_[0.2 + 0.3 * np.cos(np.linspace(0, 2 * np.pi, 41)),
               0.3 * np.sin(np.linspace(0, 2 * np.pi, 41))]                # wound once
TRACK = np.c_[np.cumsum(np.cos(np.linspace(0, 30, 400))) * 0.1,
              np.cumsum(np.sin(np.linspace(0, 30, 400) ** 1.2)) * 0.1]


_T = np.linspace(0.0, 2.0 * np.pi, 41)
TREFOIL = np.c_[np.sin(_T) + 2 * np.sin(2 * _T), np.cos(_T) - 2 * np.cos(2 * _T), -np.sin(3 * _T)]


def _arc(arc):
    return None if arc is None else (arc.start, arc.stop, arc.probability)


# three straight worms of the default 41 edges, 4.17 mm apart, heads alternating
STRAIGHT_WORMS = np.stack([np.c_[np.linspace(-20, 20, 42)[::(-1) ** k], np.full(42, 4.17 * k),
                                 np.full(42, 0.6)] for k in range(3)])


def _sim_after(x, steps=3, **kwargs):
    """The free-space simulator from positions ``x``, after a few steps: its positions."""
    from wormenv.sim import Simulator

    sim = Simulator(params.preset("paper-slow"), x, scene="free", seed=0, **kwargs)
    sim.step(steps)
    return sim.positions


def _commanded(turn=1.0, force=10.0, vertical=0.0):
    from wormenv.sim import Simulator

    sim = Simulator(params.preset("paper-slow"), STRAIGHT_WORMS, scene="free", seed=0)
    sim.set_head_command(1, turn, force, vertical)
    sim.step(2)
    return sim.positions


def _worm_env_obs(**kwargs):
    from wormenv.envs.worm_tangle import WormTangleEnv

    env = WormTangleEnv(**{"n_worms": None, "duration": 0.01, "ic": STRAIGHT_WORMS,
                           "scene": "free", **kwargs})
    return env.reset(seed=0)[0]


@dataclass
class Row:
    """An entry point and one of its arguments."""

    name: str                           # shown in the test id
    call: Callable[[Any], Any]          # the entry point with that argument set to the value
    good: Any                           # a valid value (None: the row only checks kwargs)
    arg: str                            # what the error message must name
    kind: str = "array"                 # "array", "scalar" or "kwargs"
    skip: tuple = field(default=())     # bad-input cases that do not apply to this row


ROWS = [
    # topology
    Row("linking_number a", lambda v: topology.linking_number(v, CURVE_B), CURVE_A, "a"),
    Row("linking_number b", lambda v: topology.linking_number(CURVE_A, v), CURVE_B, "b"),
    Row("writhe", topology.writhe, CURVE_A, "a"),
    Row("linking_matrix", topology.linking_matrix, SCENE, "curves"),
    Row("contact_link_matrix curves", lambda v: topology.contact_link_matrix(v, 1.0), SCENE,
        "curves"),
    Row("contact_link_matrix r", lambda v: topology.contact_link_matrix(SCENE, v), 1.0, "r",
        "scalar"),
    Row("minimum_distance", lambda v: topology.minimum_distance(v, CURVE_B), CURVE_A, "a"),
    Row("pair_distances", lambda v: topology.pair_distances(v, 5.0), SCENE, "curves"),
    Row("pair_distances cutoff", lambda v: topology.pair_distances(SCENE, v), 5.0, "cutoff",
        "scalar"),
    Row("segment_distance_sq", lambda v: topology.segment_distance_sq(v, [1, 0, 0], [0, 1, 0],
                                                                      [1, 1, 1]),
        np.array([0.0, 0.0, 0.5]), "p0"),
    Row("tangle_stats curves", lambda v: topology.tangle_stats(v, 1.0).total_contact_link,
        SCENE, "curves"),
    Row("tangle_stats r", lambda v: topology.tangle_stats(SCENE, v).total_contact_link, 1.0,
        "r", "scalar", skip=("None",)),                     # None: the default radius
    Row("tangle_spacing", topology.tangle_spacing, SCENE, "curves"),
    Row("primitive_paths", lambda v: topology.primitive_paths(v, 0.5, max_iter=20,
                                                              check_every=10).contour_lengths,
        SCENE, "curves"),
    Row("batch_tangle_stats", lambda v: topology.batch_tangle_stats(v, 1.0).total_contact_link,
        np.stack([SCENE, SCENE + 0.25]), "curves"),
    Row("head_distances", topology.head_distances, SCENE, "curves"),
    Row("knot_type", lambda v: topology.knot_type(v, closures=3, seed=0).probability, TREFOIL,
        "curve"),
    Row("knotted_arc", lambda v: _arc(topology.knotted_arc(v, closures=3, seed=0)), TREFOIL,
        "curve"),
    Row("knot_kymograph", lambda v: topology.knot_kymograph(v, 0, closures=2, seed=0,
                                                            progress=False).arcs,
        np.stack([TREFOIL[None], TREFOIL[None] + 0.5]), "trajectory",
        skip=("wrong shape",)),              # (frames, n, 3) is one worm's trajectory
    Row("pass_through_events", topology.pass_through_events,
        np.stack([SCENE, SCENE + 0.25]), "frames"),
    # mean field
    Row("contact_winding path", lambda v: meanfield.contact_winding(v), CIRCLE, "path"),
    Row("contact_winding contact", lambda v: meanfield.contact_winding(CIRCLE, contact=v),
        1 / 3, "contact", "scalar"),
    Row("tangled_count", lambda v: meanfield.tangled_count(v), CIRCLE, "path"),
    Row("winding_numbers path", lambda v: meanfield.winding_numbers(v, [[0.0, 0.0]]), CIRCLE,
        "path"),
    Row("winding_numbers points", lambda v: meanfield.winding_numbers(CIRCLE, v),
        np.array([[0.0, 0.0], [1.0, 0.0]]), "points"),
    Row("WindingAccumulator start", lambda v: len(meanfield.WindingAccumulator(v)),
        np.array([0.3, 0.0]), "start"),
    Row("WindingAccumulator.append", lambda v: meanfield.WindingAccumulator((0, 0)).append(v),
        np.array([0.3, 0.1]), "point"),
    Row("lattice_points_near center", lambda v: meanfield.lattice_points_near(v, 1.5),
        np.array([0.2, 0.1]), "center"),
    Row("lattice_points_near radius", lambda v: meanfield.lattice_points_near((0, 0), v), 1.5,
        "radius", "scalar"),
    Row("rotation_index_moment t", lambda v: meanfield.rotation_index_moment(1.0, v),
        np.array([0.0, 1.0, 5.0]), "t", skip=("wrong shape",)),
    Row("rotation_index_moment gamma", lambda v: meanfield.rotation_index_moment(v, 1.0), 1.0,
        "gamma", "scalar"),
    Row("simulate_heads gamma", lambda v: meanfield.simulate_heads(v, 1.0, t=1.0).theta[0, -1],
        2.0, "gamma", "scalar"),
    Row("simulate_heads loop_number",
        lambda v: meanfield.simulate_heads(2.0, v, t=1.0).theta[0, -1], 1.0, "loop_number",
        "scalar"),
    Row("tangling_index gamma", lambda v: meanfield.tangling_index(v, 1.0, n_traj=4, seed=0),
        2.0, "gamma", "scalar"),
    Row("phase_diagram gammas",
        lambda v: meanfield.phase_diagram(v, [1.0], n_traj=2, seed=0, length=2.0).mean,
        np.array([0.5, 2.0]), "gammas", skip=("wrong shape", "None")),   # None: the default
    Row("estimate_gait track", lambda v: meanfield.estimate_gait(v, 0.01, 0.05).alpha, TRACK,
        "track"),
    Row("estimate_gait dt", lambda v: meanfield.estimate_gait(TRACK, v, 0.05).alpha, 0.01, "dt",
        "scalar"),
    # exports (wormenv.export)
    Row("contact_degree positions", lambda v: __import__("wormenv.export", fromlist=["x"])
        .contact_degree(v, 1.0), SCENE, "positions"),
    Row("contact_degree r", lambda v: __import__("wormenv.export", fromlist=["x"])
        .contact_degree(SCENE, v), 1.0, "r", "scalar"),
    # params
    Row("preset", lambda **kw: params.preset("paper-slow", **kw), None, "bogus", "kwargs"),
    # simulator (wormenv.sim)
    Row("Simulator ic", _sim_after, STRAIGHT_WORMS, "ic"),
    Row("set_head_command turn_rate", lambda v: _commanded(turn=v), 1.0, "turn_rate", "scalar"),
    Row("set_head_command force", lambda v: _commanded(force=v), 10.0, "force", "scalar"),
    Row("set_head_command vertical", lambda v: _commanded(vertical=v), 0.0, "vertical",
        "scalar"),
    Row("Simulator.from_preset", lambda **kw: __import__("wormenv.sim", fromlist=["x"])
        .Simulator.from_preset("paper-slow", **kw), None, "bogus", "kwargs"),
    Row("Batch.from_preset", lambda **kw: __import__("wormenv.sim", fromlist=["x"])
        .Batch.from_preset("paper-slow", **kw), None, "bogus", "kwargs"),
    Row("Params.replace", lambda **kw: params.Params().replace(**kw), None, "bogus", "kwargs"),
    Row("WormParams radius", lambda v: params.WormParams(radius=v), 0.5, "radius", "scalar"),
    Row("HeadDriveParams gamma", lambda v: params.HeadDriveParams(gamma=v), 2.0, "gamma",
        "scalar"),
    Row("preset dt", lambda v: params.preset("paper-slow", dt=v), 1e-4, "dt", "scalar"),
    # render
    Row("render_frame positions", lambda v: render.render_frame(v, width=32, height=32).sum(),
        SCENE, "positions"),
    Row("render_frame dish_radius",
        lambda v: render.render_frame(SCENE, v, width=32, height=32).sum(), 30.0,
        "dish_radius", "scalar", skip=("None",)),           # None: no dish
    Row("view_extent", lambda v: render.view_extent(v), SCENE, "positions"),
    Row("render_frame background",
        lambda v: render.render_frame(SCENE, width=32, height=24, background=v).sum(),
        np.full((24, 32, 3), 0.5), "background", skip=("None",)),   # None: the default
    # io
    Row("read_centrelines", io.read_centrelines, None, "path", "path"),
    Row("read_npz", io.read_npz, None, "path", "path"),
    Row("read_mat", io.read_mat, None, "path", "path"),
    # envs: the constructors (actions are in tests/envs/test_envs_input.py, also a table)
    Row("MeanFieldTangle-v0", lambda **kw: __import__("gymnasium").make(
        "MeanFieldTangle-v0", **kw), None, "bogus", "kwargs"),
    Row("MeanFieldTangle-v0 control_dt", lambda v: __import__("gymnasium").make(
        "MeanFieldTangle-v0", control_dt=v), 0.25, "control_dt", "scalar"),
    Row("MeanFieldTangle-v0 loop_number", lambda v: __import__("gymnasium").make(
        "MeanFieldTangle-v0", loop_number=v), 1.0, "loop_number", "scalar"),
    Row("WormTangle-v0", lambda **kw: __import__("gymnasium").make(
        "WormTangle-v0", **kw), None, "bogus", "kwargs"),
    Row("WormTangle-v0 ic", lambda v: _worm_env_obs(ic=v), STRAIGHT_WORMS, "ic",
        skip=("None", "ragged")),             # None: the default layout; ragged: not (N, n, 3)
    Row("WormTangle-v0 control_dt", lambda v: _worm_env_obs(control_dt=v), 0.006,
        "control_dt", "scalar", skip=("None",)),   # None: the default 16 dt
    Row("worm_tangle_v0", lambda **kw: __import__(
        "wormenv.envs.worm_tangle_v0", fromlist=["x"]).parallel_env(**kw), None, "bogus",
        "kwargs"),
]


# --- the bad inputs ----------------------------------------------------------------------------
def _with(good, value):
    bad = np.array(good, dtype=np.float64, copy=True)
    bad.flat[bad.size // 2] = value
    return bad


def _wrong_shape(good):
    good = np.asarray(good, dtype=np.float64)
    return good[..., :1] if good.shape[-1] > 1 else np.concatenate([good, good], axis=-1)


BAD_ARRAYS = {
    "NaN": lambda g: _with(g, np.nan),
    "inf": lambda g: _with(g, np.inf),
    "wrong shape": _wrong_shape,
    "strings": lambda g: np.asarray(g).astype(str),
    "objects": lambda g: np.asarray(g, dtype=object),
    "complex": lambda g: np.asarray(g) + 1e-3j,
    "None": lambda g: None,
    "ragged": lambda g: [[0.0, 1.0, 2.0], [1.0]],
}

SAME_ARRAYS = {
    "Fortran order": lambda g: np.asfortranarray(g),
    "non-contiguous": lambda g: np.repeat(np.asarray(g, dtype=np.float64), 2, axis=0)[::2]
    if np.ndim(g) > 1 else np.repeat(np.asarray(g, dtype=np.float64), 2)[::2],
    "float32 of a float32-exact copy": lambda g: np.asarray(g, dtype=np.float32),
    "a list": lambda g: np.asarray(g).tolist(),
}

BAD_SCALARS = {"NaN": np.nan, "inf": np.inf, "None": None, "complex": 1.0 + 1.0j,
               "string": "1.0"}

BAD_PATHS = {"None": None, "a number": 3.5, "missing file": "no/such/file.npz",
             "a directory": ".", "junk .npz": "junk.npz", "junk .mat": "junk.mat"}


def _cases(kind):
    return {"array": list(BAD_ARRAYS), "scalar": list(BAD_SCALARS),
            "kwargs": ["unknown keyword"], "path": list(BAD_PATHS)}[kind]


BAD_CASES = [pytest.param(row, case, id=f"{row.name}-{case}")
             for row in ROWS for case in _cases(row.kind) if case not in row.skip]
SAME_CASES = [pytest.param(row, case, id=f"{row.name}-{case}")
              for row in ROWS if row.kind == "array" for case in SAME_ARRAYS]


def _results(value) -> list:
    """The arrays in whatever an entry point returns, flattened into a list."""
    if isinstance(value, tuple):
        return [a for v in value for a in _results(v)]
    return [np.asarray(value, dtype=float)] if value is not None else []


@pytest.mark.parametrize("row, case", BAD_CASES)
def test_bad_input_raises_a_value_error_naming_the_argument(row, case, tmp_path):
    if row.kind == "kwargs":
        with pytest.raises(UnknownArgumentError) as err:
            row.call(bogus=1)
        assert isinstance(err.value, ValueError) and isinstance(err.value, TypeError)
        assert "unexpected keyword argument 'bogus'" in str(err.value)
        return
    if case.startswith("junk"):
        junk = tmp_path / BAD_PATHS[case]
        junk.write_bytes(b"PK\x03\x04 not really an archive, nor a MATLAB file")
        value = junk
    else:
        value = {"array": lambda: BAD_ARRAYS[case](row.good),
                 "scalar": lambda: BAD_SCALARS[case], "path": lambda: BAD_PATHS[case]}[row.kind]()
    with pytest.raises(ValueError) as err:
        row.call(value)
    assert row.arg in str(err.value), f"the message does not name {row.arg!r}: {err.value}"


@pytest.mark.parametrize("row, case", SAME_CASES)
def test_other_layouts_and_dtypes_give_the_same_result(row, case):
    good = np.asarray(row.good, dtype=np.float64)
    if case.startswith("float32"):
        good = good.astype(np.float32).astype(np.float64)     # exact in both types
    expected = _results(row.call(good))
    got = _results(row.call(SAME_ARRAYS[case](good)))
    assert len(got) == len(expected)
    for g, e in zip(got, expected):
        np.testing.assert_array_equal(g, e)


def test_every_public_topology_and_meanfield_function_has_a_row():
    """A new public function without a row fails here (kernels and classes excepted)."""
    import inspect

    covered = " ".join(row.name for row in ROWS)
    exempt = {  # numba kernels documented as such, pure constructors, file readers of tracks
        "head_step", "turning_integral", "HeadTrajectories", "TanglingIndex", "PhaseDiagram",
        "GaitEstimate", "Track", "TangleStats", "default_radius", "default_time_step",
        "read_trackmate_csv", "read_xy_csv", "read_tracks", "estimate_track_gait",
        "rotation_index_moment_simulated", "tangled_counts", "CRITICAL_TANGLING_INDEX",
        "GAIT_POINTS",
        "equilibrium_contact_link",   # new in stats.py (distance= work): its owner adds a row
        "KnotType", "KnottedArc", "KnotKymograph", "BatchTangleStats",  # result records
        "PrimitivePaths",
    }
    missing = [name for module in (topology, meanfield) for name in module.__all__
               if name not in exempt and name not in covered
               and callable(getattr(module, name)) and not inspect.isclass(getattr(module, name))
               or (inspect.isclass(getattr(module, name)) and name not in exempt
                   and name not in covered)]
    assert not missing, f"add rows to tests/test_bad_input.py for {missing}"
