"""The `paper` fidelity against the authors' rules, each re-implemented here independently.

The authors' simulator (reference README) computes contact on one array that holds all worms
joined end to end. The functions below follow the rules as stated there and in sec. 2.2.1,
written with numpy over all pairs (fine for a handful of small worms), not from their code;
the production kernels are called through `wormenv.sim.forces` with the `Consts` a
`Fidelity` makes, as a step calls them.
"""
from __future__ import annotations

import numpy as np
import pytest

from wormenv.params import Params, WormParams
from wormenv.sim import forces as fc
from wormenv.sim import neighbours as nb
from wormenv.sim import state as st
from wormenv.sim.boundaries import Scene
from wormenv.sim.fidelity import FIDELITY_PRESETS, Fidelity

P = WormParams()
K, P0 = P.contact_stiffness, P.contact_stiffening


def consts_for(fidelity: Fidelity, x: np.ndarray, params: Params | None = None) -> st.Consts:
    params = Params() if params is None else params
    return st.make_consts(params, fidelity, Scene(kind="free"), x.shape[0], x.shape[1],
                          max_step_fraction=0.3, wall_stiffness_factor=2.0, skin_fraction=1.0)


def production_contact(fidelity: Fidelity, x: np.ndarray) -> np.ndarray:
    """Contact forces as a step computes them: the pair lists of `neighbours.rebuild`, then
    `forces.contact_forces` with the fidelity's constants."""
    C = consts_for(fidelity, x)
    link, vertex = nb.rebuild(x, C)
    forces = np.zeros_like(x)
    fc.contact_forces(x, forces, np.zeros(len(st.ENERGY_TERMS)), C, link, vertex)
    return forces


def joined_link_contact(x: np.ndarray, h_eff: float) -> np.ndarray:
    """Link-link contact assembled on all worms joined end to end (the authors' scheme).

    One array of N n vertices; its N n - 1 links include the N - 1 that join worm w's head to
    worm w + 1's tail, which are never in contact. Links next to each other along the array are
    skipped. A contacting pair pushes each link with K (p + p0 (p^3 + p^5 + p^7)) |e_a . e_b|
    along the line between the midpoints (p from the midpoint distance), and a vertex gets the
    mean of the forces of the links it belongs to: half of each, the whole at the array's two
    ends, which have one link only.
    """
    n_worms, n, _ = x.shape
    chain = x.reshape(n_worms * n, 3)
    edges = chain[1:] - chain[:-1]
    mids = 0.5 * (chain[1:] + chain[:-1])
    joining = np.zeros(len(edges), dtype=bool)
    joining[n - 1::n] = True
    link_force = np.zeros_like(edges)
    for a in range(len(edges)):
        for b in range(len(edges)):
            if abs(a - b) <= 1 or joining[a] or joining[b]:
                continue
            r = mids[a] - mids[b]
            d = np.linalg.norm(r)
            p = 1.0 - d / (2.0 * h_eff)
            if p <= 0.0:
                continue
            link_force[a] += K * (p + P0 * (p ** 3 + p ** 5 + p ** 7)) * abs(edges[a] @ edges[b]) * r / d
    vertex_force = np.empty_like(chain)
    vertex_force[0] = link_force[0]
    vertex_force[-1] = link_force[-1]
    vertex_force[1:-1] = 0.5 * (link_force[1:] + link_force[:-1])
    return vertex_force.reshape(x.shape)


def side_by_side(gap: float, jiggle: float, seed: int, n_worms: int = 3, n: int = 8):
    """Worms of ``n`` vertices side by side ``gap`` mm apart, staggered, heads alternating,
    every vertex moved by up to ``jiggle`` mm so that neighbours meet at some angle."""
    rng = np.random.default_rng(seed)
    x = np.zeros((n_worms, n, 3))
    for w in range(n_worms):
        x[w, :, 0] = (np.arange(n) - 0.5 * n) * P.edge_length + 0.3 * w
        x[w, :, 1] = gap * w
    x += rng.uniform(-jiggle, jiggle, size=x.shape)
    x[1::2] = x[1::2, ::-1]
    return x


@pytest.fixture(scope="module")
def pile():
    """Three worms 1 mm apart (< 2 h_eff): every link, the end links included, presses on its
    neighbours'."""
    x = side_by_side(1.0, 0.1, seed=7)
    f = joined_link_contact(x, P.link_contact_radius)
    assert np.all(np.abs(f[:, [0, -1]]).max(axis=-1) > 1e-2 * np.abs(f).max())
    return x, f


