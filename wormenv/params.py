"""Physical parameters of the worm model and the paper's presets, in mm, g and s.

Derived units: force in uN (= g mm / s^2), pressure in Pa (= g / (mm s^2)), energy in nJ
(= g mm^2 / s^2).

The presets are built from the values in the authors' parameter files (simulation units),
converted with the one mapping that reproduces every physical value of supplement sec. 2.5
(``../shared/reference/README.md``): 1 length = 5/3 mm, 1 mass = 0.023148 g, 1 time = 3.7268 s.
Keeping the conversion explicit (rather than rounding to the supplement's two significant
figures) means a run here and a run of the authors' code start from the same numbers.

Derived quantities (chirality number, flip rate, loop number, moduli) are functions or
properties, never stored twice.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, replace

from wormenv._validate import check_finite, check_int, check_keys, check_positive, check_range

# --- units of the authors' MATLAB simulator, expressed in mm, g, s -------------------------
SIM_LENGTH_MM = 5.0 / 3.0
SIM_MASS_G = 0.023148
SIM_TIME_S = 3.7268


def from_simulation_units(value: float, *, length: int = 0, mass: int = 0, time: int = 0) -> float:
    """Convert a value in the authors' simulation units to mm, g, s given its dimensions.

    >>> round(from_simulation_units(0.3, length=1), 6)   # worm radius h
    0.5
    >>> round(from_simulation_units(10 * math.pi, time=-1), 2)  # alpha, 1/s
    8.43
    """
    return value * SIM_LENGTH_MM ** length * SIM_MASS_G ** mass * SIM_TIME_S ** time


# --- derived quantities of the head gait (supplement sec. 2.3) -----------------------------
def chirality_number(alpha: float, flip_rate: float) -> float:
    """gamma = alpha / (2 pi lambda): loops of one handedness between turning reversals."""
    return check_positive("alpha", alpha) / (2.0 * math.pi * check_positive("flip_rate", flip_rate))


def flip_rate(alpha: float, gamma: float) -> float:
    """lambda = alpha / (2 pi gamma), the Poisson rate of turning-direction switches."""
    return check_positive("alpha", alpha) / (2.0 * math.pi * check_positive("gamma", gamma))


def loop_number(speed: float, alpha: float, spacing: float) -> float:
    """R = v / (alpha l): loop size v/alpha in units of the tangle spacing l (eq. 15)."""
    return check_positive("speed", speed, allow_zero=True) / (
        check_positive("alpha", alpha) * check_positive("spacing", spacing))


def bulk_modulus(youngs_modulus: float, poisson_ratio: float) -> float:
    """Contact stiffness K = 20 E / (3 (1 - 2 nu)) as the authors' code sets it (17 kPa)."""
    return 20.0 * youngs_modulus / (3.0 * (1.0 - 2.0 * poisson_ratio))


