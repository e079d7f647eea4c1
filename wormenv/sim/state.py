"""The state record of K worlds, its record of constants, and checkpoints of exactly that record.

Everything that changes while worms move lives in one `State`; everything fixed by the preset,
the fidelity and the scene lives in one `Consts`. Both are NamedTuples of plain numpy arrays and
numbers, so numba takes them as they are and one compiled `wormenv.sim.step` serves the Python
API, the batched loop and the tests (the layout of JAX-MD and MuJoCo).

Every `State` array has the world index first, so one record holds K independent worlds (a
`Simulator` is the case K = 1). The fields that a step writes as a candidate before it is
committed are double-buffered along a second axis of size 2: ``x[k, parity[k]]`` is world k's
current configuration and ``x[k, 1 - parity[k]]`` the buffer the next step is written into; a
commit flips ``parity[k]``, so nothing is copied and a failed step leaves the state untouched.

| field | shape | meaning |
|---|---|---|
| x, v, a | (K, 2, N, n, 3) | vertex positions (mm), velocities (mm/s), accelerations |
| parity | (K,) int64 | which of the two slots is current |
| twist_angle, twist_rate, twist_acceleration | (K, 2, N, n-1) | theta, its rate and acceleration per edge (eq. 6b) |
| tangent, director | (K, 2, N, n-1, 3) | the reference frame carried by parallel transport in time |
| reference_twist | (K, 2, N, n-2) | the frame's twist between neighbouring edges |
| head_theta, head_sign, head_force | (K, N) | the drive of eq. 11: heading, turning sign (-1)^S, Q |
| controlled, command_turn, command_force, command_vertical | (K, N) | an external controller's head commands |
| normals, uniforms | (K, B, *) | the block of B steps of pre-drawn random numbers |
| cursor | (K,) int64 | the next unused row of the block |
| link_pairs, vertex_pairs | (K, capacity, 4) int64 | the Verlet pair lists (rows ``[w_a, i, w_b, j]``) |
| n_link_pairs, n_vertex_pairs | (K,) int64 | how many rows of each list are in use |
| x_ref | (K, N, n, 3) | the positions at the last rebuild of the pair lists |
| rest_lengths | (K, N, n-1) | each edge's rest length (mm): l0, or its initial length |
| steps, substepped, iterations | (K,) int64 | steps taken, steps that needed substeps, last CG iterations |

The numpy Generators that draw the blocks are not arrays; their states go into a checkpoint's
JSON header beside the record.
"""
from __future__ import annotations

import json
import math
import zipfile
from pathlib import Path
from typing import NamedTuple

import numpy as np

from wormenv.sim import integrator as it
from wormenv.sim.boundaries import WALL_MODELS
from wormenv.sim.contact import END_RULES, END_SPLIT
from wormenv.sim.drive import drive_constants

CHECKPOINT_VERSION = 3
# Bit generators a checkpoint may name (numpy's own; anything else is refused, never called).
BIT_GENERATORS = ("PCG64", "PCG64DXSM", "MT19937", "Philox", "SFC64")
# Energy slots of `Work.energies` (the order `wormenv.sim.forces` writes them in).
ENERGY_TERMS = ("stretching", "bending", "link_contact", "vertex_contact", "floor", "wall",
                "twist")
LINK_MODELS = {"none": 0, "paper": 1, "segment": 2}
INTEGRATORS = {"implicit-cg": 0, "implicit-sweeps": 1, "implicit-lagged": 2}
# Consts.wall_mode of each wall model (0 is a scene without walls)
WALL_MODES = {name: i + 1 for i, name in enumerate(WALL_MODELS)}
# Fields of the record that are not double-buffered (a second axis of size 2 is data there).
SINGLE_FIELDS = ("parity", "head_theta", "head_sign", "head_force", "controlled", "command_turn",
                 "command_force", "command_vertical", "normals", "uniforms", "cursor",
                 "link_pairs", "n_link_pairs", "vertex_pairs", "n_vertex_pairs", "x_ref", "steps",
                 "substepped", "iterations", "rest_lengths")
