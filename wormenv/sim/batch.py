"""K independent worlds of one preset, stepped together by one compiled call.

`Batch` owns one `State` record of K worlds (`wormenv.sim.state`), the shared `Consts`, one
numpy Generator per world and the random numbers each world has drawn ahead. `Batch.step(n)`
advances every world n steps in one compiled call of `wormenv.sim.step`, spread over numba's
threads (``prange`` over worlds; ``NUMBA_NUM_THREADS`` or ``threads=`` sets how many). A world
that blows up stops at its last good state and is flagged in `unstable`; the others go on.

World k is bit-identical to ``Simulator(params, ic, seed=seeds[k])`` given the same head
commands: a `Simulator` is a batch of one world, and both run the same compiled `run_world`.

>>> from wormenv.sim import Batch
>>> batch = Batch.from_preset("paper-slow", ic="8_worms", worlds=4, seed=0)  # doctest: +SKIP
>>> batch.step(100); batch.positions.shape                                   # doctest: +SKIP
(4, 8, 42, 3)
"""
from __future__ import annotations

import math

import numba
import numpy as np

from wormenv import broadphase as bp
from wormenv._validate import check_finite, check_int
from wormenv.errors import SimulationUnstable
from wormenv.params import Params, preset
from wormenv.sim import boundaries as bd
from wormenv.sim import integrator as it
from wormenv.sim import state as st
from wormenv.sim import step as sp
from wormenv.sim import twist as tw
from wormenv.sim.adaptive import (MAX_PIECES, MAX_STEP_FRACTION, OMEGA_DT_LIMIT, pieces_for,
                                  step_guards)
from wormenv.sim.contact import segment_gaps
from wormenv.sim.fidelity import Fidelity, as_fidelity
from wormenv.sim.initial import (InitialCondition, as_worm_positions, resample,
                                 resolve_initial_condition)

# Soft walls: stiffness in units of the stretching spring EA / l0 of one link.
WALL_STIFFNESS_FACTOR = 2.0
# Verlet skin of the contact pair lists, in worm radii.
SKIN_FRACTION = 1.0
# Deepest overlap allowed between two initial worms: link midpoints closer than this many h.
MIN_INITIAL_SEPARATION = 1.0
# With closest-point (segment) contact the worms' tubes of radius h must not interpenetrate at the
# start: closest points of two links closer than this many h are an overlap the model pushes
# apart with V(p) at p >= 0.2 (the authors' 21-worm tangle has 0.79 mm = 1.58 h: p = 0.37,
# 1.8e5 nJ of contact energy, released at ~4 m/s in the first steps).
MIN_INITIAL_SEGMENT_GAP = 2.0
# Warn once when more than this fraction of a run's steps needed the substep retry: the run
# is then several times slower than its dt suggests (issue: paper-fast at 5 dt substepped 99 %).
SUBSTEP_WARNING_FRACTION = 0.05
# Pair-list rows kept per link to start with; the buffers grow when a list does not fit.
PAIRS_PER_LINK = 8


def as_initial_condition(ic) -> InitialCondition:
    """An `InitialCondition` from one, or from an (N, n, 3) array (named ``array``)."""
    if isinstance(ic, InitialCondition):
        return ic
    if isinstance(ic, (str, bytes)):
        raise ValueError(f"ic={ic!r}: a name or path is resolved by Simulator.from_preset / "
                         f"Batch.from_preset or wormenv.sim.initial.resolve_initial_condition; "
                         f"Simulator and Batch take an InitialCondition or an (N, n, 3) array")
    if hasattr(ic, "positions") and hasattr(ic, "dish_radius"):
        return InitialCondition(as_worm_positions("ic", ic.positions), ic.dish_radius,
                                str(getattr(ic, "name", "")))
    return InitialCondition(as_worm_positions("ic", ic), None, "array")


def _as_rng(seed, name="seed"):
    """(Generator, seed int or None) from an int, a Generator or None."""
    if isinstance(seed, np.random.Generator):
        return seed, None
    if seed is None:
        return np.random.default_rng(), None
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
        if seed < 0:
            raise ValueError(f"{name} must be a non-negative integer, got {seed}")
        return np.random.default_rng(int(seed)), int(seed)
    raise ValueError(f"{name} must be an int, a numpy Generator or None, got {seed!r}")