def test_end_force_of_the_joined_array_is_the_concatenated_rule(pile):
    """The authors' assembly equals ``end_force="concatenated"`` exactly (to round-off); it
    equals ``split`` everywhere but the array's first and last vertex, and ``whole`` nowhere at
    the interior worm ends."""
    x, joined = pile
    base = FIDELITY_PRESETS["paper"].replace(vertex_contact=False)
    scale = np.abs(joined).max()
    got = {rule: production_contact(base.replace(end_force=rule), x)
           for rule in ("concatenated", "split", "whole")}
    np.testing.assert_allclose(got["concatenated"], joined, rtol=1e-10, atol=1e-12 * scale)
    # split: off only at worm 0's tail and worm N-1's head, by the other half
    off = np.abs(got["split"] - joined).max(axis=-1) > 1e-9 * scale
    expected = np.zeros(x.shape[:2], dtype=bool)
    expected[0, 0] = expected[-1, -1] = True
    np.testing.assert_array_equal(off, expected)
    np.testing.assert_allclose(got["split"][0, 0], 0.5 * joined[0, 0], rtol=1e-10)
    np.testing.assert_allclose(got["split"][-1, -1], 0.5 * joined[-1, -1], rtol=1e-10)
    # whole: twice the joined array's force at every interior worm end
    off = np.abs(got["whole"] - joined).max(axis=-1) > 1e-9 * scale
    expected = np.zeros(x.shape[:2], dtype=bool)
    expected[:, [0, -1]] = True
    expected[0, 0] = expected[-1, -1] = False
    np.testing.assert_array_equal(off, expected)
    np.testing.assert_allclose(got["whole"][1:, 0], 2.0 * joined[1:, 0], rtol=1e-10)


def test_paper_preset_is_the_authors_choice_of_each():
    paper = FIDELITY_PRESETS["paper"]
    assert (paper.end_force, paper.vertex_weight, paper.drive_start, paper.rest_lengths,
            paper.twist, paper.twist_length, paper.walls, paper.bending) == (
        "concatenated", "dot", "random-heading", "initial", True, "voronoi", "projection",
        "turning-angle")
    # fast is the authors' model with cheaper numerics and no twist (docs/speed_accuracy.md:
    # 16 seeds of the 8-worm run and the 30-worm verdicts within paper's)
    fast = FIDELITY_PRESETS["fast"]
    assert fast.replace(integrator=paper.integrator, noise_distribution=paper.noise_distribution,
                        twist=True, name="paper") == paper
    assert (fast.integrator, fast.noise_distribution, fast.twist) == (
        "implicit-lagged", "uniform", False)
    # accurate keeps the project's forms with closest-point contact
    other = FIDELITY_PRESETS["accurate"]
    assert (other.end_force, other.vertex_weight, other.drive_start, other.rest_lengths,
            other.twist_length, other.walls) == (
        "split", "product", "head-tangent", "uniform", "rest", "soft")
    with pytest.raises(ValueError, match="end_force"):
        Fidelity(end_force="joined")


def authors_vertex_contact(x: np.ndarray, h_eff: float) -> np.ndarray:
    """Vertex-vertex contact with the authors' weight |c_a . c_b|, each worm's chords c its own
    (mean of the two edges, the one edge at a worm end); neighbours along a worm skipped; the
    force K (p + p0 (p^3 + p^5 + p^7)) w on each vertex along the line between them."""
    n_worms, n, _ = x.shape
    e = np.diff(x, axis=1)
    chord = np.concatenate([e[:, :1], 0.5 * (e[:, 1:] + e[:, :-1]), e[:, -1:]], axis=1)
    out = np.zeros_like(x)
    for wa in range(n_worms):
        for a in range(n):
            for wb in range(n_worms):
                for b in range(n):
                    if wa == wb and abs(a - b) <= 1:
                        continue
                    r = x[wa, a] - x[wb, b]
                    d = np.linalg.norm(r)
                    p = 1.0 - d / (2.0 * h_eff)
                    if p <= 0.0:
                        continue
                    w = abs(chord[wa, a] @ chord[wb, b])
                    out[wa, a] += K * (p + P0 * (p ** 3 + p ** 5 + p ** 7)) * w * r / d
    return out


def test_vertex_contact_weight_of_the_paper_preset_is_the_authors():
    """``vertex_weight="dot"`` (the `paper` preset) is the authors' |c_a . c_b| exactly;
    ``product`` is |c_a| |c_b| and repels more wherever the chords are not parallel."""
    x = side_by_side(0.6, 0.15, seed=3)                  # 0.6 mm < 2 h_eff,v = 0.75 mm
    expected = authors_vertex_contact(x, P.vertex_contact_radius)
    assert np.count_nonzero(np.abs(expected).max(axis=-1)) >= 12    # most vertices in contact
    vertex_only = FIDELITY_PRESETS["paper"].replace(contact_model="none", vertex_contact=True)
    assert vertex_only.vertex_weight == "dot"
    got = production_contact(vertex_only, x)
    scale = np.abs(expected).max()
    np.testing.assert_allclose(got, expected, rtol=1e-10, atol=1e-12 * scale)
    other = production_contact(vertex_only.replace(vertex_weight="product"), x)
    assert np.abs(other - expected).max() > 1e-3 * scale
    with pytest.raises(ValueError, match="vertex_weight"):
        Fidelity(vertex_weight="cosine")