# Status codes of a step (`wormenv.sim.step`).
OK, TOO_FAR, NOT_FINITE, PAIRS_FULL, STIFF = 0, 1, 2, 3, 4


class Consts(NamedTuple):
    """The constants of the composed model, shared by every world of a record."""
    dt: float                  # s
    rest_length: float         # l0, mm
    per_edge_rest: bool        # stretching from State.rest_lengths (Fidelity.rest_lengths)
    stretching: float          # EA, uN
    bending: float             # E_b I, uN mm^2
    bend_model: int            # 0 curvature binormal, 1 the authors' turning angle
    contact: float             # K, Pa
    stiffening: float          # p0
    h_link: float              # h_eff of link-link contact, mm
    h_vertex: float            # h_eff of vertex contact, mm
    h_friction: float          # friction acts between links with midpoints within 2 h_friction, mm
    radius: float              # h, mm
    link_model: int            # LINK_MODELS
    end_rule: int              # contact.END_RULES (paper contact; split otherwise)
    vertex_on: bool
    vertex_dot_weight: bool    # the authors' |c_a . c_b| vertex-contact weight
    skin: float                # Verlet skin, mm
    link_exclude: int          # links of one worm within this index distance are never paired
    vertex_exclude: int        # likewise for vertices (vertex contact)
    wall_mode: int             # 0 none, 1 soft walls, 2 the authors' projection, 3 it inelastic
    floor_on: bool
    dish_radius: float         # mm (0 without a dish)
    wall_stiffness: float      # uN/mm
    box: np.ndarray            # (3,) periodic sides, mm; zeros: open (wormenv.periodic)
    noise_amp: np.ndarray      # (n,) sqrt(2 D_b l_k / dt), zeros without noise
    n_force_normals: int       # force-noise normals per step
    n_twist_normals: int       # twist-noise normals per step
    alpha: float               # 1/s
    rotation_amp: float        # sqrt(2 D_R dt)
    flip_prob: float           # 1 - exp(-lambda dt)
    head_force: float          # q, uN
    ou_decay: float
    ou_amp: float
    head_noise_amp: float      # sqrt(2 D_F / dt)
    friction_on: bool
    integrator: int            # INTEGRATORS
    tol: float
    max_iter: int
    sweeps: int
    max_move: float            # a vertex moving further in one step is a failed step, mm
    mass: np.ndarray           # (n,)
    c_prime: np.ndarray        # Thomas factorisation of M + (dt / pieces) C / 2, (n,)
    inv_denom: np.ndarray
    diag: np.ndarray
    off: np.ndarray            # (n - 1,)
    friction_scale: float      # (dt / pieces) / 2 zeta A
    substeps: int
    pieces: int                # a step above the stability bound is taken in this many pieces
    stiff_contact: float       # a contact pair stiffer than this (uN/mm) subdivides the step
    sub_c_prime: np.ndarray    # the same for dt / (pieces substeps)
    sub_inv_denom: np.ndarray
    sub_diag: np.ndarray
    sub_off: np.ndarray
    sub_friction_scale: float
    twist_on: bool
    twist_voronoi: bool        # twist energy over the current Voronoi length (the authors')
    twist_consts: np.ndarray   # (6,) rho J l0, gamma_d J l0, eta J / l0, mu_b J, noise, zeta_tw J
    stiff_theta: float         # theta of the linearly implicit stiff terms; 0: explicit