def check_model(params: Params, fidelity: Fidelity, scene, C: st.Consts) -> float:
    """Refuse a dt beyond ``MAX_PIECES`` stability bounds and a periodic box too small; returns
    the bound (a dt above it is taken in pieces, `wormenv.sim.adaptive`)."""
    worm = params.worm
    link_model = fidelity.contact_model
    dt_bound = it.stability_bound(worm, C.wall_stiffness if C.wall_mode == 1 else 0.0,
                                  C.vertex_on, contact_model=link_model,
                                  stiff_implicit=C.stiff_theta > 0.0)
    if not C.dt > 0 or not math.isfinite(C.dt):
        raise ValueError(f"dt must be > 0, got {C.dt}")
    if C.dt > MAX_PIECES * dt_bound:
        raise ValueError(f"dt = {C.dt:.4g} s exceeds {MAX_PIECES} times the stability bound "
                         f"{dt_bound:.4g} s of the explicit position update (stretching EA/l0, "
                         f"{link_model} contact K, wall stiffness); use dt <= "
                         f"{MAX_PIECES * dt_bound:.4g} (Fidelity.dt_factor; above "
                         f"{dt_bound:.4g} s each step is taken in pieces)")
    if scene.kind == "periodic" and (C.link_model != 0 or C.vertex_on):
        # the broadphase's minimum image is exact while a side holds three cells of the largest
        # cutoff; edges may stretch to 3 l0 (the start's limit) under segment contact
        cutoff = max(2.0 * C.h_link + C.skin + (3.0 * C.rest_length if C.link_model == 2 else 0),
                     2.0 * C.h_vertex + C.skin if C.vertex_on else 0.0,
                     2.0 * C.h_friction + C.skin if C.friction_on else 0.0)
        need = 3.0 * cutoff
        sides = [s for s in scene.box if s > 0]
        if min(sides) < need:
            raise ValueError(f"box sides must be at least {need:.4g} mm (three contact ranges "
                             f"with the skin) for contact through the faces, got {scene.box}")
    return dt_bound


def model_consts(params: Params, fidelity: Fidelity, scene, n_worms: int,
                 n_vertices: int) -> tuple[st.Consts, float]:
    """The checked `Consts` of a model and its stability bound: a dt above the bound gets
    ``pieces = ceil(dt / bound)`` pieces per step, and the contact rule its stiffness limit
    for dt / pieces (`wormenv.sim.adaptive`)."""
    def build(pieces, stiff, move):
        return st.make_consts(params, fidelity, scene, n_worms, n_vertices,
                              max_step_fraction=move,
                              wall_stiffness_factor=WALL_STIFFNESS_FACTOR,
                              skin_fraction=SKIN_FRACTION, pieces=pieces, stiff_contact=stiff)
    C = build(1, math.inf, MAX_STEP_FRACTION)
    bound = check_model(params, fidelity, scene, C)
    pieces = pieces_for(C.dt, bound)
    wall = C.wall_stiffness if C.wall_mode == 1 else 0.0
    move, stiff = step_guards(params.worm, wall, C.dt / pieces, C.stiff_theta > 0.0)
    return build(pieces, stiff, move), bound


def check_start(x: np.ndarray, scene, C: st.Consts, radius: float) -> None:
    """Refuse a start the first step cannot take: outside the dish, edges far from rest, deep
    overlaps (midpoints closer than MIN_INITIAL_SEPARATION h; closest points closer than
    MIN_INITIAL_SEGMENT_GAP h under segment contact)."""
    bd.check_inside(x, scene, radius, "ic")
    if scene.has_floor and float(x[..., 2].min()) < 0.0:
        raise ValueError(f"ic: a vertex lies below the dish floor (z = "
                         f"{float(x[..., 2].min()):.3f} mm < 0)")
    l0 = C.rest_length
    edges = np.linalg.norm(np.diff(x, axis=1), axis=-1)
    if edges.min() < 0.2 * l0 or edges.max() > 3.0 * l0:
        raise ValueError(f"ic: edge lengths must lie within [0.2, 3] rest lengths ({l0:.4g} mm), "
                         f"got [{edges.min():.4g}, {edges.max():.4g}] mm")
    if C.link_model == 0 and not C.vertex_on:
        return                       # without contact worms pass through each other freely
    limit = MIN_INITIAL_SEPARATION * radius
    pairs = bp.link_pairs(x, limit, 0.0, C.link_exclude, C.box)
    if pairs.shape[0]:
        mid = 0.5 * (x[:, 1:] + x[:, :-1])
        r = mid[pairs[:, 0], pairs[:, 1]] - mid[pairs[:, 2], pairs[:, 3]]
        for c in range(3):                         # the minimum image, as the kernels take it
            if C.box[c] > 0:
                r[:, c] -= C.box[c] * np.floor(r[:, c] / C.box[c] + 0.5)
        d = np.linalg.norm(r, axis=-1)
        i = int(np.argmin(d))
        a, b = pairs[i, 0], pairs[i, 2]
        raise ValueError(f"ic: worms {a} and {b} overlap (link midpoints {d[i]:.3f} mm apart, "
                         f"below {limit:.3f} mm = {MIN_INITIAL_SEPARATION:g} h): beyond the "
                         f"contact range")
    if C.link_model == 2:
        limit = MIN_INITIAL_SEGMENT_GAP * radius
        pairs = bp.link_pairs(x, limit + float(edges.max()), 0.0, C.link_exclude, C.box)
        if pairs.shape[0]:
            gaps = segment_gaps(x, pairs, 2.0 * C.h_link)
            i = int(np.argmin(gaps))
            if gaps[i] < limit:
                a, b = pairs[i, 0], pairs[i, 2]
                p = 1.0 - gaps[i] / (2.0 * C.h_link)
                raise ValueError(
                    f"ic: worms {a} and {b} overlap under segment contact (closest points "
                    f"{gaps[i]:.3f} mm apart, below {limit:.3f} mm = "
                    f"{MIN_INITIAL_SEGMENT_GAP:g} h; overlap p = {p:.2f}): the contact would "
                    f"throw them apart; relax it first with "
                    f"wormenv.sim.scenes.relax_overlaps or use contact_model='paper'")