# --- parameter sets --------------------------------------------------------------------------
@dataclass(frozen=True)
class WormParams:
    """The elastic rod, its dissipation, noise and contact (supplement sec. 2.2, 2.5).

    ``youngs_modulus`` E sets the bending modulus E_b = ``bending_ratio`` * E and the shear
    modulus mu_b = E_b / (2 + 2 nu); the stretching stiffness is ``stretch_factor`` * E (the fast
    runs use 10). Contact uses K = 20 E / (3 (1 - 2 nu)) unless ``contact_modulus`` is given.
    """

    radius: float = 0.5                       # h, mm
    length: float = 40.0                      # L, mm (unstretched)
    n_edges: int = 41                         # links per worm (n_edges + 1 vertices)
    youngs_modulus: float = from_simulation_units(1e6, mass=1, length=-1, time=-2)   # Pa
    bending_ratio: float = 0.1                # E_b / E
    stretch_factor: float = 1.0               # stretching stiffness / E
    poisson_ratio: float = 0.3
    density: float = from_simulation_units(0.2, mass=1, length=-3)                  # g/mm^3
    skin_drag: float = from_simulation_units(8.5, mass=1, length=-3, time=-1)       # gamma_d
    viscosity: float = from_simulation_units(1e2, mass=1, length=-1, time=-1)       # eta
    friction: float = from_simulation_units(120.0, mass=1, length=-2, time=-1)      # zeta
    force_noise: float = from_simulation_units(57.0, mass=2, length=1, time=-3)     # D_b
    twist_noise: float = from_simulation_units(59.0, mass=2, length=3, time=-3)     # D_tw
    link_contact_radius_factor: float = 1.25  # h_eff / h for link-link contact
    vertex_contact_radius_factor: float = 0.75  # h_eff / h for vertex-vertex contact
    contact_stiffening: float = 100.0         # p0 of V(p)
    contact_modulus: float | None = None      # K, Pa; None -> bulk_modulus(E, nu)

    def __post_init__(self):
        for name in ("radius", "length", "youngs_modulus", "bending_ratio", "stretch_factor",
                     "density"):
            check_positive(name, getattr(self, name))
        check_int("n_edges", self.n_edges, lo=2, hi=10_000)
        check_range("poisson_ratio", self.poisson_ratio, -1.0, 0.5, lo_open=True, hi_open=True)
        for name in ("skin_drag", "viscosity", "friction", "force_noise", "twist_noise",
                     "contact_stiffening"):
            check_positive(name, getattr(self, name), allow_zero=True)
        check_range("link_contact_radius_factor", self.link_contact_radius_factor, 0.1, 5.0)
        check_range("vertex_contact_radius_factor", self.vertex_contact_radius_factor, 0.1, 5.0)
        if self.contact_modulus is not None:
            check_positive("contact_modulus", self.contact_modulus)
        if self.edge_length < 0.2 * self.radius:
            raise ValueError(f"n_edges={self.n_edges} makes edges of {self.edge_length:.3g} mm, "
                             f"below 0.2 radius; use n_edges <= {int(self.length / (0.2 * self.radius))}")

    # derived ------------------------------------------------------------------------------
    @property
    def edge_length(self) -> float:
        """Rest length of one link, mm."""
        return self.length / self.n_edges

    @property
    def n_vertices(self) -> int:
        return self.n_edges + 1

    @property
    def area(self) -> float:
        """Cross-section A = pi h^2."""
        return math.pi * self.radius ** 2

    @property
    def second_moment(self) -> float:
        """I = pi h^4 / 4 (bending)."""
        return math.pi * self.radius ** 4 / 4.0

    @property
    def polar_moment(self) -> float:
        """J = I_3 = pi h^4 / 2 (twist, rotational inertia)."""
        return math.pi * self.radius ** 4 / 2.0

    @property
    def bending_modulus(self) -> float:
        return self.bending_ratio * self.youngs_modulus

    @property
    def shear_modulus(self) -> float:
        return self.bending_modulus / (2.0 + 2.0 * self.poisson_ratio)

    @property
    def stretching_stiffness(self) -> float:
        """EA of the stretching energy, uN."""
        return self.stretch_factor * self.youngs_modulus * self.area

    @property
    def bending_stiffness(self) -> float:
        """E_b I, uN mm^2."""
        return self.bending_modulus * self.second_moment

    @property
    def twisting_stiffness(self) -> float:
        """mu_b J, uN mm^2."""
        return self.shear_modulus * self.polar_moment

    @property
    def contact_stiffness(self) -> float:
        """K of V(p), Pa."""
        if self.contact_modulus is not None:
            return self.contact_modulus
        return bulk_modulus(self.youngs_modulus, self.poisson_ratio)

    @property
    def link_contact_radius(self) -> float:
        """h_eff of link-link contact, mm (1.25 h): also the tube radius r for the contact link."""
        return self.link_contact_radius_factor * self.radius

    @property
    def vertex_contact_radius(self) -> float:
        return self.vertex_contact_radius_factor * self.radius

    @property
    def vertex_mass(self) -> float:
        """rho A l0: the lumped mass of one interior vertex, g."""
        return self.density * self.area * self.edge_length


@dataclass(frozen=True)
class HeadDriveParams:
    """The stochastic head force of eq. 11 (and the OU speed of eq. 21 when ``ou_rate`` > 0).

    The direction n_theta turns at +-alpha about z, flips at rate lambda = alpha / (2 pi gamma)
    with rotational noise D_R; the force q n_theta plus 3D white noise of strength D_F acts on
    the head vertex. With ``ou_rate`` phi > 0 the magnitude follows dQ = phi (q - Q) dt + sigma dW
    with sigma = ``ou_relative_noise`` * q * sqrt(2 phi).
    """

    gamma: float = 2.0                        # chirality number
    alpha: float = from_simulation_units(10 * math.pi, time=-1)            # 1/s
    force: float = from_simulation_units(1e4, mass=1, length=1, time=-2)   # q, uN
    rotational_noise: float = from_simulation_units(20.0, time=-1)         # D_R, 1/s
    force_noise: float = from_simulation_units(0.1, mass=2, length=2, time=-3)  # D_F
    ou_rate: float = 0.0                      # phi, 1/s (0: constant q)
    ou_relative_noise: float = 0.1            # sigma / (q sqrt(2 phi))

    def __post_init__(self):
        check_range("gamma", self.gamma, 1e-4, 1e4)
        check_positive("alpha", self.alpha)
        check_positive("force", self.force, allow_zero=True)
        check_positive("rotational_noise", self.rotational_noise, allow_zero=True)
        check_positive("force_noise", self.force_noise, allow_zero=True)
        check_positive("ou_rate", self.ou_rate, allow_zero=True)
        check_positive("ou_relative_noise", self.ou_relative_noise, allow_zero=True)

    @property
    def flip_rate(self) -> float:
        """lambda = alpha / (2 pi gamma)."""
        return flip_rate(self.alpha, self.gamma)

    @property
    def ou_sigma(self) -> float:
        return self.ou_relative_noise * self.force * math.sqrt(2.0 * self.ou_rate)