def test_drive_start_random_heading_at_plus_alpha():
    """`paper` starts every head drive at +alpha with a uniformly random heading (the authors'
    code); ``head-tangent`` points it along the head and draws the sign (sec. 2.3.1)."""
    from wormenv.sim import Simulator

    assert FIDELITY_PRESETS["paper"].drive_start == "random-heading"
    thetas, signs = [], []
    for seed in range(5):
        sim = Simulator.from_preset("paper-slow", ic="8_worms", seed=seed, fidelity="paper")
        thetas.append(sim.head_state["theta"])
        np.testing.assert_array_equal(sim.head_state["sign"], 1.0)
    thetas = np.concatenate(thetas)
    assert np.all((thetas >= 0) & (thetas < 2 * np.pi))
    # uniform headings: the mean resultant length of 40 of them is ~ 1/sqrt(40) = 0.16
    assert abs(np.exp(1j * thetas).mean()) < 0.4
    for seed in range(3):
        sim = Simulator.from_preset("paper-slow", ic="8_worms", seed=seed,
                                    fidelity=FIDELITY_PRESETS["paper"].replace(
                                        drive_start="head-tangent"))
        x = sim.positions
        t = x[:, -1, :2] - x[:, -2, :2]
        np.testing.assert_allclose(sim.head_state["theta"], np.arctan2(t[:, 1], t[:, 0]))
        signs.append(sim.head_state["sign"])
    assert set(np.concatenate(signs)) == {-1.0, 1.0}
    with pytest.raises(ValueError, match="drive_start"):
        Fidelity(drive_start="north")


def test_rest_lengths_from_the_initial_condition(tmp_path):
    """``rest_lengths="initial"`` (the `paper` preset) starts a jittered layout free of
    stretching stress; ``uniform`` (l0 = L / n_edges) stretches or squeezes every edge the
    jitter moved. The rest lengths are state: a checkpoint keeps them."""
    from wormenv.sim import Simulator
    from wormenv.sim.initial import named_initial_condition

    params = Params()
    ic = named_initial_condition("8_worms", params.worm, rng=np.random.default_rng(5))
    edges = np.linalg.norm(np.diff(ic.positions, axis=1), axis=-1)
    assert np.abs(edges / params.worm.edge_length - 1).max() > 3e-3      # the jitter
    paper = Simulator(params, ic, fidelity="paper", seed=0)
    assert paper.fidelity.rest_lengths == "initial"
    np.testing.assert_array_equal(paper.state.rest_lengths[0], edges)
    assert paper.energy()["stretching"] < 1e-20 * params.worm.stretching_stiffness
    uniform = Simulator(params, ic, fidelity=FIDELITY_PRESETS["paper"].replace(
        rest_lengths="uniform"), seed=0)
    np.testing.assert_array_equal(uniform.state.rest_lengths[0], params.worm.edge_length)
    strain = edges / params.worm.edge_length - 1
    expected = 0.5 * params.worm.stretching_stiffness * params.worm.edge_length * (strain ** 2).sum()
    assert uniform.energy()["stretching"] == pytest.approx(expected, rel=1e-9)
    paper.step(20)
    path = paper.save(tmp_path / "rest")
    restored = Simulator.load(path)
    np.testing.assert_array_equal(restored.state.rest_lengths, paper.state.rest_lengths)
    paper.step(5)
    restored.step(5)
    np.testing.assert_array_equal(restored.positions, paper.positions)
    # a version 2 file (one l0 for all edges) is read with rest lengths l0
    import json

    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files if k != "rest_lengths"}
    header = json.loads(str(arrays.pop("header")))
    header["version"] = 2
    for new_field in ("vertex_weight", "drive_start", "rest_lengths", "twist_length", "walls"):
        del header["fidelity"][new_field]             # version 2 had none of them
    header["scene"]["walls"] = "soft"
    old = tmp_path / "v2.npz"
    np.savez(old, header=json.dumps(header), **arrays)
    np.testing.assert_array_equal(Simulator.load(old).state.rest_lengths,
                                  params.worm.edge_length)
    with pytest.raises(ValueError, match="rest_lengths"):
        Fidelity(rest_lengths="relaxed")


def test_walls_follow_the_fidelity_unless_the_scene_names_them():
    from wormenv.sim import Simulator

    projection = Fidelity(walls="projection")
    sim = Simulator.from_preset("paper-slow", ic="8_worms", fidelity=projection)
    assert "wall:projection" in sim.active_terms and "floor:projection" in sim.active_terms
    sim = Simulator.from_preset("paper-slow", ic="8_worms", fidelity=projection,
                                scene=Scene("dish", walls="soft"))
    assert "wall" in sim.active_terms and "wall:projection" not in sim.active_terms
    sim = Simulator.from_preset("paper-slow", ic="8_worms", fidelity=Fidelity(),
                                scene=Scene("dish", walls="projection"))
    assert "wall:projection" in sim.active_terms
    with pytest.raises(ValueError, match="walls"):
        Fidelity(walls="glass")
    with pytest.raises(ValueError, match="walls"):
        Scene("dish", walls="glass")