class State(NamedTuple):
    """The state of K worlds (module docstring)."""
    x: np.ndarray
    v: np.ndarray
    a: np.ndarray
    parity: np.ndarray
    twist_angle: np.ndarray
    twist_rate: np.ndarray
    twist_acceleration: np.ndarray
    tangent: np.ndarray
    director: np.ndarray
    reference_twist: np.ndarray
    head_theta: np.ndarray
    head_sign: np.ndarray
    head_force: np.ndarray
    controlled: np.ndarray
    command_turn: np.ndarray
    command_force: np.ndarray
    command_vertical: np.ndarray
    normals: np.ndarray
    uniforms: np.ndarray
    cursor: np.ndarray
    link_pairs: np.ndarray
    n_link_pairs: np.ndarray
    vertex_pairs: np.ndarray
    n_vertex_pairs: np.ndarray
    x_ref: np.ndarray
    steps: np.ndarray
    substepped: np.ndarray
    iterations: np.ndarray
    rest_lengths: np.ndarray


class Work(NamedTuple):
    """Scratch of K worlds: nothing here outlives a step, nothing is saved."""
    forces: np.ndarray         # (K, N, n, 3)
    energies: np.ndarray       # (K, len(ENERGY_TERMS))
    rhs: np.ndarray            # (K, N, n, 3)
    cg: np.ndarray             # (K, 4, N, n, 3)
    pdiag: np.ndarray          # (K, N, n)
    pscratch: np.ndarray       # (K, 2, N, n)
    torques: np.ndarray        # (K, N, n - 1)
    twist_scratch: np.ndarray  # (K, 3, n - 1)
    xi_head: np.ndarray        # (K, N, 3)
    blocks: np.ndarray         # (K, 3, N, n, 3, 3) the linearly implicit solve's blocks, or empty


def random_numbers_per_step(n_worms: int, n_vertices: int, noise: bool, twist: bool):
    """(force normals, twist normals, all normals) one step consumes: force noise (N n 3), the
    drive's five normals per worm, twist noise (N (n - 1))."""
    nf = n_worms * n_vertices * 3 if noise else 0
    nt = n_worms * (n_vertices - 1) if (noise and twist) else 0
    return nf, nt, nf + 5 * n_worms + nt