@dataclass(frozen=True)
class Params:
    """Everything the simulator needs besides the scene and the initial condition."""

    worm: WormParams = field(default_factory=WormParams)
    drive: HeadDriveParams = field(default_factory=HeadDriveParams)
    dt: float = from_simulation_units(1e-4, time=1)   # s (0.373 ms)
    vertex_contact: bool = False                      # the fast preset turns it on

    def __post_init__(self):
        if not isinstance(self.worm, WormParams):
            raise ValueError(f"worm must be a WormParams, got {type(self.worm).__name__}")
        if not isinstance(self.drive, HeadDriveParams):
            raise ValueError(f"drive must be a HeadDriveParams, got {type(self.drive).__name__}")
        check_positive("dt", self.dt)
        check_finite("dt", self.dt)
        if not isinstance(self.vertex_contact, bool):
            raise ValueError(f"vertex_contact must be a bool, got {self.vertex_contact!r}")

    @staticmethod
    def valid_changes() -> list[str]:
        """Every key `replace` accepts: top-level fields, ``worm__*`` and ``drive__*``."""
        return ([f.name for f in fields(Params)]
                + [f"worm__{f.name}" for f in fields(WormParams)]
                + [f"drive__{f.name}" for f in fields(HeadDriveParams)])

    def replace(self, **changes) -> "Params":
        """A copy with top-level fields or ``worm__field`` / ``drive__field`` changed.

        An unknown key (``drives__gamma``, ``worm__bogus``) raises a ValueError naming it and
        listing the valid ones, rather than being dropped.
        """
        check_keys("Params.replace()", changes, self.valid_changes())
        worm = {k[6:]: v for k, v in changes.items() if k.startswith("worm__")}
        drive = {k[7:]: v for k, v in changes.items() if k.startswith("drive__")}
        top = {k: v for k, v in changes.items() if "__" not in k}
        new = replace(self, **top)
        if worm:
            new = replace(new, worm=replace(new.worm, **worm))
        if drive:
            new = replace(new, drive=replace(new.drive, **drive))
        return new

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "Params":
        """The inverse of `to_dict`; unknown keys raise a ValueError that lists the valid ones."""
        if not isinstance(data, dict):
            raise ValueError(f"params must be a dict, got {type(data).__name__}")
        data = dict(data)
        parts = {}
        for name, kind in (("worm", WormParams), ("drive", HeadDriveParams)):
            part = data.pop(name, {})
            if not isinstance(part, dict):
                raise ValueError(f"params[{name!r}] must be a dict, got {type(part).__name__}")
            check_keys(f"Params.from_dict() [{name!r}]", part, [f.name for f in fields(kind)])
            parts[name] = kind(**part)
        check_keys("Params.from_dict()", data, [f.name for f in fields(cls)])
        return cls(**parts, **data)


def _paper_slow() -> Params:
    return Params()


def _paper_fast() -> Params:
    # input_*_fast.txt: zeta 90, alpha 300 pi, q 2e5, D_R 25, gamma 0.2, dt 1e-5; the code
    # multiplies the stretching stiffness by 10 and adds vertex-vertex contact.
    worm = WormParams(stretch_factor=10.0,
                      friction=from_simulation_units(90.0, mass=1, length=-2, time=-1))
    drive = HeadDriveParams(gamma=0.2,
                            alpha=from_simulation_units(300 * math.pi, time=-1),
                            force=from_simulation_units(2e5, mass=1, length=1, time=-2),
                            rotational_noise=from_simulation_units(25.0, time=-1))
    return Params(worm=worm, drive=drive, dt=from_simulation_units(1e-5, time=1),
                  vertex_contact=True)


# Fig. S10's 30- and 100-worm runs (squares, stars) move at v = 160 mm/s with alpha = 8.4 /s
# (supplement sec. 2.5); their q is in no file of the authors. `benchmarks.calibrate_speed`
# measured v(q) in the 30-worm dish (paper fidelity as the authors' model, gamma = 1,
# alpha t = 100, seeds 0 and 1, 2026-12-18 21:39 UTC): 142.8 / 160.3 +- 1.4 / 171.8 mm/s at
# q = 36 / 44 / 52 uN, so q = 44 uN gives the 160 mm/s. (With the paper preset before it took
# the authors' twist and walls the same curve gave 42.5 uN.)
S10_HEAD_FORCE = 44.0


def _paper_s10() -> Params:
    return Params(drive=HeadDriveParams(force=S10_HEAD_FORCE))


PRESETS = {"paper-slow": _paper_slow, "paper-fast": _paper_fast, "paper-s10": _paper_s10}


def preset(name: str, **changes) -> Params:
    """The named preset (``paper-slow``, ``paper-fast`` or ``paper-s10``: paper-slow with the
    head force of Fig. S10's 160 mm/s runs), optionally with changes.

    >>> preset("paper-slow", drive__gamma=0.125).drive.gamma
    0.125
    """
    if name not in PRESETS:
        raise ValueError(f"preset must be one of {sorted(PRESETS)}, got {name!r}")
    params = PRESETS[name]()
    return params.replace(**changes) if changes else params
