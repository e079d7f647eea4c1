"""Capstan check (Figs. S4B, S5): pull a worm wound n times around a held worm.

Supplement sec. 2.2.2: "Consider a single fiber wrapped around another fixed fiber ... When the
free fiber is pulled more tightly around the central, fixed fiber, the fiber compresses and a
friction force resists its motion (Fig. S5A). The friction force produced according to the
model described above is given by equation 7, and scales with the length of the contact region
between the fibers. Similarly, the contact link between the two fibers increases with the
length of this contact region." Sec. 2.4 speaks of "capstan-like friction effects". For a rope
on a capstan with Coulomb friction the pull grows as F_0 exp(mu theta) with the wrapped angle
theta; this script measures what eq. 7 gives.

The apparatus (`wound_pair`, `pull`): worm 0 lies straight along x and is held (after every
step its positions, velocities, accelerations and twist are put back, through
`Simulator.current`: no change to the simulator); worm 1 is wound n turns around it on a helix
(radius ``RADIUS`` about the axis, pitch ``PITCH`` per turn), with a straight tail lead feeding
the coil and a straight head lead leaving it along the helix tangent. Its head is pulled along
that tangent with a constant force F (a head command: heading, horizontal and vertical parts;
noise off, so runs are deterministic). n = 0 is the same worm laid straight across the held one,
touching it as deep as the coil does.

Eq. 7a is viscous: f = -zeta A c_ab (v_a - v_b), so there is no force threshold -- any F slides
the worm -- and "the pull-out force" has to be taken at a sliding speed: F_out(v*) is the
constant pull under which the worm slides out at v* (``V_STAR`` = 5 mm/s, slow beside its
110 mm/s crawl; a worm pulling with its own head force q = 28 uN slides out of 2 turns at about
that speed). It is found by secant steps in log F from a run at F = q. Each run settles
(``SETTLE``) and then measures over ``WINDOW`` rest lengths of sliding:

- the sliding speed v (the head's displacement along the pull over the time taken);
- the friction power P_f = sum zeta A c_ab |v_a - v_b|^2 of the inter-worm pairs of eq. 7a
  (the simulator's own kernels, `friction.friction_pairs` and `add_friction_forces`), so that
  F_fric = P_f / v is the part of the pull that eq. 7a takes (power balance: F v is all the
  dissipation at steady sliding; the rest is skin drag and the viscous term eta A v'' of the
  worm bending as it runs through the coil), and eq. 7a's own prediction for pure sliding,
  F_fric = zeta A v sum c_ab;
- the contact pairs, the contact link cLk (eq. 2, r = h_eff = 1.25 h) and the edge tensions
  EA (|e| / rest - 1) against the wrapped angle.

    python -m benchmarks.capstan                     # paper, fast, accurate; n = 0 ... 3
    python -m benchmarks.capstan --quick             # paper, n = 0, 1, 2, short windows
    python -m benchmarks.capstan --controls --sweep --plot docs/img/capstan.png \
        --markdown out/capstan/table.md              # what docs/reproduce/capstan.md shows

Results are cached per run in ``--out`` (default ``out/capstan/runs.json``, written after each
run): a rerun skips what is done.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import time
from pathlib import Path

import numpy as np

from wormenv.params import preset
from wormenv.sim import Simulator
from wormenv.sim import friction as fr
from wormenv.sim.fidelity import as_fidelity
from wormenv.sim.initial import InitialCondition
from wormenv.topology import contact_link_matrix, linking_number

PRESET = "paper-slow"
TURNS = (0.0, 0.5, 1.0, 1.5, 2.0, 3.0)
FIDELITIES = ("paper", "fast", "accurate")
SWEEP_TURNS = (1.0, 3.0)             # the force sweep: F / v at these n ...
SWEEP_FORCES = (0.5, 1.0, 2.0, 4.0)  # ... and these multiples of q
BACK_TURNS = (1.0, 2.0, 3.0)             # the back-tension check: F_out at these n ...
BACK_LOADS = (0.25, 0.5, 1.0, 2.0)   # ... with these multiples of q on the tail
GEOMETRIES = ((1.20, 2.5), (1.25, 3.5), (1.35, 2.5))   # other (radius, pitch) in mm, n = 1 2 3
RADIUS = 1.25      # mm, helix radius about the held worm's axis (link midpoints at ~1.17 mm)
PITCH = 2.5        # mm per turn: successive turns 2.5 mm apart, beyond the 1.25 mm contact range
HEAD_LEAD = 3.0    # mm of straight worm beyond the coil, where the pull acts
V_STAR = 5.0       # mm/s, the sliding speed at which F_out is taken
SPEED_TOL = 0.03   # F_out's runs stop within 3 % of v*
WINDOW = 2         # rest lengths of sliding measured per run (the ripple's period is one)
SETTLE = 0.1       # s before the window opens: the pull relaxes in M / (F / v) < 0.02 s ...
SETTLE_FREE = 0.5  # ... except at n = 0, with skin drag alone: m / (gamma_d A) = 0.09 s
T_MAX = 4.0        # s, a run stops here even if the window is not full
RECORD_EVERY = 20  # steps between frames for pairs, contact link and tensions
CACHE_VERSION = 3  # bump when the apparatus changes what a run measures


# ------------------------------------------------------------------ the apparatus
def wound_pair(n_turns: float, worm, radius: float = RADIUS, pitch: float = PITCH,
               head_lead: float = HEAD_LEAD):
    """Two worms: 0 straight along x (centred at the origin), 1 wound ``n_turns`` around it.

    Worm 1 is an arc-length-parametrised curve sampled at its ``n_edges + 1`` vertices: a tail
    lead along the helix tangent at the coil's entry, ``n_turns`` turns of the helix
    (c phi - c phi_end / 2, R cos phi, R sin phi) with c = pitch / (2 pi), and ``head_lead`` mm
    along the tangent at its exit. Returns (positions (2, n, 3), pull direction (3,): the exit
    tangent, helix dict with ``radius``, ``pitch``, ``phi_end``, ``tail_lead``).
    """
    if not 0.0 <= n_turns <= 4.0:
        raise ValueError(f"n_turns must lie in [0, 4], got {n_turns}")
    L, n = worm.length, worm.n_vertices
    c = pitch / (2.0 * math.pi)
    s_turn = math.hypot(2.0 * math.pi * radius, pitch)
    s_coil = s_turn * n_turns
    tail_lead = L - s_coil - head_lead
    if tail_lead < 4.0:
        raise ValueError(f"n_turns={n_turns} leaves a tail lead of {tail_lead:.2f} mm on a "
                         f"{L:g} mm worm; at most {(L - head_lead - 4.0) / s_turn:.2f} turns")
    phi_end = 2.0 * math.pi * n_turns

    def helix(phi):
        return np.array([c * (phi - phi_end / 2.0), radius * math.cos(phi),
                         radius * math.sin(phi)])

    def tangent(phi):
        t = np.array([c, -radius * math.sin(phi), radius * math.cos(phi)])
        return t / np.linalg.norm(t)

    wound = np.empty((n, 3))
    # n = 0: the straight worm touches the held one as deep as the coil's link midpoints do
    # (the chord midpoint of an arc of one rest length lies at R cos(pi l0 / s_turn)), so it
    # starts in contact; nothing presses it there once it slides.
    depth = (radius - radius * math.cos(math.pi * worm.edge_length / s_turn)
             if n_turns == 0 else 0.0)
    for k, s in enumerate(np.linspace(0.0, L, n)):
        if s < tail_lead:
            wound[k] = helix(0.0) - tangent(0.0) * (tail_lead - s)
            wound[k, 1] -= depth
        elif s <= tail_lead + s_coil:
            wound[k] = helix((s - tail_lead) / s_turn * 2.0 * math.pi)
        else:
            wound[k] = helix(phi_end) + tangent(phi_end) * (s - tail_lead - s_coil)
            wound[k, 1] -= depth
    held = np.zeros((n, 3))
    held[:, 0] = np.linspace(-L / 2.0, L / 2.0, n)
    info = {"radius": radius, "pitch": pitch, "phi_end": phi_end, "tail_lead": tail_lead,
            "tail_dir": -tangent(0.0)}
    return np.stack([held, wound]), tangent(phi_end), info


def _fidelity(name: str, friction: bool = True, dt_factor: float = 1.0):
    f = as_fidelity(name)
    return f.replace(noise=False, friction=friction, dt_factor=f.dt_factor * dt_factor,
                     name=f"{f.name}-quiet" + ("" if friction else "-nofriction")
                     + ("" if dt_factor == 1.0 else f"-dt{dt_factor:g}"))


class HeldPull:
    """A `Simulator` of `wound_pair` with worm 0 held and worm 1's head pulled with ``force``.

    ``back`` (uN) is a back tension: a constant force on worm 1's tail vertex along its lead,
    away from the coil -- the load on the slack side of a capstan. Only heads take commands, so
    it is applied as the impulse back dt added to the tail's momentum after every step (through
    `Simulator.current`); over the steps it is exactly a force ``back``."""

    def __init__(self, n_turns: float, force: float, fidelity: str = "paper",
                 friction: bool = True, dt_factor: float = 1.0, preset_name: str = PRESET,
                 back: float = 0.0, radius: float = RADIUS, pitch: float = PITCH):
        self.params = preset(preset_name)
        x, self.pull_dir, self.helix = wound_pair(n_turns, self.params.worm, radius, pitch)
        ic = InitialCondition(x, None, f"capstan_n{n_turns:g}")
        self.sim = Simulator(self.params, ic, scene="free",
                             fidelity=_fidelity(fidelity, friction, dt_factor), seed=0)
        sim = self.sim
        self.n_turns, self.force = float(n_turns), float(force)
        self._kick = float(back) * sim.dt / float(sim.mass[0]) * self.helix["tail_dir"]
        self._x0 = sim.current("x")[0].copy()
        self._hold_fields = [f for f in ("twist_angle", "twist_rate", "twist_acceleration")
                             if sim.current(f).ndim >= 2]
        self._twist0 = {f: sim.current(f)[0].copy() for f in self._hold_fields}
        t = self.pull_dir
        sim.set_head_command(0, 0.0, 0.0)
        sim.current("head_theta")[1] = math.atan2(t[1], t[0])
        sim.set_head_command(1, 0.0, force * math.hypot(t[0], t[1]), vertical=force * t[2])
        self.hold()

    def hold(self) -> None:
        """Put worm 0 back where it started, at rest (positions, velocity, acceleration, twist).

        Within a step the held worm takes part in the velocity solve like any worm (a vertex's
        share of one friction pair's impulse is zeta A c dt / (2 m) ~ 3 % of the sliding
        speed), so friction is slightly under-counted at the paper's dt; `pull` with
        ``dt_factor`` = 0.5 measures by how much."""
        s = self.sim
        s.current("x")[0] = self._x0
        s.current("v")[0] = 0.0
        s.current("a")[0] = 0.0
        for f in self._hold_fields:
            s.current(f)[0] = self._twist0[f]

    def step(self, n: int = 1) -> None:
        kick = self._kick.any()
        for _ in range(n):
            self.sim.step(1)
            self.hold()
            if kick:
                self.sim.current("v")[1, 0] += self._kick

    def head(self) -> float:
        """The pulled head's position along the pull, mm."""
        return float(self.sim.current("x")[1, -1] @ self.pull_dir)

    def friction_power(self) -> tuple[float, float, int]:
        """(P_f, zeta A sum c_ab) of the inter-worm pairs of eq. 7a now: the power the
        friction dissipates (uN mm/s) and its conductance (g/s), from the simulator's kernels.
        With friction off these are what eq. 7a would give, not forces that act."""
        sim, worm = self.sim, self.params.worm
        x, v = sim.current("x"), sim.current("v")
        S, C = sim.state, sim.consts
        pairs = np.ascontiguousarray(S.link_pairs[0, :S.n_link_pairs[0]])
        fa, fb, coef = fr.friction_pairs(x, pairs, C.h_link, C.rest_length)
        inter = (fa // x.shape[1]) != (fb // x.shape[1])
        fa, fb, coef = (np.ascontiguousarray(a[inter]) for a in (fa, fb, coef))
        zeta_area = worm.friction * worm.area
        power = fr.add_friction_forces(v, fa, fb, coef, zeta_area, np.zeros_like(v))
        return power, zeta_area * float(coef.sum()), int(inter.sum())

    def measure(self) -> dict:
        """Instantaneous quantities of worm 1 against the held worm."""
        sim, worm = self.sim, self.params.worm
        x = sim.positions
        S, C = sim.state, sim.consts
        power, conductance, pairs = self.friction_power()
        n = x.shape[1]
        edges = np.linalg.norm(np.diff(x[1], axis=0), axis=1)
        rest = S.rest_lengths[0, 1] if C.per_edge_rest else np.full(n - 1, C.rest_length)
        tension = C.stretching * (edges / rest - 1.0)
        mid = 0.5 * (x[1, 1:] + x[1, :-1])
        azimuth = np.unwrap(np.arctan2(mid[:, 2], mid[:, 1]))
        return {"t": sim.time, "head": float(x[1, -1] @ self.pull_dir),
                "friction_power": power, "conductance": conductance,
                "pairs": pairs, "tension": tension, "azimuth": azimuth,
                "lk": linking_number(x[0], x[1]),
                "clk": float(contact_link_matrix(list(x), worm.link_contact_radius)[0, 1]),
                "strain": float((edges / rest - 1.0).max())}


def pull(n_turns: float, force: float, fidelity: str = "paper", lengths: int = WINDOW,
         settle: float | None = None, t_max: float = T_MAX, every: int = RECORD_EVERY,
         friction: bool = True, dt_factor: float = 1.0, back: float = 0.0,
         radius: float = RADIUS, pitch: float = PITCH) -> dict:
    """One constant-force pull, summarised over a window of whole rest lengths of sliding.

    After ``settle`` seconds (None: ``SETTLE``, or ``SETTLE_FREE`` at n = 0, where only skin
    drag resists and the speed relaxes in m / (gamma_d A) = 0.09 s) the run goes on until the
    head has slid ``lengths`` rest lengths further (or ``t_max`` is reached: ``complete``
    False). Sliding by one rest length brings the discrete worm back onto the same vertex
    positions along the coil, so whole rest lengths average out the ripple of the speed as
    vertices pass the held worm's links. The speed is slide / time over the window; the
    friction power is averaged over its steps; pairs, contact link, strain and the tension
    profile over the frames taken every ``every`` steps in it."""
    t0 = time.process_time()
    rig = HeldPull(n_turns, force, fidelity, friction, dt_factor, back=back, radius=radius,
                   pitch=pitch)
    sim = rig.sim
    if settle is None:
        settle = SETTLE_FREE if n_turns == 0 else SETTLE
    every = max(1, int(round(every / dt_factor)))
    window = lengths * rig.params.worm.edge_length
    start = rig.measure()
    n_settle = int(round(settle / sim.dt))
    n_max = int(round(t_max / sim.dt))
    rig.step(n_settle)
    head0, time0 = rig.head(), sim.time
    powers, conductances, rows = [], [], []
    complete = False
    while sim.steps < n_max:
        rig.step(1)
        p, c, _ = rig.friction_power()
        powers.append(p)
        conductances.append(c)
        if (sim.steps - n_settle) % every == 0:
            rows.append(rig.measure())
        if rig.head() - head0 >= window:
            complete = True
            break
    if not rows:
        rows.append(rig.measure())
    slide, duration = rig.head() - head0, sim.time - time0
    v = slide / duration
    p_f = float(np.mean(powers))
    conductance = float(np.mean(conductances))
    # tension against the wrapped angle, binned over the window (the coil stays in place while
    # the worm runs through it): azimuth measured from the coil's entry, edges of the coil only
    phi_end = rig.helix["phi_end"]
    bins = np.arange(-0.5, phi_end / (math.pi / 4.0) + 1.5) * (math.pi / 4.0)
    sums, counts = np.zeros(len(bins) - 1), np.zeros(len(bins) - 1)
    for r in rows:
        az = r["azimuth"] - r["azimuth"][0]
        k = np.digitize(az, bins) - 1
        ok = (k >= 0) & (k < len(sums))
        np.add.at(sums, k[ok], r["tension"][ok])
        np.add.at(counts, k[ok], 1)
    centres = 0.5 * (bins[1:] + bins[:-1])
    keep = counts > 0
    return {
        "n_turns": float(n_turns), "force": float(force), "fidelity": fidelity,
        "friction": friction, "dt_factor": dt_factor, "lengths": lengths, "settle": settle,
        "back": float(back), "radius": radius, "pitch": pitch,
        "complete": complete, "window_s": duration, "slide_mm": slide,
        "steps": sim.steps, "substepped": sim.substepped,
        "cpu_s": time.process_time() - t0,
        "speed": v, "resistance": float(force / v) if v > 0 else math.inf,
        "friction_power": p_f, "friction_force": p_f / v if v > 0 else math.inf,
        "friction_share": p_f / (force * v) if v > 0 else math.nan,
        # eq. 7a for pure sliding at v: zeta A v sum c_ab
        "friction_sliding": conductance * v,
        "pairs": float(np.mean([r["pairs"] for r in rows])),
        "lk_start": start["lk"], "clk_start": start["clk"],
        "clk": float(np.mean([r["clk"] for r in rows])),
        "lk": float(np.mean([r["lk"] for r in rows])),
        "max_strain": float(max(r["strain"] for r in rows)),
        "tension_azimuth": centres[keep].tolist(),
        "tension": (sums[keep] / counts[keep]).tolist(),
    }


# ------------------------------------------------------------------ the pull-out force
def _key(**kw) -> str:
    return json.dumps(dict(kw, version=CACHE_VERSION), sort_keys=True)


class Cache:
    """Runs keyed by their arguments in one JSON file, rewritten atomically after each run."""

    def __init__(self, path):
        self.path = Path(path)
        self.runs = {}
        if self.path.is_file():
            self.runs = json.loads(self.path.read_text())

    def get(self, **kw):
        return self.runs.get(_key(**kw))

    def run(self, **kw) -> dict:
        key = _key(**kw)
        if key not in self.runs:
            self.runs[key] = pull(**kw)
            self.path.parent.mkdir(parents=True, exist_ok=True)
            tmp = self.path.with_suffix(".tmp")
            tmp.write_text(json.dumps(self.runs, indent=1))
            os.replace(tmp, self.path)
        return self.runs[key]


def pull_out(cache: Cache, n_turns: float, fidelity: str = "paper", v_star: float = V_STAR,
             lengths: int = WINDOW, friction: bool = True, dt_factor: float = 1.0,
             tol: float = SPEED_TOL, max_runs: int = 5, back: float = 0.0,
             radius: float = RADIUS, pitch: float = PITCH) -> dict:
    """F_out(v*): runs at constant F from F = q, each next F by a secant step in (log F, log v)
    through the last two (the first step assumes F proportional to v), until a run slides
    within ``tol`` of v*; F_out is log F interpolated at log v* between the two runs nearest
    v*. With eq. 7 the pull is close to proportional to the speed, so two or three runs do.

    Returns the run nearest v* with ``f_out``, ``f_fric`` (its eq. 7a part, P_f / v, scaled to
    v*), ``xi_q`` and ``speed_at_q`` (F / v and v at F = q), ``runs``, and ``unwound``: the coil
    lost all contact in the measured window (cLk 0 there although it started wound)."""
    q = preset(PRESET).drive.force
    kw = dict(n_turns=float(n_turns), fidelity=fidelity, lengths=lengths, friction=friction,
              dt_factor=dt_factor)
    # absent when at their defaults, so the cache keys stay as they were
    if back:
        kw["back"] = float(back)
    if (radius, pitch) != (RADIUS, PITCH):
        kw.update(radius=float(radius), pitch=float(pitch))
    # the search runs on the excess pull g = F - back (= F without a back tension), which
    # eq. 7 makes proportional to v; the capstan law would not, and the search does not care
    done = [cache.run(force=q + back, **kw)]

    def g(r):
        return r["force"] - back
    while abs(done[-1]["speed"] / v_star - 1.0) > tol and len(done) < max_runs:
        a = done[-1]
        if len(done) == 1:
            g_new = g(a) * v_star / a["speed"]
        else:
            b = done[-2]
            slope = ((math.log(a["speed"]) - math.log(b["speed"]))
                     / (math.log(g(a)) - math.log(g(b))))
            slope = slope if 0.3 < slope < 3.0 else 1.0      # far from g ~ v: plain scaling
            g_new = math.exp(math.log(g(a)) + (math.log(v_star) - math.log(a["speed"])) / slope)
        f = back + float(f"{float(np.clip(g_new, 0.02 * q, 8.0 * q)):.4g}")
        if any(r["force"] == f for r in done):
            break
        done.append(cache.run(force=f, **kw))
    near = sorted(done, key=lambda r: abs(math.log(r["speed"] / v_star)))
    b = near[0]
    f_out = back + g(b) * v_star / b["speed"]
    if len(near) > 1 and abs(math.log(near[1]["speed"] / b["speed"])) > 1e-9:
        a = near[1]
        la, lb = math.log(a["speed"]), math.log(b["speed"])
        w = (math.log(v_star) - la) / (lb - la)
        f_out = back + math.exp(math.log(g(a)) + w * (math.log(g(b)) - math.log(g(a))))
    at_q = done[0]
    out = dict(b)
    # with friction off, P_f would be what eq. 7a *would* dissipate: not a force that acts
    f_fric = b["friction_force"] * v_star / b["speed"] if friction else 0.0
    out.update(f_out=f_out, f_fric=f_fric,
               f_sliding=b["friction_sliding"] * v_star / b["speed"],
               xi_q=at_q["resistance"], xi=b["resistance"], speed_at_q=at_q["speed"],
               runs=len(done),
               unwound=bool(n_turns > 0 and b["clk_start"] > 0.3 and b["clk"] < 0.05),
               cpu_s=sum(r["cpu_s"] for r in done), steps=sum(r["steps"] for r in done),
               substepped=sum(r["substepped"] for r in done))
    return out


# ------------------------------------------------------------------ fits and report
def fit_laws(theta, force) -> dict:
    """Capstan (log F = log F_0 + mu theta) against linear (F = a + b theta), least squares.

    ``rms_*``: RMS relative residual |F_fit / F - 1| of each law; ``max_*``: RMS residual over
    max F (for profiles that start near zero); ``r2_log``: R^2 of the straight line in log F;
    ``r2_lin``: R^2 of the straight line in F."""
    theta, force = np.asarray(theta, float), np.asarray(force, float)
    mu, log_f0 = np.polyfit(theta, np.log(force), 1)
    exp_fit = np.exp(log_f0 + mu * theta)
    b, a = np.polyfit(theta, force, 1)
    lin_fit = a + b * theta

    def r2(y, fit):
        return float(1.0 - np.sum((y - fit) ** 2) / np.sum((y - y.mean()) ** 2))
    return {"mu": float(mu), "f0": float(math.exp(log_f0)), "a": float(a), "b": float(b),
            "r2_log": r2(np.log(force), np.log(exp_fit)), "r2_lin": r2(force, lin_fit),
            "rms_exp": float(np.sqrt(np.mean((exp_fit / force - 1.0) ** 2))),
            "rms_lin": float(np.sqrt(np.mean((lin_fit / force - 1.0) ** 2))),
            "max_exp": float(np.sqrt(np.mean((exp_fit - force) ** 2)) / force.max()),
            "max_lin": float(np.sqrt(np.mean((lin_fit - force) ** 2)) / force.max())}


def tension_laws(row) -> dict:
    """The tension along the coil of one run against the wrapped angle: linear vs exponential
    (capstan) fits over the coil's bins (azimuth 0 ... phi_end)."""
    phi = np.asarray(row["tension_azimuth"])
    T = np.asarray(row["tension"])
    coil = (phi >= 0.0) & (phi <= 2.0 * math.pi * row["n_turns"]) & (T > 0)
    return dict(fit_laws(phi[coil], T[coil]), phi=phi[coil].tolist(), T=T[coil].tolist())


def table(rows, v_star=V_STAR) -> str:
    head = (f"| fidelity | n | theta (rad) | cLk | Lk | contact pairs | F_out({v_star:g} mm/s) uN "
            f"| of it eq. 7a friction uN | zeta A v sum c uN | F/v at F = q (g/s) | v at q mm/s "
            f"| max strain | runs: steps | CPU s |\n|" + "---|" * 14)
    lines = [head]
    for r in rows:
        lines.append(f"| {r['fidelity']}{'' if r['friction'] else ' (friction off)'}"
                     f"{'' if r['dt_factor'] == 1 else ' dt x%g' % r['dt_factor']}"
                     f"{' (coil unwound)' if r.get('unwound') else ''} "
                     f"| {r['n_turns']:g} | {2 * math.pi * r['n_turns']:.2f} | {r['clk']:.2f} "
                     f"| {r['lk']:.2f} | {r['pairs']:.1f} | {r['f_out']:.2f} | {r['f_fric']:.2f} "
                     f"| {r['f_sliding']:.2f} | {r['xi_q']:.3f} | {r['speed_at_q']:.2f} "
                     f"| {r['max_strain']:.3f} | {r['runs']}: {r['steps']} | {r['cpu_s']:.1f} |")
    return "\n".join(lines)


def plot(rows, tension_row, path, back_rows=()) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    ncol = 3 if back_rows else 2
    fig, axes = plt.subplots(1, ncol, figsize=(4.6 * ncol, 3.8), dpi=90)
    ax, bx = axes[0], axes[1]
    for fid, mk in (("paper", "o"), ("fast", "s"), ("accurate", "^")):
        rs = [r for r in rows if r["fidelity"] == fid and r["friction"] and r["dt_factor"] == 1
              and not r["unwound"]]
        if not rs:
            continue
        th = np.array([2 * math.pi * r["n_turns"] for r in rs])
        ax.plot(th, [r["f_out"] for r in rs], mk + "-", label=f"pull F_out, {fid}")
        fr_rows = [(t, r["f_fric"]) for t, r in zip(th, rs) if r["f_fric"] > 0]
        if fid != "accurate" and fr_rows:
            ax.plot(*zip(*fr_rows), mk + "--", mfc="none", label=f"eq. 7a friction, {fid}")
    rs = [r for r in rows if r["fidelity"] == "paper" and r["friction"] and r["dt_factor"] == 1]
    coil = [r for r in rs if r["n_turns"] > 0]
    if len(coil) >= 2:
        th = np.array([2 * math.pi * r["n_turns"] for r in coil])
        fit = fit_laws(th, [r["f_out"] for r in coil])
        grid = np.linspace(0, th.max(), 50)
        ax.plot(grid, fit["a"] + fit["b"] * grid, "k:", lw=1, label="linear fit")
        ax.plot(grid, fit["f0"] * np.exp(fit["mu"] * grid), "r:", lw=1,
                label=f"capstan fit, mu = {fit['mu']:.2f}")
    ax.set_yscale("log")
    ax.set_xlabel("wrapped angle theta = 2 pi n (rad)")
    ax.set_ylabel("uN at 5 mm/s")
    ax.set_title("pull-out force against wraps")
    ax.legend(fontsize=7)
    if tension_row is not None:
        tl = tension_laws(tension_row)
        phi, T = np.array(tl["phi"]), np.array(tl["T"])
        bx.plot(phi, T, "o", ms=3, label=f"edge tension, n = {tension_row['n_turns']:g}")
        bx.plot(phi, tl["a"] + tl["b"] * phi, "k:", label="linear")
        bx.plot(phi, tl["f0"] * np.exp(tl["mu"] * phi), "r:",
                label=f"capstan T_0 exp(mu phi), mu = {tl['mu']:.2f}")
        bx.set_xlabel("wrapped angle from the coil's entry (rad)")
        bx.set_ylabel("tension EA strain (uN)")
        bx.set_title(f"tension along the coil (paper, {V_STAR:g} mm/s)")
        bx.legend(fontsize=7)
    if back_rows:
        cx = axes[2]
        paper = [r for r in rows if r["fidelity"] == "paper" and r["friction"]
                 and r["dt_factor"] == 1 and not r["unwound"] and r["n_turns"] > 0]
        coil = fit_laws([2 * math.pi * r["n_turns"] for r in paper], [r["f_out"] for r in paper])
        for n, colour in zip(sorted({n for n, _, _ in back_rows}), ("C0", "C3", "C2")):
            pts = sorted((tb, f) for m, tb, f in back_rows if m == n)
            tb = np.array([p[0] for p in pts])
            cx.plot(tb, [p[1] for p in pts], "o-", color=colour, label=f"n = {n:g}")
            grid = np.linspace(0, tb.max(), 20)
            cx.plot(grid, pts[0][1] + grid, ":", color=colour, lw=1)
            cap = math.exp(coil["mu"] * 2 * math.pi * n)
            cx.plot(grid[grid * cap <= 2.5 * max(p[1] for p in pts)],
                    (grid * cap)[grid * cap <= 2.5 * max(p[1] for p in pts)], "--",
                    color=colour, lw=1)
        cx.plot([], [], "k:", lw=1, label="F_out(0) + T_b (viscous)")
        cx.plot([], [], "k--", lw=1, label=f"T_b exp(mu theta), mu = {coil['mu']:.2f}")
        cx.set_xlabel("back tension on the tail T_b (uN)")
        cx.set_ylabel(f"F_out at {V_STAR:g} mm/s (uN)")
        cx.set_title("a load on the slack end (paper)")
        cx.legend(fontsize=7)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--turns", type=float, nargs="+", default=list(TURNS))
    ap.add_argument("--fidelity", nargs="+", default=list(FIDELITIES))
    ap.add_argument("--v-star", type=float, default=V_STAR)
    ap.add_argument("--lengths", type=int, default=WINDOW,
                    help="rest lengths of sliding measured per run")
    ap.add_argument("--controls", action="store_true",
                    help="also paper with friction off and at dt / 2 (n = 1, 2)")
    ap.add_argument("--sweep", action="store_true",
                    help="also F / v at F = q/2 ... 4 q for n = 1, 3 (paper): viscous or not")
    ap.add_argument("--back", action="store_true",
                    help="also F_out with a back tension T_b = q/4 ... 2 q on the tail (paper, "
                         "n = 1, 2, 3): capstan F_out / T_b fixed, or viscous F_out - T_b fixed")
    ap.add_argument("--geometry", action="store_true",
                    help="also F_out for other helix radii and pitches (paper, n = 1, 2, 3)")
    ap.add_argument("--quick", action="store_true",
                    help="paper, n = 0 1 2, windows of one rest length")
    ap.add_argument("--out", default="out/capstan/runs.json")
    ap.add_argument("--plot", default=None, help="write the figure here (PNG)")
    ap.add_argument("--markdown", default=None, help="write the table and fits here")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    if args.quick:
        args.turns, args.fidelity, args.lengths = [0.0, 1.0, 2.0], ["paper"], 1
    from tqdm import tqdm
    cache = Cache(args.out)
    jobs = [(fid, n, True, 1.0) for fid in args.fidelity for n in args.turns]
    if args.controls:
        jobs += [("paper", n, False, 1.0) for n in (1.0, 2.0)]
        jobs += [("paper", n, True, 0.5) for n in (1.0, 2.0)]
    rows = []
    for fid, n, friction, dtf in tqdm(jobs, unit="n", desc="capstan", disable=args.no_progress):
        rows.append(pull_out(cache, n, fid, args.v_star, args.lengths, friction, dtf))
    lines = [table(rows, args.v_star), ""]
    back_rows = []
    if args.sweep:
        q = preset(PRESET).drive.force
        lines += ["| n | F (uN) | v (mm/s) | F / v (g/s) | eq. 7a share of F | max strain |",
                  "|---|---|---|---|---|---|"]
        for n in SWEEP_TURNS:
            for m in tqdm(SWEEP_FORCES, desc=f"sweep n={n:g}", disable=args.no_progress):
                r = cache.run(n_turns=n, force=m * q, fidelity="paper", lengths=args.lengths,
                              friction=True, dt_factor=1.0)
                lines.append(f"| {n:g} | {m * q:.1f} | {r['speed']:.3f} | {r['resistance']:.3f} "
                             f"| {r['friction_share']:.3f} | {r['max_strain']:.3f} |")
        lines.append("")
    if args.back:
        q = preset(PRESET).drive.force
        lines += [f"| n | T_b (uN) | F_out({args.v_star:g} mm/s) uN | F_out - T_b | F_out / T_b "
                  f"| eq. 7a friction uN | contact pairs | max strain |",
                  "|---|---|---|---|---|---|---|---|"]
        for n in BACK_TURNS:
            base = [r for r in rows if r["fidelity"] == "paper" and r["friction"]
                    and r["dt_factor"] == 1 and r["n_turns"] == n]
            if base:
                back_rows.append((n, 0.0, base[0]["f_out"]))
            for m in tqdm(BACK_LOADS, desc=f"back n={n:g}", disable=args.no_progress):
                r = pull_out(cache, n, "paper", args.v_star, args.lengths, back=m * q)
                back_rows.append((n, m * q, r["f_out"]))
                lines.append(f"| {n:g} | {m * q:.2f} | {r['f_out']:.2f} | "
                             f"{r['f_out'] - m * q:.2f} | {r['f_out'] / (m * q):.3f} | "
                             f"{r['f_fric']:.2f} | {r['pairs']:.1f} | {r['max_strain']:.3f} |")
            if base:
                lines.append(f"| {n:g} | 0 | {base[0]['f_out']:.2f} | {base[0]['f_out']:.2f} | -- "
                             f"| {base[0]['f_fric']:.2f} | {base[0]['pairs']:.1f} "
                             f"| {base[0]['max_strain']:.3f} |")
        lines.append("")
    if args.geometry:
        lines += [f"| radius (mm) | pitch (mm) | F_out({args.v_star:g} mm/s) uN, n = 1, 2, 3 "
                  f"| eq. 7a friction uN | contact pairs | cLk | steps per turn (uN) "
                  f"| F(2) / F(1), F(3) / F(2) (capstan: equal) |",
                  "|---|---|---|---|---|---|---|---|"]
        geo = [(RADIUS, PITCH)] + list(GEOMETRIES)
        for radius, pitch in tqdm(geo, desc="geometry", disable=args.no_progress):
            rs = [pull_out(cache, n, "paper", args.v_star, args.lengths, radius=radius,
                           pitch=pitch) for n in (1.0, 2.0, 3.0)]
            f = [r["f_out"] for r in rs]

            def cells(key, fmt):
                return ", ".join(format(r[key], fmt) for r in rs)
            lines.append(f"| {radius:g} | {pitch:g} | {cells('f_out', '.2f')} "
                         f"| {cells('f_fric', '.2f')} | {cells('pairs', '.1f')} "
                         f"| {cells('clk', '.2f')} | {f[1] - f[0]:.2f}, {f[2] - f[1]:.2f} "
                         f"| {f[1] / f[0]:.3f}, {f[2] / f[1]:.3f} |")
        lines.append("")
    for fid in args.fidelity:
        rs = [r for r in rows if r["fidelity"] == fid and r["friction"] and r["dt_factor"] == 1
              and not r["unwound"]]
        for what, subset in (("f_out", rs), ("f_out", [r for r in rs if r["n_turns"] > 0]),
                             ("f_fric", [r for r in rs if r["n_turns"] > 0])):
            if len(subset) < 3:
                continue
            subset = [r for r in subset if r[what] > 0]
            if len(subset) < 3:
                continue
            th = [2 * math.pi * r["n_turns"] for r in subset]
            f = fit_laws(th, [r[what] for r in subset])
            turns = ", ".join(f"{r['n_turns']:g}" for r in subset)
            lines.append(f"{fid} {what} over n = {turns}: "
                         f"capstan mu_eff = {f['mu']:.3f} /rad (F_0 = {f['f0']:.2f} uN), "
                         f"R^2 of log F = {f['r2_log']:.4f}, rms rel. residual "
                         f"{f['rms_exp']:.3f}; linear F = {f['a']:.2f} + {f['b']:.3f} theta uN, "
                         f"R^2 = {f['r2_lin']:.4f}, rms rel. residual {f['rms_lin']:.3f}")
    paper_rows = [r for r in rows if r["fidelity"] == "paper" and r["friction"]
                  and r["dt_factor"] == 1]
    tension_row = max(paper_rows, key=lambda r: r["n_turns"]) if paper_rows else None
    if tension_row is not None and tension_row["n_turns"] >= 1:
        tl = tension_laws(tension_row)
        lines.append(f"tension along the coil, paper, n = {tension_row['n_turns']:g} at "
                     f"{tension_row['force']:.3g} uN (T from {tl['T'][0]:.2f} to {tl['T'][-1]:.2f} "
                     f"uN): capstan T_0 exp(mu phi) mu = {tl['mu']:.3f} /rad, T_0 = "
                     f"{tl['f0']:.3f} uN, rms residual / T_max {tl['max_exp']:.3f}; linear "
                     f"{tl['a']:.2f} + {tl['b']:.3f} phi uN, rms residual / T_max "
                     f"{tl['max_lin']:.3f}")
    every_run = list(cache.runs.values())
    lines.append(f"CPU of every run in {cache.path} (as measured when it ran): "
                 f"{sum(r['cpu_s'] for r in every_run):.1f} s over {len(every_run)} runs, "
                 f"{sum(r['steps'] for r in every_run)} steps, "
                 f"{sum(r['substepped'] for r in every_run)} substepped")
    text = "\n".join(lines)
    print(text)
    if args.markdown:
        Path(args.markdown).parent.mkdir(parents=True, exist_ok=True)
        Path(args.markdown).write_text(text + "\n")
    if args.plot:
        plot(rows, tension_row, args.plot, back_rows)


if __name__ == "__main__":
    main()
