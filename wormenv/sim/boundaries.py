"""Scenes and their boundaries: the dish (floor at z = h, cylindrical wall), free space, a
periodic box.

The authors' code keeps worms in the dish by moving points (reference README): a vertex below
z = h is pushed up by 0.1 (h - z) per step, one outside the dish radius is projected back
radially. Moving points by hand is not a force, so it neither conserves nor dissipates energy in
any controlled way and depends on dt. Here the default walls are soft: a harmonic penalty
energy (k / 2) d^2 on the penetration depth d of a vertex centre, an exact gradient that enters
the energy balance. The wall radius is the authors' one (vertex centres stay within R_dish) and
the floor is at z = h (the worm's surface rests on z = 0). The projection is
``walls="projection"``; ``walls="projection-inelastic"`` adds `stop_at_walls`, which takes away
the velocity that the projection leaves pointing out of the dish. A scene without its own
choice takes the fidelity's (``Fidelity.walls``).

The default stiffness k is twice the stretching spring EA / l0 of one link: a head pushing with
q sinks q l0 / (2 EA) (0.02 mm at paper-slow), a pile of worms pressing on the wall a few times
that (at most 0.07 mm = 0.14 h in the reference runs), and the time-step bound tightens by 3 %
only (see `integrator.stability_bound`).

A scene pays only for the boundaries it has: ``free`` computes none, ``periodic`` none either
(it only sets the box that contact search wraps by), ``dish`` the floor and the wall.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numba import njit

from wormenv._validate import check_positive

SCENE_KINDS = ("dish", "free", "periodic")
WALL_MODELS = ("soft", "projection", "projection-inelastic")


@dataclass(frozen=True)
class Scene:
    """Where the worms live.

    ``kind``: ``dish`` (floor + cylindrical wall about the z axis), ``free`` or ``periodic``.
    ``dish_radius`` (mm) None takes the initial condition's. ``floor`` switches the floor of a
    dish off (a bare cylinder). ``box`` (Lx, Ly, Lz) in mm for a periodic box with its corner at
    the origin. ``walls``: ``soft`` (penalty energy), ``projection`` (the authors'), or None
    for the fidelity's choice (``Fidelity.walls``). Wall stiffness in uN/mm; None takes
    2 EA / l0.
    """

    kind: str = "dish"
    dish_radius: float | None = None
    floor: bool = True
    box: tuple | None = None
    walls: str | None = None
    wall_stiffness: float | None = None

    def __post_init__(self):
        if self.kind not in SCENE_KINDS:
            raise ValueError(f"scene kind must be one of {SCENE_KINDS}, got {self.kind!r}")
        if self.walls is not None and self.walls not in WALL_MODELS:
            raise ValueError(f"walls must be one of {WALL_MODELS} or None (the fidelity's), "
                             f"got {self.walls!r}")
        if self.dish_radius is not None:
            check_positive("dish_radius", self.dish_radius)
        if self.wall_stiffness is not None:
            check_positive("wall_stiffness", self.wall_stiffness)
        if not isinstance(self.floor, bool):
            raise ValueError(f"floor must be a bool, got {self.floor!r}")
        if self.kind == "periodic":
            if self.box is None or len(self.box) != 3:
                raise ValueError(f"box must be (Lx, Ly, Lz) in mm for a periodic scene, "
                                 f"got {self.box!r}")
            object.__setattr__(self, "box", tuple(check_positive(f"box[{i}]", b)
                                                  for i, b in enumerate(self.box)))
        elif self.box is not None:
            raise ValueError(f"box is only used by a periodic scene, got kind={self.kind!r}")

    @property
    def has_floor(self) -> bool:
        return self.kind == "dish" and self.floor

    @property
    def has_wall(self) -> bool:
        return self.kind == "dish"

    def to_dict(self) -> dict:
        d = asdict(self)
        d["box"] = list(self.box) if self.box is not None else None
        return d

    @classmethod
    def from_dict(cls, data: dict) -> "Scene":
        data = dict(data)
        if data.get("box") is not None:
            data["box"] = tuple(data["box"])
        return cls(**data)


def as_scene(scene, dish_radius: float | None) -> Scene:
    """A `Scene` from a kind name or a Scene, with the dish radius filled from the IC."""
    if isinstance(scene, str):
        scene = Scene(kind=scene)
    if not isinstance(scene, Scene):
        raise ValueError(f"scene must be one of {SCENE_KINDS} or a Scene, got {scene!r}")
    if scene.kind == "dish" and scene.dish_radius is None:
        if dish_radius is None:
            raise ValueError("dish_radius is needed for a dish scene: the initial condition "
                             "has none; pass Scene('dish', dish_radius=...) or scene='free'")
        scene = Scene(kind="dish", dish_radius=float(dish_radius), floor=scene.floor,
                      walls=scene.walls, wall_stiffness=scene.wall_stiffness)
    return scene


# --- soft walls: one energy per function --------------------------------------------------------
@njit(cache=True)
def floor_forces(x, height, stiffness, forces):
    """Floor at z = ``height``: U = (k / 2) (height - z)^2 for every vertex with z < height."""
    energy = 0.0
    for w in range(x.shape[0]):
        for k in range(x.shape[1]):
            d = height - x[w, k, 2]
            if d > 0.0:
                forces[w, k, 2] += stiffness * d
                energy += 0.5 * stiffness * d * d
    return energy


@njit(cache=True)
def wall_forces(x, radius, stiffness, forces):
    """Cylinder r = sqrt(x^2 + y^2) <= ``radius``: U = (k / 2) (r - radius)^2 outside."""
    energy = 0.0
    r2max = radius * radius
    for w in range(x.shape[0]):
        for k in range(x.shape[1]):
            r2 = x[w, k, 0] * x[w, k, 0] + x[w, k, 1] * x[w, k, 1]
            if r2 > r2max:
                r = math.sqrt(r2)
                d = r - radius
                f = stiffness * d / r
                forces[w, k, 0] -= f * x[w, k, 0]
                forces[w, k, 1] -= f * x[w, k, 1]
                energy += 0.5 * stiffness * d * d
    return energy


# --- their stiffness, for the linearly implicit step (Fidelity.stiff_terms) -------------------
# Rows in the pair layout of `wormenv.sim.contact` (``flat`` (M, 4) w * n + k, ``weights``,
# ``normal``, ``stiffness``): one vertex each, weight 1 in the first slot.

@njit(cache=True)
def floor_stiffness(x, height, stiffness, flat, weights, normal, k_out, m):
    """d^2U/dz^2 = k e_z e_z^T of `floor_forces` for every vertex below the floor, exact; rows
    from ``m`` on. Returns the rows filled in all."""
    n = x.shape[1]
    for w in range(x.shape[0]):
        for k in range(n):
            if height - x[w, k, 2] > 0.0:
                v = w * n + k
                flat[m, 0], flat[m, 1], flat[m, 2], flat[m, 3] = v, v, v, v
                weights[m, 0], weights[m, 1], weights[m, 2], weights[m, 3] = 1.0, 0.0, 0.0, 0.0
                normal[m, 0], normal[m, 1], normal[m, 2] = 0.0, 0.0, 1.0
                k_out[m] = stiffness
                m += 1
    return m


@njit(cache=True)
def wall_stiffness(x, radius, stiffness, flat, weights, normal, k_out, m):
    """The radial part k r_hat r_hat^T of the Hessian of `wall_forces` for every vertex outside
    (the rest, k (1 - R / r) across r_hat in the plane, is positive and left out); rows from
    ``m`` on. Returns the rows filled in all."""
    n = x.shape[1]
    r2max = radius * radius
    for w in range(x.shape[0]):
        for k in range(n):
            r2 = x[w, k, 0] * x[w, k, 0] + x[w, k, 1] * x[w, k, 1]
            if r2 > r2max:
                r = math.sqrt(r2)
                v = w * n + k
                flat[m, 0], flat[m, 1], flat[m, 2], flat[m, 3] = v, v, v, v
                weights[m, 0], weights[m, 1], weights[m, 2], weights[m, 3] = 1.0, 0.0, 0.0, 0.0
                normal[m, 0], normal[m, 1], normal[m, 2] = x[w, k, 0] / r, x[w, k, 1] / r, 0.0
                k_out[m] = stiffness
                m += 1
    return m


# --- the authors' projection (reference README) -------------------------------------------------
@njit(cache=True)
def project_floor(x, height, fraction):
    """Push every vertex below z = height up by ``fraction`` (0.1) of its depth."""
    for w in range(x.shape[0]):
        for k in range(x.shape[1]):
            d = height - x[w, k, 2]
            if d > 0.0:
                x[w, k, 2] += fraction * d


@njit(cache=True)
def project_wall(x, radius):
    """Move every vertex outside the cylinder radially back onto it."""
    r2max = radius * radius
    for w in range(x.shape[0]):
        for k in range(x.shape[1]):
            r2 = x[w, k, 0] * x[w, k, 0] + x[w, k, 1] * x[w, k, 1]
            if r2 > r2max:
                s = radius / math.sqrt(r2)
                x[w, k, 0] *= s
                x[w, k, 1] *= s


@njit(cache=True)
def stop_at_walls(x, v, a, height, radius, floor_on):
    """After the projection, take away the velocity and acceleration that point out of the dish
    at every vertex the walls hold (below the floor, or on the cylinder): an inelastic contact.

    The projection alone moves points but keeps their velocity, so a head that the drive
    presses into the wall-floor corner keeps a velocity of ~1 m/s there while it stays put
    (``walls="projection-inelastic"``; `Fidelity.walls`).
    """
    r2max = radius * radius * (1.0 - 1e-12)
    for w in range(x.shape[0]):
        for k in range(x.shape[1]):
            if floor_on and x[w, k, 2] < height:
                v[w, k, 2] = max(v[w, k, 2], 0.0)
                a[w, k, 2] = max(a[w, k, 2], 0.0)
            r2 = x[w, k, 0] * x[w, k, 0] + x[w, k, 1] * x[w, k, 1]
            if r2 >= r2max:
                r = math.sqrt(r2)
                ex, ey = x[w, k, 0] / r, x[w, k, 1] / r
                vn = v[w, k, 0] * ex + v[w, k, 1] * ey
                if vn > 0.0:
                    v[w, k, 0] -= vn * ex
                    v[w, k, 1] -= vn * ey
                an = a[w, k, 0] * ex + a[w, k, 1] * ey
                if an > 0.0:
                    a[w, k, 0] -= an * ex
                    a[w, k, 1] -= an * ey


def check_inside(positions: np.ndarray, scene: Scene, radius: float, name: str = "ic") -> None:
    """ValueError when an initial vertex lies outside the dish (beyond a tenth of h)."""
    if scene.kind != "dish":
        return
    r = np.hypot(positions[..., 0], positions[..., 1])
    worst = float(r.max())
    if worst > scene.dish_radius + 0.1 * radius:
        w = int(np.unravel_index(np.argmax(r), r.shape)[0])
        raise ValueError(f"{name}: worm {w} reaches r = {worst:.3f} mm, outside the dish of "
                         f"radius {scene.dish_radius:.3f} mm")
