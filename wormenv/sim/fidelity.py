"""Fidelity: which terms of the model a simulator computes, and how it steps in time.

A `Fidelity` names the physics that is switched on (twist, inter-worm friction, vertex-vertex
contact, the link-link contact model, noise), the discretisation (edges per worm) and the time
stepping (a factor on the preset's dt and the velocity solver). Three presets run from cheap to
careful:

- ``fast``: ``paper``'s model without dynamic twist, with friction lagged by one step (one
  block-tridiagonal solve per step, no iteration) and uniform instead of Gaussian force-noise
  impulses; for RL (2.2x ``paper`` per simulated second on 8 worms, its statistics within
  paper's: docs/speed_accuracy.md).
- ``paper``: the authors' model and scheme: link-link contact as they coded it (midpoint
  distance, weight |e_i . e_j|, their end rule ``concatenated``: each worm end takes half of
  its end link's force, only the first and last vertex of all worms joined end to end the
  whole of it), vertex contact weighted by |c_a . c_b|, their turning-angle bending energy,
  each edge's initial length as its rest length, dynamic twist over the current Voronoi
  length, the drive started at +alpha from a random heading, their projection walls, friction
  implicit in the new velocity solved by conjugate gradients to a tolerance. docs/sim.md has
  the 16-seed effect of each choice.
- ``accurate``: closest-point (``segment``) contact that does not let worms pass through each
  other with friction reaching 1.03 x 2 h_eff (``SEGMENT_FRICTION_RANGE``, calibrated so that
  the 8-worm run tangles as under ``paper``), half the time step, a tighter solver tolerance,
  and dynamic twist (eq. 6b).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, replace

from wormenv._validate import check_int, check_range
from wormenv.sim.boundaries import WALL_MODELS

CONTACT_MODELS = ("paper", "segment", "none")
BENDING_MODELS = ("curvature", "turning-angle")
END_FORCES = ("split", "whole", "concatenated")
INTEGRATORS = ("implicit-cg", "implicit-lagged", "implicit-sweeps")
NOISE_DISTRIBUTIONS = ("gaussian", "uniform")
VERTEX_WEIGHTS = ("product", "dot")
DRIVE_STARTS = ("head-tangent", "random-heading")
REST_LENGTHS = ("uniform", "initial")
TWIST_LENGTHS = ("rest", "voronoi")
WALLS = WALL_MODELS
STIFF_TERMS = ("explicit", "linear-implicit")


@dataclass(frozen=True)
class Fidelity:
    """The terms a simulator computes and its time stepping.

    ``vertex_contact`` None follows ``Params.vertex_contact`` (on for the fast preset).
    ``n_edges`` None keeps the initial condition's mesh. ``integrator`` picks how the implicit
    velocity equation (drag + viscous Laplacian + friction) is solved:

    - ``implicit-cg``: the whole coupled SPD system by conjugate gradients preconditioned with
      the per-worm tridiagonal solve, warm-started, to ``solver_tol`` (relative residual);
    - ``implicit-sweeps``: the same iteration stopped after ``sweeps`` steps;
    - ``implicit-lagged``: friction's diagonal implicit, its coupling to the other worm's
      vertex from the previous velocity (`integrator.lagged_coupling_solve`): one direct
      solve per worm, stable for any friction coefficient.

    ``substeps``: a step that fails (a vertex would jump more than the guard allows, or a
    velocity is not finite; typically a head driven deep into a stiff contact) or meets a
    contact too stiff for it is tried again from the same state as ``substeps`` steps of
    dt / substeps before `SimulationUnstable` is raised; 1 turns the retry off.
    ``Simulator.substepped`` counts the steps that needed it (`wormenv.sim.adaptive`).

    ``noise_distribution``: the per-step force-noise impulses are ``gaussian`` or ``uniform``
    with the same mean and variance. Both give the white noise of eq. 6a in the limit of small
    dt (an Euler scheme keeps its weak order with any increments of matching first moments,
    Kloeden and Platen sec. 14.1); uniform numbers cost a fifth to draw.

    ``bending``: ``curvature`` is E_b I |kb|^2 / (2 l0) with the curvature binormal
    (`elastic.bending_forces`, Bergou et al.); ``turning-angle`` is the authors' form
    E_b I phi^2 / (|e_{i-1}| + |e_i|) (`elastic.turning_angle_bending_forces`). They agree to
    O(phi^2) and O(strain); the first stiffens without bound towards a fold-back, the second
    stays finite there and softens as the worm stretches.

    ``end_force`` (``paper`` contact only): a vertex gets the mean of the contact forces of its
    links, half of each (`contact.paper_link_contact`); the rules differ at vertices with one
    link. ``split``: none is special, each worm end gets half of its end link's force.
    ``whole``: every worm end gets the whole force of its end link. ``concatenated``: the
    authors' code, which computes contact on one array of all worms joined end to end; a
    joining link never touches anything, so every worm end but two gets half (as ``split``)
    and only worm 0's tail and worm N - 1's head, the ends of the array, get the whole force.
    ``tests/sim/test_authors_model.py`` checks this against an independent assembly on the
    joined array.

    ``vertex_weight`` (vertex-vertex contact, paper-fast): the weight of a pair of vertices
    from their chords c (mean of the two edges, the one edge at a worm end): ``product``
    |c_a| |c_b|, an exact energy gradient that repels at any crossing angle; ``dot`` the
    authors' |c_a . c_b| with the force at fixed weight, which barely repels vertices of worms
    crossing at right angles. (On their joined array a worm's end vertex other than the array's
    two ends averages its end edge with the joining link into its chord, and the head of worm w
    never meets the tail of worm w + 1; both are artefacts of the layout, not reproduced.)

    ``drive_start``: how the head drive of eq. 11 starts. ``head-tangent``: n_theta along each
    head's horizontal tangent, the turning sign (-1)^S_0 with S_0 ~ Bernoulli(1/2) as sec.
    2.3.1 writes; ``random-heading``: the authors' code, every worm at +alpha (S_0 = 0) with a
    uniformly random heading.

    ``rest_lengths`` (stretching, E_s): ``uniform`` gives every edge the rest length
    l0 = L / n_edges; ``initial`` (the authors') each edge its length in the initial condition,
    so a start carries no stretching stress (the authors' 21-worm tangle has edges 1.3 % longer
    than L / 41 on average, up to 5 %; the straight layouts equal L / 41 up to their jitter).
    Masses, drag, noise, the viscous term and twist keep l0 (the authors take those from the
    initial lengths too: the same to the jitter for the straight layouts).

    ``twist_length`` (with ``twist``): the Voronoi length l_i that the twist energy
    mu_b J m_i^2 / (2 l_i) divides by: ``rest`` l0, or ``voronoi`` the current
    (|e_{i-1}| + |e_i|) / 2 as in the authors' code (`twist.twist_forces`).

    ``walls`` (a dish whose `Scene` leaves ``walls`` None): ``soft``, a penalty energy on the
    floor and the wall that enters the energy balance, ``projection``, the authors' moving
    of points back each step (`wormenv.sim.boundaries`), or ``projection-inelastic``, that
    projection with the velocity and acceleration out of the dish taken away at every vertex
    the walls hold. The authors' projection keeps them: a head pressed into the wall-floor
    corner keeps ~1 m/s there while it stays put, the source of the dense-dish blow-ups
    (docs/reproduce/fig_s10_s11.md).

    ``friction_range``: the link-midpoint distance out to which inter-worm friction (eq. 7a/7b)
    acts, in units of the link contact distance 2 h_eff (2.5 h = 1.25 mm at h = 0.5 mm). 1 is the
    authors' choice (friction exactly between links that press on each other), under which the
    soft ``paper`` contact grips through the worms' overlap. Closest-point ``segment`` contact
    keeps worms 2 h_eff apart, so at 1 friction rarely engages; a range above 1 lets it grip at
    that stated distance instead (`wormenv.sim.friction`, calibrated in docs/speed_accuracy.md).

    ``stiff_terms``: ``explicit`` (every preset) takes all position forces at the new
    positions, so dt must resolve the stiffest contact and stretching oscillation
    (`integrator.stability_bound`). ``linear-implicit`` adds their Jacobian to the velocity
    solve, (M + dt C / 2 + theta dt^2 K) v' = ..., K the positive semi-definite stiffness of
    stretching along each worm and of the touching contact pairs along their normals, theta =
    ``implicit_theta`` (1: backward Euler's linearisation, stable up to twice the stiffness K
    captures; 0.5 halves the damping it adds, theta dt EA per edge and theta dt k per contact,
    and is stable only up to K itself); dt is then bound by bending and twist only, and a
    worm in contact is solved with the others it touches by conjugate gradients
    (`integrator.solve_velocity_stiff`). Use it with ``walls="soft"`` (their stiffness is in
    the solve): the authors' projection moves points after the position step, unseen by the
    linearisation, and at 4 dt presses worms at the wall into each other. docs/sim_kernels.md
    ("The linearly implicit stiff terms") has what it costs and what it keeps.
    """

    twist: bool = False
    friction: bool = True
    vertex_contact: bool | None = None
    contact_model: str = "paper"
    noise: bool = True
    n_edges: int | None = None
    dt_factor: float = 1.0
    integrator: str = "implicit-cg"
    solver_tol: float = 1e-8
    sweeps: int = 2
    max_iter: int = 200
    noise_distribution: str = "gaussian"
    substeps: int = 8
    bending: str = "curvature"
    end_force: str = "split"
    vertex_weight: str = "product"
    drive_start: str = "head-tangent"
    rest_lengths: str = "uniform"
    twist_length: str = "rest"
    walls: str = "soft"
    friction_range: float = 1.0
    stiff_terms: str = "explicit"
    implicit_theta: float = 1.0
    name: str = "custom"

    def __post_init__(self):
        for flag in ("twist", "friction", "noise"):
            if not isinstance(getattr(self, flag), bool):
                raise ValueError(f"{flag} must be a bool, got {getattr(self, flag)!r}")
        if self.vertex_contact is not None and not isinstance(self.vertex_contact, bool):
            raise ValueError(f"vertex_contact must be a bool or None, got {self.vertex_contact!r}")
        if self.contact_model not in CONTACT_MODELS:
            raise ValueError(f"contact_model must be one of {CONTACT_MODELS}, "
                             f"got {self.contact_model!r}")
        if self.noise_distribution not in NOISE_DISTRIBUTIONS:
            raise ValueError(f"noise_distribution must be one of {NOISE_DISTRIBUTIONS}, "
                             f"got {self.noise_distribution!r}")
        if self.bending not in BENDING_MODELS:
            raise ValueError(f"bending must be one of {BENDING_MODELS}, got {self.bending!r}")
        if self.end_force not in END_FORCES:
            raise ValueError(f"end_force must be one of {END_FORCES}, got {self.end_force!r}")
        if self.vertex_weight not in VERTEX_WEIGHTS:
            raise ValueError(f"vertex_weight must be one of {VERTEX_WEIGHTS}, "
                             f"got {self.vertex_weight!r}")
        if self.drive_start not in DRIVE_STARTS:
            raise ValueError(f"drive_start must be one of {DRIVE_STARTS}, got {self.drive_start!r}")
        if self.rest_lengths not in REST_LENGTHS:
            raise ValueError(f"rest_lengths must be one of {REST_LENGTHS}, "
                             f"got {self.rest_lengths!r}")
        if self.twist_length not in TWIST_LENGTHS:
            raise ValueError(f"twist_length must be one of {TWIST_LENGTHS}, "
                             f"got {self.twist_length!r}")
        if self.walls not in WALLS:
            raise ValueError(f"walls must be one of {WALLS}, got {self.walls!r}")
        if self.stiff_terms not in STIFF_TERMS:
            raise ValueError(f"stiff_terms must be one of {STIFF_TERMS}, got {self.stiff_terms!r}")
        check_range("implicit_theta", self.implicit_theta, 0.5, 1.0)
        if self.integrator not in INTEGRATORS:
            raise ValueError(f"integrator must be one of {INTEGRATORS}, got {self.integrator!r}")
        if self.n_edges is not None:
            check_int("n_edges", self.n_edges, lo=2, hi=10_000)
        check_range("dt_factor", self.dt_factor, 1e-4, 10.0, lo_open=True)
        check_range("solver_tol", self.solver_tol, 1e-15, 1e-2)
        check_int("sweeps", self.sweeps, lo=1, hi=1000)
        check_int("max_iter", self.max_iter, lo=1, hi=100_000)
        check_int("substeps", self.substeps, lo=1, hi=1000)
        check_range("friction_range", self.friction_range, 0.25, 4.0)

    def replace(self, **changes) -> "Fidelity":
        return replace(self, **changes)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "Fidelity":
        return cls(**data)


# Closest-point contact holds worms ~2 h_eff apart where the soft paper contact lets them
# overlap, so at the authors' range friction barely grips and the 8-worm gamma = 2 run does not
# tangle; at this range (midpoints within 2.575 h = 1.29 mm) it tangles as `paper` does
# (seeds 0-7, 2026-12-24: docs/speed_accuracy.md, "Closest-point contact: the friction range").
SEGMENT_FRICTION_RANGE = 1.03

_PAPER = Fidelity(bending="turning-angle", end_force="concatenated", vertex_weight="dot",
                  drive_start="random-heading", rest_lengths="initial", twist=True,
                  twist_length="voronoi", walls="projection", name="paper")

FIDELITY_PRESETS = {
    # the authors' model with cheaper numerics and no twist (docs/speed_accuracy.md, "`fast` on
    # the authors' model": 16 seeds of the 8-worm run and the 30-worm verdicts within paper's)
    "fast": _PAPER.replace(integrator="implicit-lagged", noise_distribution="uniform",
                           twist=False, name="fast"),
    "paper": _PAPER,
    "accurate": Fidelity(contact_model="segment", dt_factor=0.5, solver_tol=1e-10,
                         twist=True, friction_range=SEGMENT_FRICTION_RANGE, name="accurate"),
}


def as_fidelity(fidelity) -> Fidelity:
    """A `Fidelity` from a preset name or a `Fidelity`."""
    if isinstance(fidelity, Fidelity):
        return fidelity
    if isinstance(fidelity, str) and fidelity in FIDELITY_PRESETS:
        return FIDELITY_PRESETS[fidelity]
    raise ValueError(f"fidelity must be a Fidelity or one of {sorted(FIDELITY_PRESETS)}, "
                     f"got {fidelity!r}")