def block_length(n_normals: int) -> int:
    """Steps of random numbers drawn at a time (about 400 000 numbers, at most 1000 steps)."""
    return max(1, min(1000, 400_000 // max(n_normals, 1)))


def allocate_state(worlds: int, n_worms: int, n_vertices: int, block: int, n_normals: int,
                   link_capacity: int, vertex_capacity: int) -> State:
    K, N, n = worlds, n_worms, n_vertices
    ne = n - 1
    f = np.zeros
    return State(
        x=f((K, 2, N, n, 3)), v=f((K, 2, N, n, 3)), a=f((K, 2, N, n, 3)),
        parity=f(K, dtype=np.int64),
        twist_angle=f((K, 2, N, ne)), twist_rate=f((K, 2, N, ne)),
        twist_acceleration=f((K, 2, N, ne)),
        tangent=f((K, 2, N, ne, 3)), director=f((K, 2, N, ne, 3)),
        reference_twist=f((K, 2, N, max(ne - 1, 0))),
        head_theta=f((K, N)), head_sign=f((K, N)), head_force=f((K, N)),
        controlled=f((K, N), dtype=np.bool_), command_turn=f((K, N)), command_force=f((K, N)),
        command_vertical=f((K, N)),
        normals=f((K, block, n_normals)), uniforms=f((K, block, N)),
        cursor=np.full(K, block, dtype=np.int64),
        link_pairs=f((K, link_capacity, 4), dtype=np.int64), n_link_pairs=f(K, dtype=np.int64),
        vertex_pairs=f((K, vertex_capacity, 4), dtype=np.int64),
        n_vertex_pairs=f(K, dtype=np.int64),
        x_ref=f((K, N, n, 3)), steps=f(K, dtype=np.int64), substepped=f(K, dtype=np.int64),
        iterations=f(K, dtype=np.int64), rest_lengths=f((K, N, ne)))


def allocate_work(worlds: int, n_worms: int, n_vertices: int, stiff: bool = False) -> Work:
    """Scratch of K worlds; ``stiff``: with the blocks of the linearly implicit solve."""
    K, N, n = worlds, n_worms, n_vertices
    f = np.zeros
    blocks = f((K, 3, N, n, 3, 3)) if stiff else f((K, 3, 0, 0, 3, 3))
    return Work(forces=f((K, N, n, 3)), energies=f((K, len(ENERGY_TERMS))),
                rhs=f((K, N, n, 3)), cg=f((K, 4, N, n, 3)), pdiag=f((K, N, n)),
                pscratch=f((K, 2, N, n)), torques=f((K, N, n - 1)),
                twist_scratch=f((K, 3, n - 1)), xi_head=f((K, N, 3)), blocks=blocks)


def grow_pairs(state: State, link_capacity: int, vertex_capacity: int) -> State:
    """The same state with larger pair-list buffers (the rows in use kept)."""
    K = state.x.shape[0]
    lp = np.zeros((K, link_capacity, 4), dtype=np.int64)
    vp = np.zeros((K, vertex_capacity, 4), dtype=np.int64)
    lp[:, :state.link_pairs.shape[1]] = state.link_pairs
    vp[:, :state.vertex_pairs.shape[1]] = state.vertex_pairs
    return state._replace(link_pairs=lp, vertex_pairs=vp)


def self_contact_exclusion(contact_range: float, l0: float, closest_point: bool) -> int:
    """The index distance within which elements of one worm are never paired (at least 1).

    Elements m apart along a straight worm of edges l0 are m l0 apart (link midpoints,
    vertices), or (m - 1) l0 with ``closest_point`` (segments); every m that leaves them within
    ``contact_range`` (2 h_eff) is skipped, so a straight worm at rest feels no self-contact.
    """
    if closest_point:
        return max(1, int(math.ceil(contact_range / l0 - 1e-9)))
    return max(1, int(math.ceil(contact_range / l0 - 1e-9)) - 1)


def make_consts(params, fidelity, scene, n_worms: int, n_vertices: int, *, max_step_fraction: float,
                wall_stiffness_factor: float, skin_fraction: float, pieces: int = 1,
                stiff_contact: float = np.inf) -> Consts:
    """The `Consts` of a preset (`Params`), a `Fidelity` and a `Scene` (checked by the caller).

    ``pieces``: each step is taken as that many pieces of dt / pieces (`wormenv.sim.adaptive`);
    the velocity solve is factored for dt / pieces and dt / (pieces substeps)."""
    f, worm, drive = fidelity, params.worm, params.drive
    l0 = worm.edge_length
    dt = params.dt * f.dt_factor
    link_model = f.contact_model
    vc = params.vertex_contact if f.vertex_contact is None else f.vertex_contact
    friction_on = bool(f.friction and worm.friction > 0 and link_model != "none")
    k_wall = (scene.wall_stiffness if scene.wall_stiffness is not None
              else wall_stiffness_factor * worm.stretching_stiffness / l0)
    walls = scene.walls if scene.walls is not None else f.walls
    wall_mode = 0 if scene.kind != "dish" else WALL_MODES[walls]
    h_link = worm.link_contact_radius
    # Links of one worm closer than 2 h_eff in arc length are not in contact (sec. 2.2.1),
    # or a straight worm repels itself. The paper model measures link midpoints, m l0 apart
    # for links i, i + m of a straight worm: it skips every m with m l0 < 2 h_eff (m = 1 up to
    # 64 edges, m <= 2 at 82). The closest points of links i, i + m are (m - 1) l0 apart, so
    # the segment model skips |i - j| <= ceil(2 h_eff / l0). Vertices i, i + m are m l0 apart.
    link_exclude = self_contact_exclusion(2.0 * h_link, l0, link_model == "segment")
    vertex_exclude = self_contact_exclusion(2.0 * worm.vertex_contact_radius, l0, False)
    nf, nt, _ = random_numbers_per_step(n_worms, n_vertices, f.noise, f.twist)
    piece = dt / pieces
    fine = piece / f.substeps
    d = it.Dissipation(worm, n_vertices, l0, piece)
    ds = it.Dissipation(worm, n_vertices, l0, fine)
    noise_amp = (np.sqrt(2.0 * worm.force_noise * it.vertex_lengths(n_vertices, l0) / dt)
                 if f.noise else np.zeros(n_vertices))
    dc = drive_constants(drive, dt, f.noise)
    twist_consts = np.array([
        worm.density * worm.polar_moment * l0,                 # inertia rho J l0
        worm.skin_drag * worm.polar_moment * l0,               # drag gamma_d J l0
        worm.viscosity * worm.polar_moment / l0,               # eta J / l0
        worm.twisting_stiffness,                               # mu_b J
        math.sqrt(2.0 * worm.twist_noise * l0 / dt) if f.noise else 0.0,
        worm.friction * worm.polar_moment if friction_on else 0.0,   # zeta_tw J
    ])
    box = np.zeros(3) if scene.kind != "periodic" else np.array(scene.box, dtype=np.float64)
    return Consts(
        dt=float(dt), rest_length=float(l0), per_edge_rest=bool(f.rest_lengths == "initial"),
        stretching=float(worm.stretching_stiffness),
        bending=float(worm.bending_stiffness),
        bend_model=1 if f.bending == "turning-angle" else 0,
        contact=float(worm.contact_stiffness), stiffening=float(worm.contact_stiffening),
        h_link=float(h_link), h_vertex=float(worm.vertex_contact_radius),
        h_friction=float(h_link * f.friction_range),
        radius=float(worm.radius), link_model=LINK_MODELS[link_model],
        end_rule=END_RULES[f.end_force] if link_model == "paper" else END_SPLIT,
        vertex_on=bool(vc), vertex_dot_weight=bool(f.vertex_weight == "dot"),
        skin=float(skin_fraction * worm.radius), link_exclude=link_exclude,
        vertex_exclude=vertex_exclude,
        wall_mode=wall_mode, floor_on=bool(scene.has_floor),
        dish_radius=float(scene.dish_radius) if scene.dish_radius is not None else 0.0,
        wall_stiffness=float(k_wall), box=box, noise_amp=np.ascontiguousarray(noise_amp),
        n_force_normals=nf, n_twist_normals=nt,
        alpha=float(drive.alpha), rotation_amp=dc["rotation_amp"], flip_prob=dc["flip_prob"],
        head_force=float(drive.force), ou_decay=dc["ou_decay"], ou_amp=dc["ou_amp"],
        head_noise_amp=dc["head_noise_amp"], friction_on=friction_on,
        integrator=INTEGRATORS[f.integrator], tol=float(f.solver_tol),
        max_iter=int(f.max_iter), sweeps=int(f.sweeps),
        max_move=float(max_step_fraction * worm.radius),
        mass=d.mass, c_prime=d.c_prime, inv_denom=d.inv_denom, diag=d.diag, off=d.off,
        friction_scale=0.5 * piece * worm.friction * worm.area, substeps=int(f.substeps),
        pieces=int(pieces), stiff_contact=float(stiff_contact),
        sub_c_prime=ds.c_prime, sub_inv_denom=ds.inv_denom, sub_diag=ds.diag, sub_off=ds.off,
        sub_friction_scale=0.5 * fine * worm.friction * worm.area,
        twist_on=bool(f.twist), twist_voronoi=bool(f.twist_length == "voronoi"),
        twist_consts=twist_consts,
        stiff_theta=float(f.implicit_theta) if f.stiff_terms == "linear-implicit" else 0.0)


# --- checkpoints ---------------------------------------------------------------------------------
def _checkpoint_path(path) -> Path:
    """numpy's own rule: ``savez`` appends ``.npz`` to a name without it."""
    path = Path(path)
    return path if path.suffix == ".npz" else path.with_name(path.name + ".npz")


def save_record(path, header: dict, state: State) -> Path:
    """Write the JSON ``header`` and exactly the fields of ``state``; returns the file written."""
    from wormenv.io import jsonable

    path = _checkpoint_path(path)
    header = dict(header, version=CHECKPOINT_VERSION, fields=list(State._fields))
    np.savez(path, header=json.dumps(jsonable(header)), **state._asdict())
    return path


def _refuse(path, field, why):
    raise ValueError(f"checkpoint {path}: {field}: {why}")


def load_record(path) -> tuple[dict, State]:
    """(header, State) from a file of `save_record`, checked as strictly as a fresh start.

    Every field must be present with its dtype and a shape consistent with the others, every
    float finite; the header must be JSON of this version. Old files (version 1) are refused
    with a message saying so; version 2 files, which had one rest length l0 for all edges, are
    read with ``rest_lengths`` filled with it. Raises ValueError naming the file and the field.
    """
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"checkpoint {path} is a directory, not a checkpoint file (.npz)")
    if not path.is_file():
        raise ValueError(f"checkpoint {path} does not exist")
    try:
        with np.load(path, allow_pickle=False) as data:
            files = set(data.files)
            if "header" not in files:
                _refuse(path, "header", "missing: not a wormenv checkpoint")
            raw = data["header"]
            arrays = {k: data[k] for k in files if k != "header"}
    except (zipfile.BadZipFile, OSError, EOFError) as exc:
        raise ValueError(f"checkpoint {path}: not a readable .npz file ({exc})") from None
    except ValueError as exc:
        if str(exc).startswith(f"checkpoint {path}"):
            raise
        raise ValueError(f"checkpoint {path}: not a readable .npz file ({exc})") from None
    try:
        header = json.loads(str(raw))
    except (json.JSONDecodeError, TypeError) as exc:
        raise ValueError(f"checkpoint {path}: header: not JSON ({exc})") from None
    if not isinstance(header, dict):
        _refuse(path, "header", "not a JSON object")
    version = header.get("version")
    if version == 1:
        _refuse(path, "version", "this file was written by wormenv 0.1 (checkpoint version 1), "
                "whose state layout is gone; re-run it from its initial condition with this "
                f"version (checkpoint version {CHECKPOINT_VERSION})")
    if version == 2 and "rest_lengths" not in arrays and "x" in arrays:
        # version 2 had one rest length l0 for every edge: the same model in this layout
        try:
            worm = header["params"]["worm"]
            l0 = float(worm["length"]) / int(worm["n_edges"])
        except (KeyError, TypeError, ValueError, ZeroDivisionError):
            _refuse(path, "header", "a version 2 file needs params.worm length and n_edges")
        x = arrays["x"]
        if x.ndim == 5:
            arrays["rest_lengths"] = np.full((x.shape[0], x.shape[2], x.shape[3] - 1), l0)
        header = dict(header, version=CHECKPOINT_VERSION)
        version = CHECKPOINT_VERSION
    if version != CHECKPOINT_VERSION:
        _refuse(path, "version", f"{version!r} is not {CHECKPOINT_VERSION}")
    missing = [k for k in State._fields if k not in arrays]
    if missing:
        _refuse(path, missing[0], "missing")
    extra = sorted(set(arrays) - set(State._fields))
    if extra:
        _refuse(path, extra[0], "not a field of the state record")
    ints = {"parity", "cursor", "link_pairs", "n_link_pairs", "vertex_pairs", "n_vertex_pairs",
            "steps", "substepped", "iterations"}
    fields = {}
    for name in State._fields:
        a = arrays[name]
        want = np.bool_ if name == "controlled" else (np.int64 if name in ints else np.float64)
        if a.dtype != want:
            _refuse(path, name, f"dtype {a.dtype}, expected {np.dtype(want)}")
        if a.dtype == np.float64 and not np.all(np.isfinite(a)):
            _refuse(path, name, "holds NaN or inf")
        fields[name] = np.ascontiguousarray(a)
    s = State(**fields)
    if s.x.ndim != 5 or s.x.shape[1] != 2 or s.x.shape[4] != 3 or s.x.shape[3] < 3:
        _refuse(path, "x", f"shape {s.x.shape}, expected (K, 2, N, n, 3) with n >= 3")
    K, _, N, n, _ = s.x.shape
    ne = n - 1
    if s.normals.ndim != 3 or s.normals.shape[0] != K:
        _refuse(path, "normals", f"shape {s.normals.shape}, expected (K, B, n_normals)")
    B = s.normals.shape[1]
    expect = {"v": s.x.shape, "a": s.x.shape, "parity": (K,), "twist_angle": (K, 2, N, ne),
              "twist_rate": (K, 2, N, ne), "twist_acceleration": (K, 2, N, ne),
              "tangent": (K, 2, N, ne, 3), "director": (K, 2, N, ne, 3),
              "reference_twist": (K, 2, N, ne - 1), "uniforms": (K, B, N), "cursor": (K,),
              "n_link_pairs": (K,), "n_vertex_pairs": (K,), "x_ref": (K, N, n, 3),
              "steps": (K,), "substepped": (K,), "iterations": (K,),
              "rest_lengths": (K, N, ne)}
    for name in ("head_theta", "head_sign", "head_force", "controlled", "command_turn",
                 "command_force", "command_vertical"):
        expect[name] = (K, N)
    for name, shape in expect.items():
        if getattr(s, name).shape != tuple(shape):
            _refuse(path, name, f"shape {getattr(s, name).shape}, expected {tuple(shape)}")
    for name in ("link_pairs", "vertex_pairs"):
        p = getattr(s, name)
        if p.ndim != 3 or p.shape[0] != K or p.shape[2] != 4:
            _refuse(path, name, f"shape {p.shape}, expected (K, capacity, 4)")
        count = getattr(s, "n_" + name)
        if np.any(count < 0) or np.any(count > p.shape[1]):
            _refuse(path, "n_" + name, f"must lie in [0, {p.shape[1]}]")
        for k in range(K):
            rows = p[k, :count[k]]
            if rows.size and (rows[:, [0, 2]].min() < 0 or rows[:, [0, 2]].max() >= N
                              or rows[:, [1, 3]].min() < 0 or rows[:, [1, 3]].max() >= n):
                _refuse(path, name, f"world {k} names a worm or index out of range")
    if np.any((s.parity != 0) & (s.parity != 1)):
        _refuse(path, "parity", "must be 0 or 1")
    if np.any(s.cursor < 0) or np.any(s.cursor > B):
        _refuse(path, "cursor", f"must lie in [0, {B}]")
    if np.any(s.steps < 0):
        _refuse(path, "steps", "must be >= 0")
    if np.any(s.rest_lengths <= 0):
        _refuse(path, "rest_lengths", "must be > 0")
    rng = header.get("rng")
    names = header.get("bit_generator")
    if not isinstance(rng, list) or not isinstance(names, list) or len(rng) != K \
            or len(names) != K:
        _refuse(path, "rng", f"expected one generator state per world ({K})")
    for name in names:
        if name not in BIT_GENERATORS:
            _refuse(path, "bit_generator", f"{name!r} is not one of {BIT_GENERATORS}")
    return header, s


def generator_from_state(path, name: str, state) -> np.random.Generator:
    """A numpy Generator with bit generator ``name`` (one of BIT_GENERATORS) set to ``state``."""
    if name not in BIT_GENERATORS:
        _refuse(path, "bit_generator", f"{name!r} is not one of {BIT_GENERATORS}")
    bitgen = getattr(np.random, name)()
    try:
        bitgen.state = state
    except (TypeError, ValueError, KeyError) as exc:
        _refuse(path, "rng", f"not a valid {name} state ({exc})")
    return np.random.Generator(bitgen)
