"""Generated scenes: starts that are made by simulating or relaxing, above the simulator.

`Simulator` and `Batch` take an `InitialCondition` (or an array); their ``from_preset``
resolves names and paths with `wormenv.sim.initial.resolve_initial_condition`. The starts here
need the simulator itself: `tangled_blob` simulates a tangling gait, `relax_overlaps` relaxes
interpenetrating tubes, and `named_initial_condition` adds to the named layouts a simulated
stand-in for ``21_worms_tangled_IC`` when the authors' file is absent. Because they run the
simulator they sit above it: `wormenv.sim.initial` and the simulator know nothing of this module.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from wormenv import broadphase as bp
from wormenv._validate import check_finite, check_int, check_positive
from wormenv.params import SIM_LENGTH_MM, WormParams, preset
from wormenv.sim import contact as ct
from wormenv.sim import elastic as el
from wormenv.sim import initial
from wormenv.sim.batch import MIN_INITIAL_SEGMENT_GAP
from wormenv.sim.fidelity import FIDELITY_PRESETS
from wormenv.sim.initial import (InitialCondition, as_worm_positions, reference_dir,
                                 straight_worms)
from wormenv.sim.simulator import Simulator
from wormenv.sim.state import self_contact_exclusion
from wormenv.topology import pair_distances

TANGLED_IC = "21_worms_tangled_IC"


def named_initial_condition(name: str, worm_params: WormParams | None = None, *,
                            rng: np.random.Generator | None = None) -> InitialCondition:
    """Any named layout (`wormenv.sim.initial.NAMED`): the straight ones from
    `wormenv.sim.initial.named_initial_condition`, and ``21_worms_tangled_IC`` from the authors'
    file in ``../shared`` or, without it, one blob made by :func:`tangled_blob` with a fixed
    seed (about 30 s; cached in memory and on disk)."""
    worm = WormParams() if worm_params is None else worm_params
    if name == TANGLED_IC and not (reference_dir() / f"{TANGLED_IC}.mat").is_file():
        if not isinstance(worm, WormParams):
            raise ValueError(f"worm_params must be a WormParams, got {type(worm).__name__}")
        return _generated_tangle(worm)
    return initial.named_initial_condition(name, worm, rng=rng)



TANGLE_SEED = 21
TANGLE_VERSION = 1   # bump when tangled_blob changes what it makes


def _generated_tangle(worm: WormParams) -> InitialCondition:
    """The project's stand-in for ``21_worms_tangled_IC``: ``tangled_blob(21)`` with a fixed seed.

    Making it takes about 30 s, so it is kept in memory and on disk (``$WORMENV_CACHE`` or
    ``~/.cache/wormenv``), keyed by the worm parameters: environments reset from it often.
    """
    key = hashlib.sha1(json.dumps([TANGLE_VERSION, TANGLE_SEED, asdict(worm)],
                                  sort_keys=True).encode()).hexdigest()[:16]
    if key not in _TANGLE_CACHE:
        root = Path(os.environ.get("WORMENV_CACHE") or Path.home() / ".cache" / "wormenv")
        path = root / f"tangled_blob_21_{key}.npz"
        blob = None
        if path.is_file():
            try:
                with np.load(path, allow_pickle=False) as data:
                    blob = InitialCondition(data["positions"], float(data["dish_radius"]),
                                            "21_worms_tangled_IC")
            except (OSError, ValueError, KeyError):
                blob = None     # a damaged cache file: make it again
        if blob is None or blob.positions.shape != (21, worm.n_vertices, 3):
            blob = tangled_blob(21, worm, np.random.default_rng(TANGLE_SEED),
                                name="21_worms_tangled_IC")
            try:
                root.mkdir(parents=True, exist_ok=True)
                tmp = path.with_suffix(f".{os.getpid()}.tmp.npz")
                np.savez(tmp, positions=blob.positions, dish_radius=blob.dish_radius)
                os.replace(tmp, path)
            except OSError:
                pass            # a read-only home: keep it in memory only
        _TANGLE_CACHE[key] = blob
    cached = _TANGLE_CACHE[key]
    return InitialCondition(cached.positions, cached.dish_radius, cached.name)


_TANGLE_CACHE: dict[str, InitialCondition] = {}


# --- a tangled blob ---------------------------------------------------------------------------
def tangled_blob(n_worms: int, worm_params: WormParams | None = None,
                 rng: np.random.Generator | None = None, *, params=None, gamma: float = 2.0,
                 t_alpha: float = 120.0, oversample: float = 1.5, spacing: float | None = None,
                 fidelity=None, rounds: int = 3, radius: float | None = None,
                 release_radius: float = 135.0 * SIM_LENGTH_MM,
                 name: str = "tangled_blob") -> InitialCondition:
    """A tangle made by simulating a tangling gait in a tight dish and keeping the touching cluster.

    ``ceil(oversample * n_worms)`` straight worms start in a block at ``spacing`` (default the
    tight reference spacing, 1.5 simulation units = 2.5 mm) in a dish that just encloses it, as in
    ``30_worms_tight``; they run the scripted head gait with chirality number ``gamma`` (2: a
    tangling gait, supplement sec. 2.3-2.5) for ``t_alpha`` / alpha seconds under ``params``
    (default ``paper-slow``, with ``worm_params``). Worms touch where their tubes of ``radius``
    (default h_eff = 1.25 h) come within 2 r; from the largest connected cluster of touching worms
    we keep ``n_worms``, grown breadth-first from its best connected worm so that the blob stays
    connected. If the cluster is too small the run goes on, up to ``rounds`` times.

    ``fidelity`` defaults to ``fast`` at half its time step: the dense block at full step blew
    up (SimulationUnstable) for 21 worms with both ``fast`` and ``paper`` (2026-12-12). A
    21-worm blob takes about 30 s on one core; at r = 1.25 h its T_c is about 6, at r = h about
    0.6, like the authors' ``21_worms_tangled_IC`` (5.8 and 0.58).

    The blob is returned centred on the z axis with ``dish_radius`` = ``release_radius`` (default
    that of the authors' ``21_worms_tangled_IC``, 225 mm: effectively unconfined).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import breadth_first_order, connected_components


    worm = WormParams() if worm_params is None else worm_params
    if not isinstance(worm, WormParams):
        raise ValueError(f"worm_params must be a WormParams, got {type(worm).__name__}")
    n_worms = check_int("n_worms", n_worms, lo=2, hi=10_000)
    if rng is None or not isinstance(rng, np.random.Generator):
        raise ValueError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    t_alpha = check_positive("t_alpha", t_alpha)
    oversample = check_finite("oversample", oversample)
    if not 1.0 <= oversample <= 10.0:
        raise ValueError(f"oversample must lie in [1, 10], got {oversample!r}")
    rounds = check_int("rounds", rounds, lo=1, hi=100)
    release_radius = check_positive("release_radius", release_radius)
    spacing = 1.5 * SIM_LENGTH_MM if spacing is None else check_positive("spacing", spacing)
    radius = worm.link_contact_radius if radius is None else check_positive("radius", radius)
    if params is None:
        params = preset("paper-slow")
    if fidelity is None:
        fidelity = replace(FIDELITY_PRESETS["fast"], dt_factor=0.5, name="fast-half-dt")
    params = params.replace(worm=worm, drive__gamma=check_positive("gamma", gamma))

    n_start = int(math.ceil(oversample * n_worms))
    block = straight_worms(n_start, spacing, None, worm, rng=rng)
    reach = float(np.max(np.hypot(block.positions[..., 0], block.positions[..., 1])))
    start = InitialCondition(block.positions, reach + 2.0 * worm.radius, f"{name}:start")
    sim = Simulator(params, start, scene="dish", fidelity=fidelity, seed=rng)
    for _ in range(rounds):
        sim.step(max(1, int(round(t_alpha / params.drive.alpha / sim.dt))))
        x = sim.positions
        pairs, _ = pair_distances(x, 2.0 * radius)
        graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])) if len(pairs) else
                           (np.zeros(0), (np.zeros(0, int), np.zeros(0, int))),
                           shape=(n_start, n_start)).tocsr()
        graph = graph + graph.T
        _, labels = connected_components(graph, directed=False)
        largest = np.bincount(labels).argmax()
        members = np.flatnonzero(labels == largest)
        if members.size >= n_worms:
            break
    else:
        raise ValueError(f"n_worms={n_worms}: the largest touching cluster after {rounds} rounds "
                         f"of t_alpha={t_alpha:g} has {members.size} worms; raise oversample, "
                         f"t_alpha or rounds")
    degree = np.asarray(graph.sum(axis=1)).ravel()
    root = members[np.argmax(degree[members])]
    order = breadth_first_order(graph, root, directed=False, return_predecessors=False)
    keep = np.sort(order[:n_worms])
    blob = x[keep]
    blob[..., :2] -= blob[..., :2].reshape(-1, 2).mean(axis=0)
    if np.max(np.hypot(blob[..., 0], blob[..., 1])) > release_radius:
        raise ValueError(f"release_radius={release_radius:.4g} mm does not hold the blob")
    return InitialCondition(blob, release_radius, name)