def positions_of(state: st.State, k: int) -> np.ndarray:
    """World k's current positions (a view)."""
    return state.x[k, state.parity[k]]


class Batch:
    """K independent worlds of one preset and initial-condition kind (module docstring).

    ``ic``: an `InitialCondition` or (N, n, 3) array shared by all worlds, a list of K of them,
    or a callable ``ic(worm_params, rng)`` returning one, drawn from each world's own Generator
    (so each seed fixes its start). ``seeds``: K ints (or Generators); world k starts from
    ``numpy.random.default_rng(seeds[k])``. ``threads``: numba threads for `step` (None: numba's
    default, ``NUMBA_NUM_THREADS``; 1 runs the worlds one after another in the calling thread).
    """

    def __init__(self, params: Params, ic, seeds=(0,), scene="dish", fidelity="paper",
                 threads: int | None = None):
        if not isinstance(params, Params):
            raise ValueError(f"params must be a wormenv.params.Params, got {type(params).__name__}")
        self.fidelity: Fidelity = as_fidelity(fidelity)
        if isinstance(seeds, (int, np.integer, np.random.Generator)) or seeds is None:
            seeds = [seeds]
        seeds = list(seeds)
        if not 1 <= len(seeds) <= 100_000:
            raise ValueError(f"seeds must hold 1 to 100000 seeds (one per world), got {len(seeds)}")
        K = len(seeds)
        if isinstance(ic, (list, tuple)) and not all(
                isinstance(i, (InitialCondition, np.ndarray)) or callable(i) for i in ic):
            ic = as_initial_condition(ic)          # nested lists of numbers: one array
        if isinstance(ic, (list, tuple)):
            if len(ic) != K:
                raise ValueError(f"ic: a list of initial conditions needs one per world ({K}), "
                                 f"got {len(ic)}")
        self._ic_spec = ic
        self.threads = None if threads is None else check_int(
            "threads", threads, lo=1, hi=numba.config.NUMBA_NUM_THREADS)
        self._scene_arg = scene
        self._base_params = params
        self.rngs, self.seeds = [], []
        starts = []
        for k, seed in enumerate(seeds):
            rng, s = _as_rng(seed, "seeds" if K > 1 else "seed")
            self.rngs.append(rng)
            self.seeds.append(s)
            starts.append(self._initial_condition(k, rng))
        first = starts[0]
        n_edges = first.n_edges
        self.params = params if n_edges == params.worm.n_edges else params.replace(
            worm__n_edges=n_edges)
        self.scene = bd.as_scene(scene, first.dish_radius)
        for k, ic_k in enumerate(starts[1:], start=1):
            if ic_k.positions.shape != first.positions.shape:
                raise ValueError(f"ic: world {k} has shape {ic_k.positions.shape}, world 0 "
                                 f"{first.positions.shape}: the worlds of a batch share N and n")
            if bd.as_scene(scene, ic_k.dish_radius) != self.scene:
                raise ValueError(f"ic: world {k}'s dish radius differs from world 0's; the "
                                 f"worlds of a batch share one scene")
        self.n_worms, self.n_vertices = first.positions.shape[0], first.positions.shape[1]
        self.consts, self.dt_bound = model_consts(self.params, self.fidelity, self.scene,
                                                  self.n_worms, self.n_vertices)
        self.dt = self.consts.dt
        nf, nt, n_normals = st.random_numbers_per_step(self.n_worms, self.n_vertices,
                                                       self.fidelity.noise, self.fidelity.twist)
        self.block = st.block_length(n_normals)
        cap = max(64, PAIRS_PER_LINK * self.n_worms * (self.n_vertices - 1))
        self.state = st.allocate_state(K, self.n_worms, self.n_vertices, self.block, n_normals,
                                       cap, cap if self.consts.vertex_on else 16)
        self.work = st.allocate_work(K, self.n_worms, self.n_vertices,
                                     self.consts.stiff_theta > 0.0)
        self.ic_names = [ic_k.name for ic_k in starts]
        self.unstable = np.zeros(K, dtype=bool)
        self.messages = [""] * K
        self._init_clock(K)
        self._warn_pieces()
        for k in range(K):
            self._start_world(k, starts[k].positions)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_preset(cls, preset_name: str = "paper-slow", ic="8_worms", worlds: int = 1,
                    seed: int = 0, seeds=None, gamma=None, fidelity="paper", scene="dish",
                    threads: int | None = None, **param_changes) -> "Batch":
        """K = ``worlds`` worlds with seeds ``seed, seed + 1, ...`` (or the list ``seeds``).

        ``ic`` is a name, a ``.mat`` path, an `InitialCondition`, an array or a callable
        (`wormenv.sim.initial.resolve_initial_condition`); the rest as `Simulator.from_preset`.
        """
        if seeds is None:
            worlds = check_int("worlds", worlds, lo=1, hi=100_000)
            seed = check_int("seed", seed, lo=0)
            seeds = [seed + k for k in range(worlds)]
        if gamma is not None:
            param_changes["drive__gamma"] = gamma
        params = preset(preset_name, **param_changes)
        return cls(params, resolve_initial_condition(ic, params.worm), seeds, scene=scene,
                   fidelity=fidelity, threads=threads)

    def _initial_condition(self, k: int, rng) -> InitialCondition:
        ic = self._ic_spec[k] if isinstance(self._ic_spec, (list, tuple)) else self._ic_spec
        if ic is None:
            raise ValueError("this batch was loaded from a checkpoint, which keeps no initial "
                             "condition to reset from")
        return self._initial_condition_from(ic, rng)

    def _initial_condition_from(self, ic, rng) -> InitialCondition:
        if callable(ic) and not isinstance(ic, (InitialCondition, np.ndarray)):
            ic = ic(self._base_params.worm, rng)
        ic = as_initial_condition(ic)
        n_edges = self.fidelity.n_edges
        if n_edges is not None and n_edges != ic.n_edges:
            ic = InitialCondition(resample(ic.positions, n_edges), ic.dish_radius, ic.name)
        return ic

    def _start_world(self, k: int, positions: np.ndarray) -> None:
        """World k at rest at ``positions``, its drive and random numbers drawn from its rng."""
        S, C, rng = self.state, self.consts, self.rngs[k]
        check_start(positions, self.scene, C, self.params.worm.radius)
        S.parity[k] = 0
        for field in (S.x, S.v, S.a, S.twist_angle, S.twist_rate, S.twist_acceleration,
                      S.reference_twist):
            field[k] = 0.0
        S.x[k, :] = positions
        # stretching rest lengths: l0 for every edge, or (the authors') each edge's initial one
        if self.fidelity.rest_lengths == "initial":
            S.rest_lengths[k] = np.linalg.norm(np.diff(positions, axis=1), axis=-1)
        else:
            S.rest_lengths[k] = C.rest_length
        if self.fidelity.drive_start == "random-heading":
            # the authors' code: every worm turns at +alpha (S_0 = 0) from a uniformly random
            # heading, whatever the direction its head points in
            S.head_theta[k] = rng.uniform(0.0, 2.0 * np.pi, self.n_worms)
            S.head_sign[k] = 1.0
        else:
            # along each head's horizontal tangent (random if it is vertical), and
            # S_0 ~ Bernoulli(1/2) (sec. 2.3.1): each worm turns either way
            t = positions[:, -1, :2] - positions[:, -2, :2]
            theta = np.arctan2(t[:, 1], t[:, 0])
            flat = np.hypot(t[:, 0], t[:, 1]) < 1e-9
            if np.any(flat):
                theta[flat] = rng.uniform(0.0, 2.0 * np.pi, int(flat.sum()))
            S.head_theta[k] = theta
            S.head_sign[k] = np.where(rng.random(self.n_worms) < 0.5, -1.0, 1.0)
        S.head_force[k] = self.params.drive.force
        S.controlled[k] = False
        for field in (S.command_turn, S.command_force, S.command_vertical):
            field[k] = 0.0
        # untwisted worms: theta = omega = 0, frames with zero reference twist
        tangent, director = tw.initial_reference_frame(positions)
        S.tangent[k, :] = tangent
        S.director[k, :] = director
        S.steps[k] = S.substepped[k] = S.iterations[k] = 0
        self.clock_steps[k], self.clock_time[k] = 0, 0.0
        self._draw_block(k)
        while not sp.start_world(self.state, self.work, C, k):
            self._grow_pairs()
        self._check_first_step(k)
        self.unstable[k] = False
        self.messages[k] = ""

    def _check_first_step(self, k: int) -> None:
        """Refuse a start whose first step cannot be taken, even in substeps (worms overlapping
        deeper than the contact's stiff core lets one step resolve: two worms 0.55-0.75 mm apart
        at paper-slow, a fold at 0.8 mm). The step is tried on world k and undone: the record
        is restored field by field, so the start is exactly as if it had not been tried."""
        S = self.state
        saved = {name: getattr(S, name)[k].copy() for name in S._fields}
        todo = np.zeros(self.worlds, dtype=np.int64)
        todo[k] = 1
        done, status = np.zeros_like(todo), np.zeros_like(todo)
        while True:
            sp.run_worlds(self.state, self.work, self.consts, todo, done, status)
            if status[k] != st.PAIRS_FULL:
                break
            self._grow_pairs()
        S = self.state
        for name, value in saved.items():
            field = getattr(S, name)
            if name in ("link_pairs", "vertex_pairs"):
                field[k, :value.shape[0]] = value
            else:
                field[k] = value
        if status[k] in (st.TOO_FAR, st.NOT_FINITE):
            x = positions_of(S, k)
            mid = 0.5 * (x[:, 1:] + x[:, :-1])
            pairs = bp.link_pairs(x, 2.0 * self.consts.h_link, 0.0, self.consts.link_exclude,
                                   self.consts.box)
            closest = ""
            if pairs.shape[0]:
                d = np.linalg.norm(mid[pairs[:, 0], pairs[:, 1]] - mid[pairs[:, 2], pairs[:, 3]],
                                   axis=-1)
                i = int(np.argmin(d))
                closest = (f" (closest: worms {pairs[i, 0]} and {pairs[i, 2]}, link midpoints "
                           f"{d[i]:.3f} mm = {d[i] / self.params.worm.radius:.2f} h apart)")
            raise ValueError(f"ic: the first step cannot be taken even in "
                             f"{self.fidelity.substeps} substeps: worms overlap too deeply"
                             f"{closest}; start them further apart (wormenv.sim.scenes."
                             f"relax_overlaps separates tubes) or use a smaller dt")

    def reset_world(self, k: int, seed=None, ic=None) -> None:
        """Start world k afresh from its initial condition with a new seed (or Generator).

        ``ic`` (an `InitialCondition` or (N, n, 3) array) replaces the batch's initial-condition
        spec for this start only; world k then equals ``Simulator(params, ic, seed=seed)``
        (the vector envs draw each episode's start from their own per-world Generator).
        """
        k = check_int("world", k, lo=0, hi=self.worlds - 1)
        self.rngs[k], self.seeds[k] = _as_rng(seed)
        if ic is None:
            ic = self._initial_condition(k, self.rngs[k])
        else:
            ic = self._initial_condition_from(ic, self.rngs[k])
        if ic.positions.shape != (self.n_worms, self.n_vertices, 3):
            raise ValueError(f"ic: the new start of world {k} has shape {ic.positions.shape}, "
                             f"expected {(self.n_worms, self.n_vertices, 3)}")
        self.ic_names[k] = ic.name
        self._start_world(k, ic.positions)

    # ------------------------------------------------------------------ random numbers
    def _draw_block(self, k: int) -> None:
        """World k's next ``block`` steps of random numbers, from its own Generator."""
        S, C, rng = self.state, self.consts, self.rngs[k]
        nf = C.n_force_normals
        normals = S.normals[k]
        if self.fidelity.noise_distribution == "uniform" and nf:
            # uniform on [-sqrt 3, sqrt 3]: mean 0, variance 1, five times cheaper to draw
            u = rng.random((self.block, nf))
            normals[:, :nf] = (2.0 * u - 1.0) * math.sqrt(3.0)
            normals[:, nf:] = rng.standard_normal((self.block, normals.shape[1] - nf))
        else:
            normals[:] = rng.standard_normal((self.block, normals.shape[1]))
        S.uniforms[k] = rng.random((self.block, self.n_worms))
        S.cursor[k] = 0

    # ------------------------------------------------------------------ stepping
    def _grow_pairs(self) -> None:
        S = self.state
        self.state = st.grow_pairs(S, 2 * S.link_pairs.shape[1], 2 * S.vertex_pairs.shape[1])

    def step(self, n: int = 1, worlds=None) -> np.ndarray:
        """Advance every world (or those of the index list ``worlds``) ``n`` steps.

        Returns the (K,) bool array of worlds that blew up in this call: each of those stops at
        its last good state, keeps ``unstable[k]`` and its message in ``messages[k]``, and takes
        no further steps until `reset_world` (or `clear_unstable`).
        """
        n = check_int("n", n, lo=0)
        K = self.worlds
        selected = np.zeros(K, dtype=bool)
        if worlds is None:
            selected[:] = True
        else:
            idx = np.asarray(worlds)
            if idx.dtype == bool:
                if idx.shape != (K,):
                    raise ValueError(f"worlds: a mask must have shape ({K},), got {idx.shape}")
                selected = idx.copy()
            else:
                for k in np.atleast_1d(idx):
                    selected[check_int("worlds", int(k), lo=0, hi=K - 1)] = True
        remaining = np.where(selected & ~self.unstable, n, 0).astype(np.int64)
        failed = np.zeros(K, dtype=bool)
        done = np.zeros(K, dtype=np.int64)
        status = np.zeros(K, dtype=np.int64)
        while remaining.any():
            S = self.state
            for k in np.flatnonzero(remaining):
                if S.cursor[k] >= self.block:
                    self._draw_block(k)
            todo = np.minimum(remaining, self.block - S.cursor)
            done[:] = 0
            status[:] = 0
            self._run(todo, done, status)
            remaining -= done
            if np.any(status == st.PAIRS_FULL):
                self._grow_pairs()
            for k in np.flatnonzero((status == st.TOO_FAR) | (status == st.NOT_FINITE)):
                self.unstable[k] = failed[k] = True
                remaining[k] = 0
                self.messages[k] = self._failure_message(k, int(status[k]))
        self._check_substeps()
        return failed

    def _run(self, todo, done, status):
        if self.threads == 1 or self.worlds == 1:
            sp.run_worlds(self.state, self.work, self.consts, todo, done, status)
            return
        previous = numba.get_num_threads()
        if self.threads is not None:
            numba.set_num_threads(self.threads)
        try:
            sp.run_worlds_parallel(self.state, self.work, self.consts, todo, done, status)
        finally:
            numba.set_num_threads(previous)

    def _failure_message(self, k: int, status: int) -> str:
        what = (f"a vertex would move more than "
                f"{self.consts.max_move / self.params.worm.radius:g} h = "
                f"{self.consts.max_move:.3g} mm in one step" if status == st.TOO_FAR
                else "the velocity became non-finite")
        t = float(self.times[k])
        n = self.consts.pieces * self.fidelity.substeps
        return (f"at t = {t:.6g} s (step {int(self.state.steps[k])}) {what}, even in "
                f"{n} substeps of dt / {n}; state left at the last good step")

    @property
    def pieces(self) -> int:
        """How many pieces every step is taken in: 1, or ceil(dt / dt_bound) when dt is above
        the stability bound (`wormenv.sim.adaptive`)."""
        return int(self.consts.pieces)

    def _warn_pieces(self) -> None:
        import warnings

        self._warned_substeps = self.pieces > 1       # said once here, not again per call
        if self.pieces > 1:
            warnings.warn(f"dt = {self.dt:.4g} s is above the stability bound "
                          f"{self.dt_bound:.4g} s: each step is taken as {self.pieces} pieces "
                          f"of dt / {self.pieces} (counted in substepped), so it costs "
                          f"{self.pieces}x", RuntimeWarning, stacklevel=4)

    def _check_substeps(self) -> None:
        import warnings

        # counted over the whole run so far, so that a run stepped in short calls warns too
        taken = int(self.state.steps.sum())
        sub = int(self.state.substepped.sum())
        if (not self._warned_substeps and taken >= 100
                and sub > SUBSTEP_WARNING_FRACTION * taken):
            self._warned_substeps = True
            warnings.warn(f"{sub} of {taken} steps ({100.0 * sub / taken:.0f} %) needed the "
                          f"retry in {self.fidelity.substeps} substeps (a vertex moving more "
                          f"than {self.consts.max_move / self.params.worm.radius:g} h, or a "
                          f"contact stiff enough for omega dt > "
                          f"{OMEGA_DT_LIMIT:g}): the run costs up to "
                          f"{self.fidelity.substeps}x per step; a smaller dt "
                          f"(Fidelity.dt_factor) is cheaper", RuntimeWarning, stacklevel=3)

    def clear_unstable(self, k: int) -> None:
        """Let world k step again from its last good state (after `SimulationUnstable`)."""
        self.unstable[k] = False
        self.messages[k] = ""

    def raise_if_unstable(self, k: int = 0) -> None:
        if self.unstable[k]:
            raise SimulationUnstable(self.messages[k])

    # ------------------------------------------------------------------ control
    def set_head_command(self, world: int, worm: int, turn_rate: float, force: float,
                         vertical: float = 0.0) -> None:
        """Replace the scripted +-alpha and q of ``worm`` in ``world`` by a turning rate (rad/s)
        and force (uN); ``vertical`` (uN, + up) adds a force along z on the head vertex."""
        world = check_int("world", world, lo=0, hi=self.worlds - 1)
        worm = check_int("worm", worm, lo=0, hi=self.n_worms - 1)
        turn_rate = check_finite("turn_rate", turn_rate)
        force = check_finite("force", force)
        vertical = check_finite("vertical", vertical)
        drive = self.params.drive
        turn_limit = 100.0 * drive.alpha + 1e4
        if abs(turn_rate) > turn_limit:
            raise ValueError(f"turn_rate must be within +-{turn_limit:.4g} rad/s, got {turn_rate}")
        limit = 1e3 * max(drive.force, 1.0)
        if force < 0 or force > limit:
            raise ValueError(f"force must lie in [0, {limit:.4g}] uN, got {force}")
        if abs(vertical) > limit:
            raise ValueError(f"vertical must lie in [-{limit:.4g}, {limit:.4g}] uN, got {vertical}")
        S = self.state
        S.controlled[world, worm] = True
        S.command_turn[world, worm] = turn_rate
        S.command_force[world, worm] = force
        S.command_vertical[world, worm] = vertical

    def release_head_command(self, world: int, worm: int) -> None:
        world = check_int("world", world, lo=0, hi=self.worlds - 1)
        worm = check_int("worm", worm, lo=0, hi=self.n_worms - 1)
        S = self.state
        S.controlled[world, worm] = False
        S.command_turn[world, worm] = S.command_force[world, worm] = 0.0
        S.command_vertical[world, worm] = 0.0

    # ------------------------------------------------------------------ state access
    @property
    def worlds(self) -> int:
        return self.state.x.shape[0]

    def _current(self, field: np.ndarray) -> np.ndarray:
        """The current slot of a double-buffered field, (K, ...) fresh and C-contiguous."""
        K = self.worlds
        return np.ascontiguousarray(field[np.arange(K), self.state.parity])

    @property
    def positions(self) -> np.ndarray:
        """(K, N, n, 3) float64, mm: a fresh copy."""
        return self._current(self.state.x)

    @property
    def velocities(self) -> np.ndarray:
        return self._current(self.state.v)

    @property
    def times(self) -> np.ndarray:
        """(K,) seconds: steps times dt, counted from the last change of dt (`set_params`)."""
        return self.clock_time + (self.state.steps - self.clock_steps) * self.dt

    def _init_clock(self, K: int, header: dict | None = None) -> None:
        # The simulated time is steps * dt while dt is constant; `set_params` may change dt,
        # so each world keeps the step count and time of its last change (kept in checkpoints).
        clock = (header or {}).get("clock", {})
        self.clock_steps = np.asarray(clock.get("steps", np.zeros(K)), dtype=np.int64).copy()
        self.clock_time = np.asarray(clock.get("time", np.zeros(K)), dtype=np.float64).copy()
        if self.clock_steps.shape != (K,) or self.clock_time.shape != (K,):
            raise ValueError(f"clock: needs {K} step counts and times, got "
                             f"{self.clock_steps.shape} and {self.clock_time.shape}")

    # ------------------------------------------------------------------ changing the model
    def set_params(self, params: Params) -> None:
        """Every world goes on under ``params`` from its next step: a change of gait in mid-run
        (the drive's alpha, gamma and so the flip rate, q, D_R, D_F), and of dt and the material.

        Positions, velocities, twist, each worm's heading theta and turning sign, the head
        commands and the random streams carry over; the drive's constants (flip probability,
        noise amplitudes) are recomputed for the new dt, and the head-force magnitude Q of every
        worm becomes the new q (scaled by q_new / q_old when the OU force of eq. 21 is on, so
        that its fluctuation carries over). When anything but the drive changes, pair lists and
        accelerations are recomputed from the current state (`restart`), as at a start.
        `times` stays continuous across a change of dt. ``params`` must keep the worms' shape
        (length, radius and, after resampling, n_edges); a dt beyond the stability limit
        raises ValueError as at construction, and the batch is then left unchanged. Used for
        the slow-then-fast runs of Fig. 4E (`benchmarks.fig4_untangling`).
        """
        if not isinstance(params, Params):
            raise ValueError(f"params must be a wormenv.params.Params, got "
                             f"{type(params).__name__}")
        n_edges = self.n_vertices - 1
        if params.worm.n_edges != n_edges:
            params = params.replace(worm__n_edges=n_edges)   # as the constructor resamples
        old = self.params
        for name in ("length", "radius"):
            if getattr(params.worm, name) != getattr(old.worm, name):
                raise ValueError(f"params.worm.{name} must stay {getattr(old.worm, name)!r} "
                                 f"(the worms' shape), got {getattr(params.worm, name)!r}")
        consts, bound = model_consts(params, self.fidelity, self.scene, self.n_worms,
                                     self.n_vertices)       # raises before anything changes
        times = self.times
        S = self.state
        q_old, q_new = old.drive.force, params.drive.force
        if (old.drive.ou_rate > 0 or params.drive.ou_rate > 0) and q_old > 0:
            S.head_force[:] *= q_new / q_old
        else:
            S.head_force[:] = q_new
        self.clock_steps[:] = S.steps
        self.clock_time[:] = times
        self.params, self.consts, self.dt_bound = params, consts, bound
        self.dt = consts.dt
        self._warn_pieces()
        if (params.worm, params.dt, params.vertex_contact) != (old.worm, old.dt,
                                                               old.vertex_contact):
            for k in range(self.worlds):
                self.restart(k)

    def current(self, k: int, field: str) -> np.ndarray:
        """A writable view of world k's current slot of a double-buffered field of the record
        (``x``, ``v``, ``a``, ``twist_angle``, ...): for editing a state by hand; call
        `restart` after moving positions or twist so that pair lists and accelerations follow."""
        arr = getattr(self.state, field)
        if arr.ndim < 2 or arr.shape[1] != 2 or field in st.SINGLE_FIELDS:
            return arr[k]
        return arr[k, self.state.parity[k]]

    def restart(self, k: int = 0) -> None:
        """Recompute world k's pair lists and accelerations from its current positions and
        twist, as at a start (velocities kept)."""
        while not sp.start_world(self.state, self.work, self.consts, k):
            self._grow_pairs()

    def forces(self, k: int = 0) -> np.ndarray:
        """(N, n, 3) conservative forces (uN) at world k's current state (no noise, no drive)."""
        sp.world_energies(self.state, self.work, self.consts, k)
        return self.work.forces[k].copy()

    def world_positions(self, k: int) -> np.ndarray:
        return positions_of(self.state, k).copy()

    def head_state(self, k: int) -> dict:
        S = self.state
        return {"theta": S.head_theta[k].copy(), "sign": S.head_sign[k].copy(),
                "force": np.where(S.controlled[k], S.command_force[k], S.head_force[k]),
                "controlled": S.controlled[k].copy()}

    @property
    def active_terms(self) -> tuple:
        """Names of the terms this batch computes."""
        C, f = self.consts, self.fidelity
        terms = ["stretching", "bending"]
        if C.twist_on:
            terms.append("twist")
        if C.link_model != 0:
            terms.append(f"link_contact:{f.contact_model}")
        if C.vertex_on:
            terms.append("vertex_contact")
        if C.friction_on:
            terms.append("friction")
        terms += ["drag", "viscous"]
        if f.noise:
            terms.append("noise")
        terms.append("head_drive")
        if self.scene.kind == "dish":
            kind = {1: "", 2: ":projection", 3: ":projection-inelastic"}[C.wall_mode]
            if self.scene.has_floor:
                terms.append("floor" + kind)
            terms.append("wall" + kind)
        return tuple(terms)

    def energy(self, k: int = 0) -> dict:
        """Energies (nJ) of world k's current state by term, with ``kinetic`` and ``total``.

        ``total`` = elastic + contact + walls + kinetic: with noise and drive off it never rises.
        """
        C = self.consts
        slots = sp.world_energies(self.state, self.work, C, k)
        e = {"stretching": slots[0], "bending": slots[1]}
        if C.link_model != 0:
            e["link_contact"] = slots[2]
        if C.vertex_on:
            e["vertex_contact"] = slots[3]
        if C.wall_mode == 1:
            if C.floor_on:
                e["floor"] = slots[4]
            e["wall"] = slots[5]
        if C.twist_on:
            e["twist"] = slots[6]
        p = self.state.parity[k]
        e["kinetic"] = it.kinetic_energy(C.mass, self.state.v[k, p])
        if C.twist_on:
            e["twist_kinetic"] = 0.5 * C.twist_consts[0] * float(
                np.sum(self.state.twist_rate[k, p] ** 2))
        e["total"] = float(sum(e.values()))
        return {name: float(value) for name, value in e.items()}

    # ------------------------------------------------------------------ checkpoints
    def _header(self) -> dict:
        return {"kind": "batch", "params": self.params.to_dict(),
                "fidelity": self.fidelity.to_dict(), "scene": self.scene.to_dict(),
                "seeds": self.seeds, "ic": self.ic_names, "threads": self.threads,
                "rng": [r.bit_generator.state for r in self.rngs],
                "bit_generator": [type(r.bit_generator).__name__ for r in self.rngs],
                "clock": {"steps": self.clock_steps.tolist(), "time": self.clock_time.tolist()}}

    def save(self, path):
        """Write the state record (RNG states in the header) to ``path`` (``.npz`` appended as
        numpy does); returns the path written."""
        return st.save_record(path, self._header(), self.state)

    @classmethod
    def load(cls, path) -> "Batch":
        """A batch restored from `save`; it continues bit-identically. The file is checked as
        strictly as a fresh start (`wormenv.sim.state.load_record`): ValueError names the field."""
        header, state = st.load_record(path)
        return cls._restore(path, header, state)

    @classmethod
    def _restore(cls, path, header, state):
        try:
            params = Params.from_dict(header["params"])
            fidelity = Fidelity.from_dict(header["fidelity"])
            scene = bd.Scene.from_dict(header["scene"])
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"checkpoint {path}: header: {exc}") from None
        self = cls.__new__(cls)
        self.fidelity, self.params, self.scene = fidelity, params, scene
        self._base_params, self._scene_arg = params, scene
        K, _, N, n, _ = state.x.shape
        if params.worm.n_edges != n - 1:
            raise ValueError(f"checkpoint {path}: x: {n - 1} edges per worm, the header's "
                             f"params say {params.worm.n_edges}")
        self.n_worms, self.n_vertices = N, n
        self.consts, self.dt_bound = model_consts(params, fidelity, scene, N, n)
        self.dt = self.consts.dt
        _, _, n_normals = st.random_numbers_per_step(N, n, fidelity.noise, fidelity.twist)
        if state.normals.shape[2] != n_normals:
            raise ValueError(f"checkpoint {path}: normals: {state.normals.shape[2]} per step, "
                             f"the model draws {n_normals}")
        self.block = state.normals.shape[1]
        self.state = state
        self.work = st.allocate_work(K, N, n, self.consts.stiff_theta > 0.0)
        self.rngs = [st.generator_from_state(path, name, s)
                     for name, s in zip(header["bit_generator"], header["rng"])]
        self.seeds = list(header.get("seeds", [None] * K))
        self.ic_names = list(header.get("ic", [""] * K))
        self._ic_spec = None
        self.threads = header.get("threads")
        self.unstable = np.zeros(K, dtype=bool)
        self.messages = [""] * K
        try:
            self._init_clock(K, header)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"checkpoint {path}: header: {exc}") from None
        self._warned_substeps = self.pieces > 1
        return self

    def __repr__(self) -> str:
        if not hasattr(self, "state"):             # failed in construction
            return "Batch(<not constructed>)"
        return (f"Batch(worlds={self.worlds}, n_worms={self.n_worms}, "
                f"n_vertices={self.n_vertices}, dt={self.dt:.4g} s, scene={self.scene.kind!r}, "
                f"fidelity={self.fidelity.name!r})")
