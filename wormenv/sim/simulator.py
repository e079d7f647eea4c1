"""The Simulator: the rod model of sec. 2.2-2.3 composed from its kernels, stepped in time.

One step (see `wormenv.sim.integrator` for the scheme), all of it in one compiled loop over a
block of steps (`_run_block`), so that Python is entered once per block, not per step:

1. positions x' = x + dt v + dt^2 a / 2 (and the authors' projection onto the dish, if chosen);
2. forces at x': stretching and bending (exact gradients), dynamic twist with its frames
   transported in time, link-link contact over a Verlet pair list from the cell grid (rebuilt
   when the two largest displacements since the last rebuild exceed the skin), vertex
   contact, soft walls, force noise, the head drive;
3. the new velocity (and twist rate) from one implicit solve of drag + viscous term + friction;
4. a step in which a vertex would move more than ``MAX_STEP_FRACTION`` h or a velocity is not
   finite is taken again from the same state as ``Fidelity.substeps`` substeps; if that fails
   too, `SimulationUnstable` is raised with the last good state kept;
5. only then is the step committed (state, drive, noise pointer, time).

Randomness: one `numpy.random.Generator` per simulator. Each step consumes a fixed number of
normals and uniforms, drawn in blocks of ``block`` steps; a checkpoint stores the generator's
state with the unused rest of the block, so a restored run continues bit-identically whatever
the sizes of the ``step(n)`` calls.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from numba import njit

from wormenv._validate import check_finite, check_int, check_positive
from wormenv.errors import SimulationUnstable
from wormenv.params import Params, preset
from wormenv.sim import boundaries as bd
from wormenv.sim import contact as ct
from wormenv.sim import elastic as el
from wormenv.sim import grid as gr
from wormenv.sim import integrator as it
from wormenv.sim import twist as tw
from wormenv.sim.drive import (HeadDrive, advance_head_drive, head_direction, head_drive_forces,
                              head_vertical_forces)
from wormenv.sim.fidelity import Fidelity, as_fidelity
from wormenv.sim.friction import friction_pairs, twist_friction_torques
from wormenv.sim.trajectory import jsonable

# A vertex moving further than this fraction of the worm radius in one step is a blow-up: at the
# paper's speeds a head moves about 0.08 h per step.
MAX_STEP_FRACTION = 0.3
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
CHECKPOINT_VERSION = 1
ENERGY_TERMS = ("stretching", "bending", "link_contact", "vertex_contact", "floor", "wall",
                "twist")
_LINK_MODELS = {"none": 0, "paper": 1, "segment": 2}
_INTEGRATORS = {"implicit-cg": 0, "implicit-sweeps": 1, "implicit-lagged": 2}


def _optional(module: str):
    """An optional module (the initial conditions), or None when it is absent."""
    import importlib
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name == module:
            return None
        raise


def _load_ic(ic, params: Params, rng):
    """(positions, dish_radius, name) from an InitialCondition, a name, a path, an array or a
    generator: a callable ``ic(worm_params, rng)`` returning one of those (drawn from the
    simulator's own Generator, so the seed fixes the start too)."""
    initial = _optional("wormenv.sim.initial")
    if callable(ic) and not isinstance(ic, (str, np.ndarray)):
        ic = ic(params.worm, rng)
    if isinstance(ic, str):
        if initial is None:
            raise ValueError(f"ic={ic!r}: named initial conditions need wormenv.sim.initial")
        if ic.endswith(".mat"):
            ic = initial.load_mat(ic)
        else:
            ic = initial.named_initial_condition(ic, params.worm)
    dish_radius, name = None, "array"
    if hasattr(ic, "positions") and hasattr(ic, "dish_radius"):    # an InitialCondition
        dish_radius, name = ic.dish_radius, getattr(ic, "name", "")
        ic = ic.positions
    try:
        arr = np.asarray(ic)
    except Exception as exc:
        raise ValueError(f"ic must be an (N, n, 3) array or an InitialCondition: {exc}") from None
    if arr.dtype == object or not np.issubdtype(arr.dtype, np.number):
        raise ValueError(f"ic must be an (N, n, 3) array of numbers, got dtype {arr.dtype}")
    if arr.ndim != 3 or arr.shape[2] != 3 or arr.shape[0] < 1 or arr.shape[1] < 3:
        raise ValueError(f"ic must have shape (N, n, 3) with n >= 3, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError("ic contains NaN or inf")
    return np.array(arr, dtype=np.float64), dish_radius, name


class Simulator:
    """Active worms as discrete elastic rods (docs/sim_api.md)."""

    def __init__(self, params: Params, ic, scene="dish", fidelity="paper", seed=None):
        if not isinstance(params, Params):
            raise ValueError(f"params must be a wormenv.params.Params, got {type(params).__name__}")
        self.fidelity: Fidelity = as_fidelity(fidelity)
        if isinstance(seed, np.random.Generator):
            self.rng = seed
            self.seed = None
        elif seed is None or (isinstance(seed, (int, np.integer)) and not isinstance(seed, bool)):
            if seed is not None and seed < 0:
                raise ValueError(f"seed must be a non-negative integer, got {seed}")
            self.seed = None if seed is None else int(seed)
            self.rng = np.random.default_rng(self.seed)
        else:
            raise ValueError(f"seed must be an int, a numpy Generator or None, got {seed!r}")

        positions, dish_radius, self.ic_name = _load_ic(ic, params, self.rng)
        n_edges = positions.shape[1] - 1
        if self.fidelity.n_edges is not None and self.fidelity.n_edges != n_edges:
            from wormenv.sim.initial import resample
            positions = resample(positions, self.fidelity.n_edges)
            n_edges = self.fidelity.n_edges
        if n_edges != params.worm.n_edges:
            params = params.replace(worm__n_edges=n_edges)
        self.params = params
        self.scene = bd.as_scene(scene, dish_radius)
        self._setup(positions)
        self._x = positions
        self._check_initial()
        self._v = np.zeros_like(positions)
        self._a = np.zeros_like(positions)
        self._time = 0.0
        self._steps = 0
        self.drive = HeadDrive(params.drive, self.n_worms, self.dt, self.rng,
                               noise=self.fidelity.noise, theta0=self._head_angles(positions))
        self._init_twist()
        self._draw_block()
        self._rebuild_pairs(self._x)
        self._a = self._initial_acceleration()

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_preset(cls, preset_name: str = "paper-slow", ic="8_worms", gamma=None, seed=0,
                    fidelity="paper", scene="dish", **param_changes) -> "Simulator":
        """A simulator from a preset name, an initial condition (name, path, array) and options.

        ``gamma`` sets the chirality number; other ``param_changes`` go to `Params.replace`
        (``dt=...``, ``worm__friction=...``, ``drive__alpha=...``).
        """
        if gamma is not None:
            param_changes["drive__gamma"] = gamma
        params = preset(preset_name, **param_changes)
        return cls(params, ic, scene=scene, fidelity=fidelity, seed=seed)

    def _setup(self, positions):
        """Constants of the composed model: which terms, their stiffnesses, the dt bound."""
        p, f, worm = self.params, self.fidelity, self.params.worm
        self.n_worms, self.n_vertices = positions.shape[0], positions.shape[1]
        self.rest_length = worm.edge_length
        self.dt = p.dt * f.dt_factor
        self.twist_on = bool(f.twist)
        self.link_model = f.contact_model
        self.bend_model = 1 if f.bending == "turning-angle" else 0
        self.whole_end_force = f.end_force == "whole" and self.link_model == "paper"
        vc = p.vertex_contact if f.vertex_contact is None else f.vertex_contact
        self.vertex_contact_on = bool(vc)
        self.friction_on = bool(f.friction and worm.friction > 0 and self.link_model != "none")
        s = self.scene
        self.wall_stiffness = (s.wall_stiffness if s.wall_stiffness is not None
                               else WALL_STIFFNESS_FACTOR * worm.stretching_stiffness
                               / self.rest_length)
        self.soft_walls = s.walls == "soft"
        wall_k = self.wall_stiffness if (s.kind == "dish" and self.soft_walls) else 0.0
        self.dt_bound = it.stability_bound(worm, wall_k, self.vertex_contact_on,
                                           contact_model=self.link_model)
        check_positive("dt", self.dt)
        if self.dt > self.dt_bound:
            raise ValueError(f"dt = {self.dt:.4g} s exceeds the stability bound "
                             f"{self.dt_bound:.4g} s of the explicit position update "
                             f"(stretching EA/l0, {self.link_model} contact K, wall stiffness);"
                             f" use dt <= {self.dt_bound:.4g} (Fidelity.dt_factor)")
        self._box = np.zeros(3)
        self._images = np.zeros((0, 2), dtype=np.int64)
        if s.kind == "periodic":
            # images one box away must cover every contact: a side at least a worm plus two
            # contact ranges (with skin and a link) long
            reach = worm.length + 2.0 * (2.0 * worm.link_contact_radius + SKIN_FRACTION
                                         * worm.radius + self.rest_length)
            if (self.link_model != "none" or self.vertex_contact_on) and min(s.box) < reach:
                raise ValueError(f"box sides must be at least {reach:.4g} mm (a worm plus two "
                                 f"contact ranges) for contact through the faces, got {s.box}")
            self._box = np.array(s.box, dtype=np.float64)
        self.dissipation = it.Dissipation(worm, self.n_vertices, self.rest_length, self.dt)
        # the retry of a failed step in substeps (see _run_block)
        self.sub_dissipation = it.Dissipation(worm, self.n_vertices, self.rest_length,
                                              self.dt / f.substeps)
        self._sub_friction_scale = 0.5 * (self.dt / f.substeps) * worm.friction * worm.area
        self.substepped = 0
        self.solver = it.VelocitySolver(self.dissipation, self.n_worms, self.n_vertices,
                                        f.integrator, f.solver_tol, f.sweeps, f.max_iter,
                                        worm.friction * worm.area)
        self.noise_amplitude = (np.sqrt(2.0 * worm.force_noise
                                        * it.vertex_lengths(self.n_vertices, self.rest_length)
                                        / self.dt) if f.noise else None)
        self._noise_amp = (self.noise_amplitude if f.noise else np.zeros(self.n_vertices))
        self.K = worm.contact_stiffness
        self.h_link = worm.link_contact_radius
        self.h_vertex = worm.vertex_contact_radius
        self.skin = SKIN_FRACTION * worm.radius
        # Links of one worm closer than 2 h_eff in arc length are not in contact (sec. 2.2.1).
        # Midpoints of links i, i + 2 are 2 l0 apart, so the paper model skips |i - j| <= 1;
        # the closest points of links i, i + m of a straight worm are (m - 1) l0 apart, so the
        # segment model must skip |i - j| <= ceil(2 h_eff / l0) or a straight worm repels itself.
        self.link_exclude = (max(1, int(math.ceil(2.0 * self.h_link / self.rest_length - 1e-9)))
                             if self.link_model == "segment" else 1)
        # random numbers per step: force noise (N n 3), the drive's normals (5 N), twist noise
        # (N (n - 1)) when twist is on
        self._n_force_normals = self.n_worms * self.n_vertices * 3 if f.noise else 0
        self._n_twist_normals = self.n_worms * (self.n_vertices - 1) if (f.noise and f.twist) else 0
        self._n_normals = self._n_force_normals + 5 * self.n_worms + self._n_twist_normals
        self._block = max(1, min(1000, 400_000 // max(self._n_normals, 1)))
        shape = (self.n_worms, self.n_vertices, 3)
        self._x_new = np.zeros(shape)
        self._v_new = np.zeros(shape)
        self._a_new = np.zeros(shape)
        self._forces = np.zeros(shape)
        self._energy_out = np.zeros(len(ENERGY_TERMS))
        self._x_ref = np.zeros(shape)
        # dynamic twist (eq. 6b): per-edge angle, rate, its acceleration, frames; constants
        ne = self.n_vertices - 1
        self._tw_state = None
        self._tw_scratch = (np.zeros((self.n_worms, ne)), np.zeros(ne), np.zeros(ne),
                            np.zeros(ne))
        self._tw_const = np.array([
            worm.density * worm.polar_moment * self.rest_length,            # inertia rho J l0
            worm.skin_drag * worm.polar_moment * self.rest_length,          # drag gamma_d J l0
            worm.viscosity * worm.polar_moment / self.rest_length,          # eta J / l0
            worm.twisting_stiffness,                                        # mu_b J
            math.sqrt(2.0 * worm.twist_noise * self.rest_length / self.dt) if f.noise else 0.0,
            worm.friction * worm.polar_moment if self.friction_on else 0.0,  # zeta_tw J
        ])

    def _init_twist(self):
        """Untwisted worms at rest: theta = omega = 0, frames with zero reference twist."""
        N, ne = self.n_worms, self.n_vertices - 1
        tangent, director = tw.initial_reference_frame(self._x)
        self._tw_state = [np.zeros((N, ne)) for _ in range(6)] + [
            tangent, director, np.zeros((N, ne - 1)), tangent.copy(), director.copy(),
            np.zeros((N, ne - 1))]

    def _head_angles(self, x):
        """The drive starts along each head's horizontal tangent (random if it is vertical)."""
        t = x[:, -1, :2] - x[:, -2, :2]
        angles = np.arctan2(t[:, 1], t[:, 0])
        flat = np.hypot(t[:, 0], t[:, 1]) < 1e-9
        if np.any(flat):
            angles[flat] = self.rng.uniform(0.0, 2.0 * np.pi, int(flat.sum()))
        return angles

    def _check_initial(self):
        x, worm = self._x, self.params.worm
        bd.check_inside(x, self.scene, worm.radius, "ic")
        if self.scene.has_floor and float(x[..., 2].min()) < 0.0:
            raise ValueError(f"ic: a vertex lies below the dish floor (z = "
                             f"{float(x[..., 2].min()):.3f} mm < 0)")
        edges = np.linalg.norm(np.diff(x, axis=1), axis=-1)
        if edges.min() < 0.2 * self.rest_length or edges.max() > 3.0 * self.rest_length:
            raise ValueError(f"ic: edge lengths must lie within [0.2, 3] rest lengths "
                             f"({self.rest_length:.4g} mm), got [{edges.min():.4g}, "
                             f"{edges.max():.4g}] mm")
        if True:
            limit = MIN_INITIAL_SEPARATION * worm.radius
            pairs = gr.link_pairs(x, limit, 0.0)
            if pairs.shape[0]:
                mid = 0.5 * (x[:, 1:] + x[:, :-1])
                d = np.linalg.norm(mid[pairs[:, 0], pairs[:, 1]] - mid[pairs[:, 2], pairs[:, 3]],
                                   axis=-1)
                i = int(np.argmin(d))
                a, b = pairs[i, 0], pairs[i, 2]
                raise ValueError(f"ic: worms {a} and {b} overlap (link midpoints "
                                 f"{d[i]:.3f} mm apart, below {limit:.3f} mm = "
                                 f"{MIN_INITIAL_SEPARATION:g} h): beyond the contact range")
        if self.link_model == "segment":
            # the distance the segment model acts on, with its own exclusions along one worm
            limit = MIN_INITIAL_SEGMENT_GAP * worm.radius
            longest = float(edges.max())
            pairs = gr.link_pairs(x, limit + longest, 0.0, self.link_exclude)
            if pairs.shape[0]:
                gaps = _segment_gaps(x, pairs, 2.0 * self.h_link)
                i = int(np.argmin(gaps))
                if gaps[i] < limit:
                    a, b = pairs[i, 0], pairs[i, 2]
                    p = 1.0 - gaps[i] / (2.0 * self.h_link)
                    raise ValueError(
                        f"ic: worms {a} and {b} overlap under segment contact (closest points "
                        f"{gaps[i]:.3f} mm apart, below {limit:.3f} mm = "
                        f"{MIN_INITIAL_SEGMENT_GAP:g} h; overlap p = {p:.2f}): the contact would "
                        f"throw them apart; relax it first with "
                        f"wormenv.sim.initial.relax_overlaps or use contact_model='paper'")

    # ------------------------------------------------------------------ random numbers
    def _draw_block(self):
        nf = self._n_force_normals
        if self.fidelity.noise_distribution == "uniform" and nf:
            # uniform on [-sqrt 3, sqrt 3]: mean 0, variance 1, five times cheaper to draw
            self._normals = np.empty((self._block, self._n_normals))
            u = self.rng.random((self._block, nf))
            self._normals[:, :nf] = (2.0 * u - 1.0) * math.sqrt(3.0)
            self._normals[:, nf:] = self.rng.standard_normal((self._block, self._n_normals - nf))
        else:
            self._normals = self.rng.standard_normal((self._block, self._n_normals))
        self._uniforms = self.rng.random((self._block, self.n_worms))
        self._cursor = 0

    def _noise_views(self):
        """This step's random numbers: force noise, drive normals, flip uniforms."""
        if self._cursor >= self._block:
            self._draw_block()
        row = self._normals[self._cursor]
        nf, N = self._n_force_normals, self.n_worms
        force = row[:nf].reshape(N, self.n_vertices, 3) if nf else None
        drive = row[nf:].reshape(5, N)
        return force, drive, self._uniforms[self._cursor]

    # ------------------------------------------------------------------ pair lists
    def _rebuild_pairs(self, x):
        """Verlet pair lists at ``x``: every pair within the contact range plus the skin.

        In a periodic box ``x`` is first wrapped (whole worms) and the image table rebuilt.
        """
        longest = float(np.linalg.norm(np.diff(x, axis=1), axis=-1).max())
        cutoff = gr.link_cutoff(self.h_link, longest, self.link_model, self.skin) \
            if self.link_model != "none" else 0.0
        xs = x
        periodic = self.scene.kind == "periodic"
        if periodic:
            _wrap_worms(x, self._box)
            self._images = _image_table(x, self._box,
                                        max(cutoff, 2.0 * self.h_vertex + self.skin))
            xs = _extend(x, self._images, self._box)
        self._x_ref[:] = x
        if self.link_model == "none":
            self._link_pairs = np.zeros((0, 4), dtype=np.int64)
        else:
            self._link_pairs = gr.link_pairs(xs, cutoff, 0.0, self.link_exclude)
            if periodic:
                self._link_pairs = _keep_physical_pairs(self._link_pairs, self._images,
                                                        self.n_worms)
        if self.vertex_contact_on:
            self._vertex_pairs = gr.vertex_pairs(xs, 2.0 * self.h_vertex + self.skin, 0.0)
            if periodic:
                self._vertex_pairs = _keep_physical_pairs(self._vertex_pairs, self._images,
                                                          self.n_worms)
        else:
            self._vertex_pairs = np.zeros((0, 4), dtype=np.int64)

    # ------------------------------------------------------------------ forces
    def _compute_forces(self, x, forces, force_noise) -> dict:
        """All forces at ``x`` into ``forces`` (zeroed here); returns the energies by term."""
        forces.fill(0.0)
        worm, e = self.params.worm, {}
        e["stretching"] = el.stretching_forces(x, self.rest_length, worm.stretching_stiffness,
                                               forces)
        e["bending"] = (el.turning_angle_bending_forces(x, worm.bending_stiffness, forces)
                        if self.bend_model == 1 else
                        el.bending_forces(x, self.rest_length, worm.bending_stiffness, forces))
        if self.link_model != "none" or self.vertex_contact_on:
            out = np.zeros(len(ENERGY_TERMS))
            _contact_at(x, forces, out, self.K, worm.contact_stiffening, self.h_link,
                        self.h_vertex, _LINK_MODELS[self.link_model], self.vertex_contact_on,
                        self._link_pairs, self._vertex_pairs, self._images, self._box,
                        self.whole_end_force)
            if self.link_model != "none":
                e["link_contact"] = float(out[2])
            if self.vertex_contact_on:
                e["vertex_contact"] = float(out[3])
        if self.scene.kind == "dish" and self.soft_walls:
            if self.scene.has_floor:
                e["floor"] = bd.floor_forces(x, worm.radius, self.wall_stiffness, forces)
            e["wall"] = bd.wall_forces(x, self.scene.dish_radius, self.wall_stiffness, forces)
        if self.twist_on and self._tw_state is not None:
            theta, ref_twist = self._tw_state[0], self._tw_state[8]
            e["twist"] = tw.twist_forces(x, theta, ref_twist, self.rest_length,
                                         worm.twisting_stiffness, forces,
                                         np.zeros_like(theta))
        if force_noise is not None:
            it.add_force_noise(self.noise_amplitude, force_noise, forces)
        return e

    def _initial_acceleration(self):
        """a_0 = M^{-1} F(x_0) and the twist's I^{-1} tau(x_0, theta_0), for a start at rest."""
        self._compute_forces(self._x, self._forces, None)
        a = np.zeros_like(self._x)
        a[:] = self._forces / self.dissipation.mass[None, :, None]
        if self.twist_on:
            torques = np.zeros_like(self._tw_state[0])
            tw.twist_forces(self._x, self._tw_state[0], self._tw_state[8], self.rest_length,
                            self.params.worm.twisting_stiffness, np.zeros_like(self._x), torques)
            self._tw_state[2][:] = torques / self._tw_const[0]
        return a

    # ------------------------------------------------------------------ stepping
    def step(self, n: int = 1) -> None:
        """Advance ``n`` steps; raises SimulationUnstable (state at the last good step)."""
        n = check_int("n", n, lo=0)
        while n > 0:
            if self._cursor >= self._block:
                self._draw_block()
            k = min(n, self._block - self._cursor)
            done, status = self._run(k)
            n -= done
            if status:
                what = ("a vertex would move more than "
                        f"{MAX_STEP_FRACTION} h = {MAX_STEP_FRACTION * self.params.worm.radius:.3g}"
                        " mm in one step" if status == 1 else "the velocity became non-finite")
                raise SimulationUnstable(f"at t = {self._time:.6g} s (step {self._steps}) {what}; "
                                         f"state left at the last good step")

    def _run(self, n_steps: int):
        """Up to ``n_steps`` steps in one compiled call; returns (steps done, status)."""
        p, worm, d, dr = self.params, self.params.worm, self.dissipation, self.drive
        ds = self.sub_dissipation
        s = self.scene
        wall_mode = 0 if s.kind != "dish" else (1 if self.soft_walls else 2)
        out = _run_block(
            n_steps, self._x, self._v, self._a, self._x_new, self._v_new, self._a_new,
            self._forces, self._energy_out,
            d.mass, d.c_prime, d.inv_denom, d.diag, d.off, self.solver.rhs, self.solver.work,
            self.solver.pdiag, self.solver.scratch,
            self.dt, self.rest_length, worm.stretching_stiffness, worm.bending_stiffness,
            self.K, worm.contact_stiffening, self.h_link, self.h_vertex, worm.radius,
            _LINK_MODELS[self.link_model], self.vertex_contact_on, self._link_pairs,
            self._vertex_pairs, self._x_ref, self.skin, self.link_exclude,
            wall_mode, s.has_floor, s.dish_radius if s.dish_radius is not None else 0.0,
            self.wall_stiffness,
            self._noise_amp, self._normals, self._uniforms, self._cursor, self._n_force_normals,
            dr.theta, dr.sign, dr.force, dr.controlled, dr.command_turn, dr.command_force,
            dr.command_vertical,
            p.drive.alpha, dr.rotation_amplitude, dr.flip_prob, p.drive.force, dr.ou_decay,
            dr.ou_amplitude, dr.force_noise_amplitude,
            self.friction_on, _INTEGRATORS[self.fidelity.integrator], self.solver.tol,
            self.fidelity.max_iter, self.fidelity.sweeps, self.solver.scale,
            MAX_STEP_FRACTION * worm.radius,
            self.twist_on, tuple(self._tw_state), self._tw_scratch, self._tw_const,
            self._n_twist_normals, self.fidelity.substeps, ds.c_prime, ds.inv_denom, ds.diag,
            ds.off, self._sub_friction_scale, self._images, self._box, self.bend_model,
            self.whole_end_force)
        (done, status, self._cursor, self._x, self._v, self._a, self._x_new,
         self._v_new, self._a_new, self._link_pairs, self._vertex_pairs,
         self.solver.last_iterations, tw_state, retried, self._images) = out
        self._tw_state = list(tw_state)
        self.substepped += retried
        self._steps += done
        self._time = self._steps * self.dt
        return done, status

    def run(self, t: float, record_every: float | None = None, progress: bool = False,
            every_steps: int | None = None):
        """Run for ``t`` seconds and return the `Trajectory` of the frames recorded.

        Frames are taken every ``record_every`` seconds (rounded to whole steps) or every
        ``every_steps`` steps; with neither, about 200 frames evenly over the run. The first
        frame is the state before the run, the last one the state at its end.
        """
        from wormenv.sim.trajectory import Trajectory
        t = check_positive("t", t)
        n_steps = max(1, int(round(t / self.dt)))
        if every_steps is not None:
            every = check_int("every_steps", every_steps, lo=1)
        elif record_every is not None:
            every = max(1, int(round(check_positive("record_every", record_every) / self.dt)))
        else:
            every = max(1, n_steps // 200)
        marks = list(range(0, n_steps, every)) + [n_steps]
        n_frames = len(marks)
        pos = np.empty((n_frames, self.n_worms, self.n_vertices, 3))
        times = np.empty(n_frames)
        heads = {k: np.empty((n_frames, self.n_worms)) for k in ("theta", "sign", "force")}
        heads["controlled"] = np.empty((n_frames, self.n_worms), dtype=bool)
        bar = None
        if progress:
            from tqdm import tqdm
            bar = tqdm(total=n_steps, unit="step", desc="simulate")

        def record(i):
            pos[i] = self._x
            times[i] = self._time
            for k, v in self.head_state.items():
                heads[k][i] = v

        record(0)
        done = 0
        try:
            for i, mark in enumerate(marks[1:], start=1):
                self.step(mark - done)
                if bar is not None:
                    bar.update(mark - done)
                done = mark
                record(i)
        except SimulationUnstable:
            if bar is not None:
                bar.close()
            raise
        if bar is not None:
            bar.close()
        return Trajectory(times, pos, heads, self._meta())

    def _meta(self) -> dict:
        return {"dish_radius": self.scene.dish_radius, "dt": self.dt, "seed": self.seed,
                "params": self.params.to_dict(), "fidelity": self.fidelity.to_dict(),
                "scene": self.scene.to_dict(), "ic": self.ic_name,
                "active_terms": list(self.active_terms)}

    # ------------------------------------------------------------------ state access
    @property
    def positions(self) -> np.ndarray:
        return self._x.copy()

    @property
    def velocities(self) -> np.ndarray:
        return self._v.copy()

    @property
    def time(self) -> float:
        return float(self._time)

    @property
    def steps(self) -> int:
        return self._steps

    @property
    def head_direction(self) -> np.ndarray:
        return head_direction(self.drive.theta)

    @property
    def head_state(self) -> dict:
        d = self.drive
        return {"theta": d.theta.copy(), "sign": d.sign.copy(),
                "force": np.where(d.controlled, d.command_force, d.force),
                "controlled": d.controlled.copy()}

    def set_head_command(self, worm: int, turn_rate: float, force: float,
                         vertical: float = 0.0) -> None:
        """Replace the scripted +-alpha and q of ``worm`` by a turning rate (rad/s) and force (uN).

        ``force`` acts along the horizontal heading n_theta as q does; ``vertical`` (uN, + up)
        adds a force along z on the head vertex (not in eq. 11: a control input).
        """
        worm = check_int("worm", worm, lo=0, hi=self.n_worms - 1)
        turn_rate = check_finite("turn_rate", turn_rate)
        force = check_finite("force", force)
        vertical = check_finite("vertical", vertical)
        if abs(turn_rate) > 100.0 * self.params.drive.alpha + 1e4:
            raise ValueError(f"turn_rate must be within +-{100 * self.params.drive.alpha + 1e4:.4g}"
                             f" rad/s, got {turn_rate}")
        if force < 0 or force > 1e3 * max(self.params.drive.force, 1.0):
            raise ValueError(f"force must lie in [0, {1e3 * max(self.params.drive.force, 1.0):.4g}]"
                             f" uN, got {force}")
        limit = 1e3 * max(self.params.drive.force, 1.0)
        if abs(vertical) > limit:
            raise ValueError(f"vertical must lie in [-{limit:.4g}, {limit:.4g}] uN, got {vertical}")
        self.drive.set_command(worm, turn_rate, force, vertical)

    def release_head_command(self, worm: int) -> None:
        worm = check_int("worm", worm, lo=0, hi=self.n_worms - 1)
        self.drive.release(worm)

    @property
    def active_terms(self) -> tuple:
        terms = []
        terms += ["stretching", "bending"]
        if self.twist_on:
            terms.append("twist")
        if self.link_model != "none":
            terms.append(f"link_contact:{self.link_model}")
        if self.vertex_contact_on:
            terms.append("vertex_contact")
        if self.friction_on:
            terms.append("friction")
        terms += ["drag", "viscous"]
        if self.fidelity.noise:
            terms.append("noise")
        terms.append("head_drive")
        if self.scene.kind == "dish":
            kind = "" if self.soft_walls else ":projection"
            if self.scene.has_floor:
                terms.append("floor" + kind)
            terms.append("wall" + kind)
        return tuple(terms)

    def energy(self) -> dict:
        """Energies (nJ) of the current state by term, with ``kinetic`` and ``total``.

        ``total`` = elastic + contact + walls + kinetic: with noise and drive off it never rises.
        """
        scratch = np.zeros_like(self._x)
        e = self._compute_forces(self._x, scratch, None)
        e["kinetic"] = it.kinetic_energy(self.dissipation.mass, self._v)
        if self.twist_on:
            e["twist_kinetic"] = 0.5 * self._tw_const[0] * float(np.sum(self._tw_state[1] ** 2))
        e["total"] = float(sum(e.values()))
        return {k: float(v) for k, v in e.items()}

    # ------------------------------------------------------------------ checkpoints
    def save(self, path) -> Path:
        """Write the whole state (RNG and pre-drawn noise included) to an ``.npz``."""
        path = Path(path)
        header = {"version": CHECKPOINT_VERSION, "params": self.params.to_dict(),
                  "fidelity": self.fidelity.to_dict(), "scene": self.scene.to_dict(),
                  "seed": self.seed, "ic": self.ic_name, "time": self._time,
                  "steps": self._steps, "cursor": self._cursor, "substepped": self.substepped,
                  "rng": self.rng.bit_generator.state,
                  "bit_generator": type(self.rng.bit_generator).__name__}
        d = self.drive.state()
        np.savez(path, header=json.dumps(jsonable(header)), x=self._x, v=self._v, a=self._a,
                 normals=self._normals, uniforms=self._uniforms, link_pairs=self._link_pairs,
                 x_ref=self._x_ref, images=self._images, **{f"twist_{i}": a for i, a in enumerate(self._tw_state)},
                 vertex_pairs=self._vertex_pairs, **{f"drive_{k}": v for k, v in d.items()})
        return path

    @classmethod
    def load(cls, path) -> "Simulator":
        """A simulator restored from `save`; it continues bit-identically."""
        path = Path(path)
        if not path.is_file():
            raise ValueError(f"path {path} does not exist")
        with np.load(path, allow_pickle=False) as data:
            header = json.loads(str(data["header"]))
            arrays = {k: data[k] for k in data.files if k != "header"}
        if header.get("version") != CHECKPOINT_VERSION:
            raise ValueError(f"path {path}: checkpoint version {header.get('version')} is not "
                             f"{CHECKPOINT_VERSION}")
        params = Params.from_dict(header["params"])
        fidelity = Fidelity.from_dict(header["fidelity"])
        scene = bd.Scene.from_dict(header["scene"])
        bitgen = getattr(np.random, header["bit_generator"])()
        bitgen.state = header["rng"]
        sim = cls.__new__(cls)
        sim.fidelity, sim.params, sim.scene = fidelity, params, scene
        sim.rng, sim.seed, sim.ic_name = np.random.Generator(bitgen), header["seed"], header["ic"]
        sim._setup(arrays["x"])
        sim._x, sim._v, sim._a = (np.ascontiguousarray(arrays[k]) for k in ("x", "v", "a"))
        sim._time, sim._steps = float(header["time"]), int(header["steps"])
        sim.drive = HeadDrive(params.drive, sim.n_worms, sim.dt, np.random.default_rng(0),
                              noise=fidelity.noise, theta0=arrays["drive_theta"])
        sim.drive.load_state({k[6:]: v for k, v in arrays.items() if k.startswith("drive_")})
        sim._normals, sim._uniforms = arrays["normals"], arrays["uniforms"]
        sim._cursor = int(header["cursor"])
        sim.substepped = int(header.get("substepped", 0))
        sim._x_ref = np.ascontiguousarray(arrays["x_ref"])
        sim._images = np.ascontiguousarray(arrays["images"], dtype=np.int64)
        sim._tw_state = [np.ascontiguousarray(arrays[f"twist_{i}"]) for i in range(12)]
        sim._link_pairs = np.ascontiguousarray(arrays["link_pairs"], dtype=np.int64)
        sim._vertex_pairs = np.ascontiguousarray(arrays["vertex_pairs"], dtype=np.int64)
        return sim

    def __repr__(self) -> str:
        if not hasattr(self, "_time"):          # failed in construction
            return "Simulator(<not constructed>)"
        return (f"Simulator(n_worms={self.n_worms}, n_vertices={self.n_vertices}, "
                f"t={self._time:.4g} s, dt={self.dt:.4g} s, scene={self.scene.kind!r}, "
                f"fidelity={self.fidelity.name!r}, terms={self.active_terms})")


# --- the compiled stepping loop -----------------------------------------------------------------
@njit(cache=True)
def _longest_edge(x):
    worst = 0.0
    for w in range(x.shape[0]):
        for k in range(x.shape[1] - 1):
            d2 = 0.0
            for c in range(3):
                d = x[w, k + 1, c] - x[w, k, c]
                d2 += d * d
            worst = max(worst, d2)
    return math.sqrt(worst)


@njit(cache=True)
def _segment_gaps(x, pairs, two_h):
    """Closest-point distance of each listed link pair (mm); inf for links of one worm that the
    segment model skips (near ends within 2 h_eff along the worm)."""
    out = np.empty(pairs.shape[0])
    for q in range(pairs.shape[0]):
        wa, i, wb, j = pairs[q, 0], pairs[q, 1], pairs[q, 2], pairs[q, 3]
        if wa == wb and ct._arc_gap(x, wa, i, j) <= two_h:
            out[q] = np.inf
            continue
        q0 = x[wa, i, 0] - x[wb, j, 0]
        q1 = x[wa, i, 1] - x[wb, j, 1]
        q2 = x[wa, i, 2] - x[wb, j, 2]
        d10 = x[wa, i + 1, 0] - x[wa, i, 0]
        d11 = x[wa, i + 1, 1] - x[wa, i, 1]
        d12 = x[wa, i + 1, 2] - x[wa, i, 2]
        d20 = x[wb, j + 1, 0] - x[wb, j, 0]
        d21 = x[wb, j + 1, 1] - x[wb, j, 1]
        d22 = x[wb, j + 1, 2] - x[wb, j, 2]
        s, t = ct.closest_parameters(q0, q1, q2, d10, d11, d12, d20, d21, d22)
        r0 = q0 + s * d10 - t * d20
        r1 = q1 + s * d11 - t * d21
        r2 = q2 + s * d12 - t * d22
        out[q] = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    return out


@njit(cache=True)
def _two_largest_moves(x, y):
    """The sum of the two largest vertex displacements from ``y`` to ``x``: no distance between
    two vertices (or two link midpoints, or two segments) can have shrunk by more."""
    first = 0.0
    second = 0.0
    for w in range(x.shape[0]):
        for k in range(x.shape[1]):
            d2 = ((x[w, k, 0] - y[w, k, 0]) ** 2 + (x[w, k, 1] - y[w, k, 1]) ** 2
                  + (x[w, k, 2] - y[w, k, 2]) ** 2)
            if d2 > first:
                second = first
                first = d2
            elif d2 > second:
                second = d2
    return math.sqrt(first) + math.sqrt(second)


# --- periodic box: contact with the images of the worms ------------------------------------------
# A periodic scene keeps every worm's centre of mass in the box [0, L)^3 (whole worms are moved
# by lattice vectors when the pair lists are rebuilt) and lists, for each worm, the images
# w + s L (s in {-1, 0, 1}^3 minus 0, numbered 0..26 with 13 the identity) that reach within the
# contact cutoff of the originals. The contact kernels then run unchanged on the originals
# followed by their images; each physical pair is kept once (original of lower index first,
# a worm against its own image only for s > 0) and forces on images go to their originals.
@njit(cache=True)
def _wrap_worms(x, box):
    for w in range(x.shape[0]):
        for c in range(3):
            com = 0.0
            for k in range(x.shape[1]):
                com += x[w, k, c]
            shift = math.floor(com / x.shape[1] / box[c]) * box[c]
            if shift != 0.0:
                for k in range(x.shape[1]):
                    x[w, k, c] -= shift


@njit(cache=True)
def _image_table(x, box, cutoff):
    """(G, 2) int64 [owner, shift id] of the images within ``cutoff`` of the originals' extent."""
    n_worms = x.shape[0]
    lo = np.empty((n_worms, 3))
    hi = np.empty((n_worms, 3))
    all_lo = np.full(3, np.inf)
    all_hi = np.full(3, -np.inf)
    for w in range(n_worms):
        for c in range(3):
            lo[w, c] = x[w, :, c].min()
            hi[w, c] = x[w, :, c].max()
            all_lo[c] = min(all_lo[c], lo[w, c])
            all_hi[c] = max(all_hi[c], hi[w, c])
    out = np.empty((26 * n_worms, 2), dtype=np.int64)
    count = 0
    for w in range(n_worms):
        for sid in range(27):
            if sid == 13:
                continue
            near = True
            for c in range(3):
                sc = (sid // (9 if c == 0 else (3 if c == 1 else 1))) % 3 - 1
                if lo[w, c] + sc * box[c] > all_hi[c] + cutoff or \
                        hi[w, c] + sc * box[c] < all_lo[c] - cutoff:
                    near = False
            if near:
                out[count, 0] = w
                out[count, 1] = sid
                count += 1
    return out[:count].copy()


@njit(cache=True)
def _extend(x, images, box):
    """The originals followed by their images, (N + G, n, 3)."""
    n_worms, n = x.shape[0], x.shape[1]
    ext = np.empty((n_worms + images.shape[0], n, 3))
    ext[:n_worms] = x
    for g in range(images.shape[0]):
        w, sid = images[g, 0], images[g, 1]
        s0 = (sid // 9) % 3 - 1
        s1 = (sid // 3) % 3 - 1
        s2 = sid % 3 - 1
        for k in range(n):
            ext[n_worms + g, k, 0] = x[w, k, 0] + s0 * box[0]
            ext[n_worms + g, k, 1] = x[w, k, 1] + s1 * box[1]
            ext[n_worms + g, k, 2] = x[w, k, 2] + s2 * box[2]
    return ext


@njit(cache=True)
def _keep_physical_pairs(pairs, images, n_worms):
    """Each physical pair once: original-original, or original a with an image of b >= a (an
    image of a itself only for shift ids > 13); image-image pairs dropped."""
    keep = np.zeros(pairs.shape[0], dtype=np.bool_)
    for q in range(pairs.shape[0]):
        a, b = pairs[q, 0], pairs[q, 2]
        if a >= n_worms:
            continue
        if b < n_worms:
            keep[q] = True
        else:
            owner, sid = images[b - n_worms, 0], images[b - n_worms, 1]
            keep[q] = owner > a or (owner == a and sid > 13)
    return pairs[keep].copy()


@njit(cache=True)
def _fold_images(ext_forces, images, forces):
    n_worms = forces.shape[0]
    forces += ext_forces[:n_worms]
    for g in range(images.shape[0]):
        forces[images[g, 0]] += ext_forces[n_worms + g]


@njit(cache=True)
def _owners_of_flat(flat, images, n_worms, n):
    for i in range(flat.shape[0]):
        w = flat[i] // n
        if w >= n_worms:
            flat[i] = images[w - n_worms, 0] * n + flat[i] % n


@njit(cache=True)
def _contact_at(x, forces, energies, K, p0, h_link, h_vertex, link_model, vertex_on,
                link_pairs, vertex_pairs, images, box, whole_end_force):
    """Link and vertex contact at ``x`` into ``forces``, through the images in a periodic box."""
    periodic = box[0] > 0.0
    if periodic and (link_model != 0 or vertex_on):
        xc = _extend(x, images, box)
        fc = np.zeros_like(xc)
    else:
        xc = x
        fc = forces
    if link_model == 1:
        energies[2] = ct.paper_link_contact(xc, link_pairs, K, h_link, p0, fc, whole_end_force)
    elif link_model == 2:
        energies[2] = ct.segment_link_contact(xc, link_pairs, K, h_link, p0, fc)
    if vertex_on:
        energies[3] = ct.vertex_contact(xc, vertex_pairs, K, h_vertex, p0, fc)
    if periodic and (link_model != 0 or vertex_on):
        _fold_images(fc, images, forces)


@njit(cache=True)
def _forces_at(x, forces, energies, rest_length, EA, EbI, K, p0, h_link, h_vertex, h,
               link_model, vertex_on, link_pairs, vertex_pairs, wall_mode, floor_on,
               dish_radius, k_wall, images, box, bend_model, whole_end_force):
    """Zero ``forces`` and add every conservative force at ``x``; energies into ``energies``."""
    forces[:] = 0.0
    energies[:] = 0.0
    energies[0] = el.stretching_forces(x, rest_length, EA, forces)
    if bend_model == 1:
        energies[1] = el.turning_angle_bending_forces(x, EbI, forces)
    else:
        energies[1] = el.bending_forces(x, rest_length, EbI, forces)
    _contact_at(x, forces, energies, K, p0, h_link, h_vertex, link_model, vertex_on,
                link_pairs, vertex_pairs, images, box, whole_end_force)
    if wall_mode == 1:
        if floor_on:
            energies[4] = bd.floor_forces(x, h, k_wall, forces)
        energies[5] = bd.wall_forces(x, dish_radius, k_wall, forces)


@njit(cache=True)
def _attempt(x, v, a, xb, vb, ab, tw_theta, omega, alpha_w, tangent, director, ref_twist,
             tw_theta_b, omega_b, alpha_b, tangent_b, director_b, ref_twist_b,
             link_pairs, vertex_pairs, x_ref, row, xi_head, forces, energies, torques,
             tw_scratch, tw_const, dt, c_prime, inv_denom, diag0, off, friction_scale,
             mass, rhs, work, pdiag, scratch, rest_length, EA, EbI, K, p0, h_link, h_vertex, h,
             link_model, vertex_on, skin, link_exclude, wall_mode, floor_on, dish_radius,
             k_wall, noise_amp, n_force, n_twist, theta, Q, controlled, cmd_force, cmd_vertical,
             head_noise_amp, friction_on, integrator, tol, max_iter, sweeps, max_move, twist_on,
             images, box, bend_model, whole_end_force):
    """One step of length ``dt`` from (x, v, a) into the buffers (xb, vb, ab), twist likewise.

    Returns (status, link pairs, vertex pairs, images, rebuilt, CG iterations); the state
    arrays are only read. Status 1: a vertex would move more than ``max_move``; 2: non-finite
    velocity.
    """
    n_worms, n = x.shape[0], x.shape[1]
    new_link, new_vertex, new_images = link_pairs, vertex_pairs, images
    periodic = box[0] > 0.0
    # 1. positions
    step_move = it.advance_positions(x, v, a, dt, xb)
    if not step_move <= max_move:
        return 1, new_link, new_vertex, new_images, False, 0
    if wall_mode == 2:
        if floor_on:
            bd.project_floor(xb, h, 0.1)
        bd.project_wall(xb, dish_radius)
    # Verlet lists stay valid while no pair distance can have shrunk by more than the skin since
    # the last rebuild
    rebuilt = _two_largest_moves(xb, x_ref) > skin
    if rebuilt:
        cutoff = 2.0 * h_link + skin
        if link_model == 2:
            cutoff += _longest_edge(xb)
        xs = xb
        if periodic:
            _wrap_worms(xb, box)
            new_images = _image_table(xb, box, max(cutoff, 2.0 * h_vertex + skin))
            xs = _extend(xb, new_images, box)
        if link_model != 0:
            new_link = gr.link_pairs(xs, cutoff, 0.0, link_exclude)
            if periodic:
                new_link = _keep_physical_pairs(new_link, new_images, n_worms)
        if vertex_on:
            new_vertex = gr.vertex_pairs(xs, 2.0 * h_vertex + skin, 0.0, 1)
            if periodic:
                new_vertex = _keep_physical_pairs(new_vertex, new_images, n_worms)
    # 2. forces at the new positions
    _forces_at(xb, forces, energies, rest_length, EA, EbI, K, p0, h_link, h_vertex, h,
               link_model, vertex_on, new_link, new_vertex, wall_mode, floor_on,
               dish_radius, k_wall, new_images, box, bend_model, whole_end_force)
    if twist_on:
        # frames carried to x' by parallel transport in time (into the buffers, so that a
        # failed step leaves the old ones), then the twist energy at (x', theta')
        tangent_b[:] = tangent
        director_b[:] = director
        ref_twist_b[:] = ref_twist
        tw.advance_reference_frame(xb, tangent_b, director_b, ref_twist_b)
        it.advance_angles(tw_theta, omega, alpha_w, dt, tw_theta_b)
        torques[:] = 0.0
        energies[6] = tw.twist_forces(xb, tw_theta_b, ref_twist_b, rest_length, tw_const[3],
                                      forces, torques)
        if tw_const[5] > 0.0 and not periodic:
            twist_friction_torques(xb, v, new_link, h_link, tw_const[5], torques)
        if n_twist > 0:
            base_tw = n_force + 5 * n_worms
            for w in range(n_worms):
                for e in range(n - 1):
                    torques[w, e] += tw_const[4] * row[base_tw + w * (n - 1) + e]
    if n_force > 0:
        it.add_force_noise(noise_amp, row[:n_force].reshape((n_worms, n, 3)), forces)
    head_drive_forces(theta, Q, controlled, cmd_force, head_noise_amp, xi_head, forces)
    head_vertical_forces(controlled, cmd_vertical, forces)
    # 3. the implicit velocity
    it.velocity_rhs(mass, v, a, forces, dt, rhs)
    if friction_on:
        if periodic:
            fa, fb, coef = friction_pairs(_extend(xb, new_images, box), new_link, h_link,
                                          rest_length)
            _owners_of_flat(fa, new_images, n_worms, n)
            _owners_of_flat(fb, new_images, n_worms, n)
        else:
            fa, fb, coef = friction_pairs(xb, new_link, h_link, rest_length)
    else:
        fa = np.zeros(0, dtype=np.int64)
        fb = fa
        coef = np.zeros(0)
    iters = 0
    if fa.shape[0] == 0:
        it.tridiagonal_solve(c_prime, inv_denom, off, rhs, vb)
    elif integrator == 2:
        it.friction_apply(fa, fb, coef, -friction_scale, v, rhs)
        it.tridiagonal_solve(c_prime, inv_denom, off, rhs, vb)
    else:
        it.warm_start(v, a, dt, vb)
        fixed = integrator == 1
        iters = it.pcg_solve(diag0, off, fa, fb, coef, friction_scale, rhs, vb, tol,
                             sweeps if fixed else max_iter, fixed, work, pdiag, scratch)
    if not it.finish_step(vb, v, a, dt, ab):
        return 2, new_link, new_vertex, new_images, rebuilt, iters
    if twist_on:
        tw_diag, tw_off, tw_rhs = tw_scratch[1], tw_scratch[2], tw_scratch[3]
        it.twist_velocity_solve(xb, omega, alpha_w, torques, tw_const[0], tw_const[1],
                                tw_const[2], dt, omega_b, tw_diag, tw_off, tw_rhs)
        if not it.finish_twist(omega_b, omega, alpha_w, dt, alpha_b):
            return 2, new_link, new_vertex, new_images, rebuilt, iters
    return 0, new_link, new_vertex, new_images, rebuilt, iters


@njit(cache=True)
def _run_block(n_steps, x, v, a, xb, vb, ab, forces, energies,
               mass, c_prime, inv_denom, diag0, off, rhs, work, pdiag, scratch,
               dt, rest_length, EA, EbI, K, p0, h_link, h_vertex, h,
               link_model, vertex_on, link_pairs, vertex_pairs, x_ref, skin, link_exclude,
               wall_mode, floor_on, dish_radius, k_wall,
               noise_amp, normals, uniforms, cursor, n_force,
               theta, sign, Q, controlled, cmd_turn, cmd_force, cmd_vertical,
               alpha, rot_amp, flip_prob, q, ou_decay, ou_amp, head_noise_amp,
               friction_on, integrator, tol, max_iter, sweeps, friction_scale, max_move,
               twist_on, tw_state, tw_scratch, tw_const, n_twist,
               n_sub, sub_c_prime, sub_inv_denom, sub_diag0, sub_off, sub_friction_scale,
               images, box, bend_model, whole_end_force):
    """``n_steps`` steps of the scheme (see the module docstring), committed one by one.

    (x, v, a) is the state, (xb, vb, ab) the buffers of the next one; they are swapped at each
    commit and returned. A step that fails is tried again from the same state as ``n_sub``
    substeps of dt / n_sub (the same random numbers: the noise is held over the step), which
    carries a stiff collision through; status 0: all done; 1: a vertex would move more than
    ``max_move`` even so; 2: a non-finite velocity. On a failure the returned state is the
    last good one. Also returns how many steps needed the substeps.
    """
    n_worms = x.shape[0]
    (tw_theta, omega, alpha_w, tw_theta_b, omega_b, alpha_b, tangent, director, ref_twist,
     tangent_b, director_b, ref_twist_b) = tw_state
    torques = tw_scratch[0]
    xi_head = np.empty((n_worms, 3))
    iters = 0
    done = 0
    status = 0
    retried = 0
    dt_sub = dt / n_sub
    for _ in range(n_steps):
        row = normals[cursor]
        for w in range(n_worms):
            for c in range(3):
                xi_head[w, c] = row[n_force + (1 + c) * n_worms + w]
        status, new_link, new_vertex, new_images, rebuilt, iters = _attempt(
            x, v, a, xb, vb, ab, tw_theta, omega, alpha_w, tangent, director, ref_twist,
            tw_theta_b, omega_b, alpha_b, tangent_b, director_b, ref_twist_b,
            link_pairs, vertex_pairs, x_ref, row, xi_head, forces, energies, torques,
            tw_scratch, tw_const, dt, c_prime, inv_denom, diag0, off, friction_scale,
            mass, rhs, work, pdiag, scratch, rest_length, EA, EbI, K, p0, h_link, h_vertex, h,
            link_model, vertex_on, skin, link_exclude, wall_mode, floor_on, dish_radius,
            k_wall, noise_amp, n_force, n_twist, theta, Q, controlled, cmd_force, cmd_vertical,
            head_noise_amp, friction_on, integrator, tol, max_iter, sweeps, max_move, twist_on,
            images, box, bend_model, whole_end_force)
        if status != 0 and n_sub > 1:
            retried += 1
            xs, vs, acc = x.copy(), v.copy(), a.copy()
            ts, os_, als = tw_theta.copy(), omega.copy(), alpha_w.copy()
            tans, dirs, refs = tangent.copy(), director.copy(), ref_twist.copy()
            ls, vps, ims, xr = link_pairs, vertex_pairs, images, x_ref.copy()
            for _k in range(n_sub):
                status, ls2, vps2, ims2, rb, iters = _attempt(
                    xs, vs, acc, xb, vb, ab, ts, os_, als, tans, dirs, refs,
                    tw_theta_b, omega_b, alpha_b, tangent_b, director_b, ref_twist_b,
                    ls, vps, xr, row, xi_head, forces, energies, torques,
                    tw_scratch, tw_const, dt_sub, sub_c_prime, sub_inv_denom, sub_diag0,
                    sub_off, sub_friction_scale, mass, rhs, work, pdiag, scratch, rest_length,
                    EA, EbI, K, p0, h_link, h_vertex, h, link_model, vertex_on, skin,
                    link_exclude, wall_mode, floor_on, dish_radius, k_wall, noise_amp,
                    n_force, n_twist, theta, Q, controlled, cmd_force, cmd_vertical,
                    head_noise_amp,
                    friction_on, integrator, tol, max_iter, sweeps, max_move, twist_on, ims, box,
                    bend_model, whole_end_force)
                if status != 0:
                    break
                xs[:] = xb
                vs[:] = vb
                acc[:] = ab
                if twist_on:
                    ts[:] = tw_theta_b
                    os_[:] = omega_b
                    als[:] = alpha_b
                    tans[:] = tangent_b
                    dirs[:] = director_b
                    refs[:] = ref_twist_b
                ls, vps, ims = ls2, vps2, ims2
                if rb:
                    xr[:] = xs
            if status == 0:
                # the substepped result stands in the buffers, as after a plain step
                xb[:] = xs
                vb[:] = vs
                ab[:] = acc
                if twist_on:
                    tw_theta_b[:] = ts
                    omega_b[:] = os_
                    alpha_b[:] = als
                    tangent_b[:] = tans
                    director_b[:] = dirs
                    ref_twist_b[:] = refs
                new_link, new_vertex, new_images, rebuilt = ls, vps, ims, False
                x_ref[:] = xr
        if status != 0:
            break
        # commit
        x, xb = xb, x
        v, vb = vb, v
        a, ab = ab, a
        if twist_on:
            tw_theta, tw_theta_b = tw_theta_b, tw_theta
            omega, omega_b = omega_b, omega
            alpha_w, alpha_b = alpha_b, alpha_w
            tangent, tangent_b = tangent_b, tangent
            director, director_b = director_b, director
            ref_twist, ref_twist_b = ref_twist_b, ref_twist
        link_pairs, vertex_pairs, images = new_link, new_vertex, new_images
        if rebuilt:
            x_ref[:] = x
        base = n_force
        advance_head_drive(theta, sign, Q, controlled, cmd_turn, alpha, dt, rot_amp, flip_prob,
                           q, ou_decay, ou_amp, row[base:base + n_worms],
                           uniforms[cursor], row[base + 4 * n_worms:base + 5 * n_worms])
        cursor += 1
        done += 1
    return (done, status, cursor, x, v, a, xb, vb, ab, link_pairs, vertex_pairs, iters,
            (tw_theta, omega, alpha_w, tw_theta_b, omega_b, alpha_b, tangent, director,
             ref_twist, tangent_b, director_b, ref_twist_b), retried, images)