# --- relaxing a start for closest-point contact -------------------------------------------------
def relax_overlaps(ic, worm_params: WormParams | None = None, *, min_gap: float | None = None,
                   max_iter: int = 20_000, name: str | None = None) -> InitialCondition:
    """The start ``ic`` moved just far enough that no two links' tubes interpenetrate.

    A layout made for the authors' midpoint contact (the 21-worm tangle: closest points of two
    links 0.79 mm = 1.58 h apart) starts deep in the overlap of closest-point (``segment``)
    contact, which `Simulator` refuses. This is the overdamped gradient flow of the elastic
    energy (stretching and bending) plus the segment contact energy of sec. 2.2.1, x += mu F
    with mu = 1 / (the stiffest linear spring) and no vertex moving more than h / 50 per
    iteration, stopped once every closest-point gap (links of one worm within 2 h_eff along it
    excepted, as in the model) is at least ``min_gap`` (default 2.02 h: just above the
    simulator's limit of 2 h). Small steps of a force that repels at any angle cannot carry one
    centreline through another, so the topology of the tangle is kept. Raises ValueError if
    ``max_iter`` iterations do not get there. The dish radius and the name carry over
    (``name`` overrides it).
    """
    worm = WormParams() if worm_params is None else worm_params
    if not isinstance(worm, WormParams):
        raise ValueError(f"worm_params must be a WormParams, got {type(worm).__name__}")
    dish_radius, base = getattr(ic, "dish_radius", None), getattr(ic, "name", "array")
    x = as_worm_positions("ic", getattr(ic, "positions", ic)).copy()
    max_iter = check_int("max_iter", max_iter, lo=1, hi=10_000_000)
    target = (1.01 * MIN_INITIAL_SEGMENT_GAP * worm.radius if min_gap is None
              else check_positive("min_gap", min_gap))
    h_eff, l0 = worm.link_contact_radius, worm.edge_length
    if target >= 2.0 * h_eff:
        raise ValueError(f"min_gap must be below the contact range 2 h_eff = {2 * h_eff:.4g} mm,"
                         f" got {target:.4g}")
    exclude = self_contact_exclusion(2.0 * h_eff, l0, closest_point=True)
    k_lin = (4.0 * worm.stretching_stiffness / l0
             + 4.0 * worm.contact_stiffness * l0 ** 2 / (2.0 * h_eff))
    mu, cap = 1.0 / k_lin, worm.radius / 50.0
    forces = np.zeros_like(x)
    for _ in range(max_iter):
        longest = float(np.linalg.norm(np.diff(x, axis=1), axis=-1).max())
        pairs = bp.link_pairs(x, 2.0 * h_eff + longest, 0.0, exclude)
        gaps = ct.segment_gaps(x, pairs, 2.0 * h_eff) if pairs.shape[0] else np.full(1, np.inf)
        if float(gaps.min()) >= target:
            return InitialCondition(x, dish_radius, base if name is None else name)
        forces.fill(0.0)
        el.stretching_forces(x, l0, worm.stretching_stiffness, forces)
        el.bending_forces(x, l0, worm.bending_stiffness, forces)
        ct.segment_link_contact(x, pairs, worm.contact_stiffness, h_eff,
                                worm.contact_stiffening, forces)
        move = mu * forces
        largest = float(np.sqrt((move ** 2).sum(axis=-1)).max())
        if largest > cap:
            move *= cap / largest
        x += move
    raise ValueError(f"max_iter={max_iter}: the closest-point gaps are still below "
                     f"{target:.4g} mm (smallest {float(gaps.min()):.4g} mm)")
