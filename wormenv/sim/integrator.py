"""Time stepping: explicit positions, the new velocity from one implicit solve (eq. 6a).

The discrete equation of motion of vertex k of a worm (lumped over a length l_k = l0 for every
vertex, the ends included, as the authors' code does) is

    m_k dv_k/dt = F_k(x) - gamma_d A l_k v_k + (eta A / l0) sum_{j~k} (v_j - v_k) - friction,

with m_k = rho A l_k: skin drag, the viscous term eta A v'' as a graph Laplacian along the worm
(zero viscous force flux through the free ends, the boundary condition F_tot = 0 of sec. 2.2.1)
and the inter-worm friction of eq. 7a, -zeta A c_ab (v_a - v_b) between vertex pairs. Together
the dissipation is C v with C symmetric positive semi-definite.

The scheme (the authors' shape, velocity Verlet with the dissipation implicit):

    x' = x + dt v + dt^2 a / 2
    (M + dt C / 2) v' = M (v + dt a / 2) + dt F(x') / 2
    a' = 2 (v' - v) / dt - a              (= M^{-1} (F(x') - C v'))

It is second order, symplectic when C = 0, and unconditionally stable in the dissipation; the
position update is explicit, so dt must resolve the fastest elastic and contact oscillation
(`stability_bound`).

The solve. Without friction M + dt C / 2 is one tridiagonal matrix per worm, the same for each
coordinate and each worm: it is factored once and every step costs one Thomas back-substitution.
Friction couples worms; three solvers (`Fidelity.integrator`):

- ``implicit-cg``: conjugate gradients on the whole SPD system, preconditioned by the per-worm
  tridiagonal matrix with the friction's diagonal added, warm-started from v + dt a, run to a
  relative residual (the reference);
- ``implicit-sweeps``: the same iteration for a fixed number of steps;
- ``implicit-lagged``: friction's diagonal implicit and its coupling between the two worms'
  vertices at the old velocity v (`lagged_coupling_solve`), one tridiagonal solve per worm.

Dynamic twist (eq. 6b) is stepped by the same scheme per edge (`twist_velocity_solve`): angle
explicit, twist rate implicit in the twist drag and the viscous twist operator, one tridiagonal
solve per worm whose off-diagonals follow the worm's bends.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from wormenv.sim.elastic import edge_pair


# --- the discretisation ---------------------------------------------------------------------
def vertex_lengths(n_vertices: int, edge_length: float) -> np.ndarray:
    """l_k, the length of worm each vertex stands for: l0 everywhere (n_vertices,).

    The Voronoi choice (l0 / 2 at the two ends) halves the mass of the head vertex, which carries
    the drive and meets other heads head-on: its contact oscillation is then sqrt(2) faster
    and the paper's dt sits at the edge of stability (a head-on collision of two heads blew up
    one run in five at paper-slow). With l0 at the ends, as in the authors' code, the ends are
    no stiffer than the interior; the worm is 1/41 heavier.
    """
    return np.full(n_vertices, float(edge_length))


def stability_bound(worm, wall_stiffness: float = 0.0, vertex_contact: bool = False,
                    mass_scale: float = 1.0, contact_model: str = "paper",
                    stiff_implicit: bool = False) -> float:
    """The largest dt (s) for which the explicit position update stays stable.

    Velocity Verlet is stable for omega_max dt < 2. A vertex of mass m = rho A l0 is held by two
    stretching springs EA / l0 (the chain's top mode has omega^2 = 4 EA / (l0 m)), the wall
    (``wall_stiffness``) and link-link contact at the onset of overlap: one pair's force
    w dV/dp (sec. 2.2.1, w ~ l0^2) has stiffness K l0^2 / (2 h_eff) in the separation. The
    ``paper`` model splits it half and half over the four end vertices and is counted once per
    vertex: the bound then admits the authors' dt of 0.373 ms (paper-slow: 0.418 ms), which is
    the definition of the reference run. It is not a strict bound: every vertex is an end of two
    links, so when two worms lying side by side move against each other each pair's separation
    changes by twice a vertex's displacement, the mode has omega^2 = 2 k_c / m (a
    finite-difference Hessian of two parallel worms agrees to 1 %) and omega dt reaches about
    2.16 at the paper's dt (counting it twice would give a bound of 0.32 ms and refuse the
    authors' step). In 8-worm runs the exact omega_max dt of the whole system, sampled every
    10 frames, stayed at 0.8-2.0; the steps that go beyond are caught by the run-time retry
    in substeps below. With the ``whole`` end rule (``Fidelity.end_force``) a worm's end vertex
    takes twice its share of its link's contact force and reaches omega dt ~ 2.3 in contact;
    17-18 of 640 000 steps needed the retry over 16 reference runs, 2 with the authors' rule
    (``concatenated``, which doubles the share at the joined array's two ends only). The ``segment`` model can put a pair's whole force on one vertex
    (closest point at a link end), and a vertex at a crossing is the closest point of up to
    four pairs: counted four times.
    Vertex contact adds K l0^2 / (2 h_eff,v). Deep overlaps stiffen the contact by
    1 + 3 p0 p^2; a step that goes there is caught at run time and retried in substeps
    (`Simulator`, `Fidelity.substeps`).

    With ``stiff_implicit`` (``Fidelity.stiff_terms = "linear-implicit"``) stretching and
    contact (and soft walls) are in the velocity solve, and what is left explicit bounds dt:
    the bending chain's top mode, 16 E_b I / l0^3 per vertex (omega dt = 0.12 at paper-slow's
    dt), or the twist angles' top mode, omega^2 = 4 mu_b J / (rho J l0^2) (0.15), whichever
    is faster (counted whether or not twist is on): about 13 times paper-slow's dt.
    """
    l0 = worm.edge_length
    mass = worm.density * worm.area * l0 * mass_scale
    if stiff_implicit:
        k_bend = 16.0 * worm.bending_stiffness / l0 ** 3
        omega2 = k_bend / mass
        omega2_twist = 4.0 * worm.twisting_stiffness / (worm.density * worm.polar_moment
                                                        * l0 * l0 * mass_scale)
        return 2.0 / math.sqrt(max(omega2, omega2_twist))
    k_stretch = worm.stretching_stiffness / l0
    pairs = {"paper": 1.0, "segment": 4.0, "none": 0.0}[contact_model]
    k_contact = pairs * worm.contact_stiffness * l0 ** 2 / (2.0 * worm.link_contact_radius)
    if vertex_contact:
        k_contact += worm.contact_stiffness * l0 ** 2 / (2.0 * worm.vertex_contact_radius)
    omega2 = (4.0 * k_stretch + wall_stiffness + k_contact) / mass
    return 2.0 / math.sqrt(omega2)


class Dissipation:
    """M, the per-worm tridiagonal M + dt C_worm / 2 and its factorisation, for one dt.

    All worms have the same mesh, so one factorisation serves every worm and coordinate.
    """

    def __init__(self, worm, n_vertices: int, edge_length: float, dt: float):
        self.dt = float(dt)
        lengths = vertex_lengths(n_vertices, edge_length)
        self.mass = worm.density * worm.area * lengths                       # (n,)
        self.drag = worm.skin_drag * worm.area * lengths                     # (n,)
        self.viscous = worm.viscosity * worm.area / edge_length              # per edge
        degree = np.full(n_vertices, 2.0)
        degree[0] = degree[-1] = 1.0
        half = 0.5 * self.dt
        self.diag = self.mass + half * (self.drag + self.viscous * degree)   # (n,)
        self.off = np.full(n_vertices - 1, -half * self.viscous)            # (n - 1,)
        self.c_prime, self.inv_denom = thomas_factor(self.diag, self.off)


# --- kernels --------------------------------------------------------------------------------
@njit(cache=True)
def advance_positions(x, v, a, dt, x_out):
    """x' = x + dt v + dt^2 a / 2 into ``x_out``; returns the largest vertex displacement."""
    half_dt2 = 0.5 * dt * dt
    worst = 0.0
    for w in range(x.shape[0]):
        for k in range(x.shape[1]):
            d2 = 0.0
            for c in range(3):
                d = dt * v[w, k, c] + half_dt2 * a[w, k, c]
                x_out[w, k, c] = x[w, k, c] + d
                d2 += d * d
            if not d2 <= worst:      # also catches NaN
                worst = d2 if d2 == d2 else np.inf
    return math.sqrt(worst)


@njit(cache=True)
def largest_displacement(x, y):
    """max_k |y_k - x_k| over all vertices (inf if a coordinate is NaN)."""
    worst = 0.0
    for w in range(x.shape[0]):
        for k in range(x.shape[1]):
            d2 = 0.0
            for c in range(3):
                d = y[w, k, c] - x[w, k, c]
                d2 += d * d
            if not d2 <= worst:
                worst = d2 if d2 == d2 else np.inf
    return math.sqrt(worst)


@njit(cache=True)
def velocity_rhs(mass, v, a, forces, dt, rhs):
    """b = M (v + dt a / 2) + dt F / 2."""
    half = 0.5 * dt
    for w in range(v.shape[0]):
        for k in range(v.shape[1]):
            for c in range(3):
                rhs[w, k, c] = mass[k] * (v[w, k, c] + half * a[w, k, c]) + half * forces[w, k, c]


@njit(cache=True)
def thomas_factor(diag, off):
    """Factor a symmetric tridiagonal matrix: c'_k and 1 / (d_k - off_{k-1} c'_{k-1})."""
    n = diag.shape[0]
    c_prime = np.zeros(n)
    inv_denom = np.zeros(n)
    inv_denom[0] = 1.0 / diag[0]
    for k in range(n - 1):
        c_prime[k] = off[k] * inv_denom[k]
        inv_denom[k + 1] = 1.0 / (diag[k + 1] - off[k] * c_prime[k])
    return c_prime, inv_denom


@njit(cache=True)
def tridiagonal_solve(c_prime, inv_denom, off, rhs, out):
    """Solve the factored per-worm tridiagonal system for every worm and coordinate.

    The three coordinates run in one loop: three independent recurrences instead of one keeps
    the processor busy while each waits on the previous vertex.
    """
    n_worms, n = rhs.shape[0], rhs.shape[1]
    for w in range(n_worms):
        i0 = inv_denom[0]
        y0 = rhs[w, 0, 0] * i0
        y1 = rhs[w, 0, 1] * i0
        y2 = rhs[w, 0, 2] * i0
        out[w, 0, 0] = y0
        out[w, 0, 1] = y1
        out[w, 0, 2] = y2
        for k in range(1, n):
            o = off[k - 1]
            ik = inv_denom[k]
            y0 = (rhs[w, k, 0] - o * y0) * ik
            y1 = (rhs[w, k, 1] - o * y1) * ik
            y2 = (rhs[w, k, 2] - o * y2) * ik
            out[w, k, 0] = y0
            out[w, k, 1] = y1
            out[w, k, 2] = y2
        for k in range(n - 2, -1, -1):
            cp = c_prime[k]
            y0 = out[w, k, 0] - cp * y0
            y1 = out[w, k, 1] - cp * y1
            y2 = out[w, k, 2] - cp * y2
            out[w, k, 0] = y0
            out[w, k, 1] = y1
            out[w, k, 2] = y2


@njit(cache=True)
def factor_per_worm(diag, off, c_prime, inv_denom):
    """Thomas factorisation of each worm's tridiagonal (diagonal ``diag[w]``, shared ``off``)."""
    n_worms, n = diag.shape[0], diag.shape[1]
    for w in range(n_worms):
        inv_denom[w, 0] = 1.0 / diag[w, 0]
        for k in range(n - 1):
            c_prime[w, k] = off[k] * inv_denom[w, k]
            inv_denom[w, k + 1] = 1.0 / (diag[w, k + 1] - off[k] * c_prime[w, k])


@njit(cache=True)
def tridiagonal_solve_per_worm(c_prime, inv_denom, off, rhs, out):
    """`tridiagonal_solve` with one factorisation per worm ((N, n) ``c_prime``, ``inv_denom``)."""
    for w in range(rhs.shape[0]):
        tridiagonal_solve(c_prime[w], inv_denom[w], off, rhs[w:w + 1], out[w:w + 1])


@njit(cache=True)
def friction_apply(flat_a, flat_b, coef, scale, v, out):
    """out += scale * C_f v, with C_f the friction Laplacian: coef (v_a - v_b) on a, minus on b."""
    n = v.shape[1]
    for p in range(flat_a.shape[0]):
        wa, ka = flat_a[p] // n, flat_a[p] % n
        wb, kb = flat_b[p] // n, flat_b[p] % n
        s = scale * coef[p]
        for c in range(3):
            f = s * (v[wa, ka, c] - v[wb, kb, c])
            out[wa, ka, c] += f
            out[wb, kb, c] -= f


@njit(cache=True)
def _tridiagonal_apply(diag0, off, p, w, out):
    """out[w] = T p[w] for worm w: the symmetric tridiagonal (diagonal diag0, off-diagonal
    off) that every worm shares, on each coordinate."""
    n = p.shape[1]
    for k in range(n):
        for c in range(3):
            s = diag0[k] * p[w, k, c]
            if k > 0:
                s += off[k - 1] * p[w, k - 1, c]
            if k < n - 1:
                s += off[k] * p[w, k + 1, c]
            out[w, k, c] = s


@njit(cache=True)
def _apply_system(diag0, off, flat_a, flat_b, coef, scale, p, out):
    """out = (M + dt C / 2) p: the per-worm tridiagonal plus the friction Laplacian."""
    for w in range(p.shape[0]):
        _tridiagonal_apply(diag0, off, p, w, out)
    friction_apply(flat_a, flat_b, coef, scale, p, out)


@njit(cache=True)
def _dot(a, b):
    s = 0.0
    fa = a.ravel()
    fb = b.ravel()
    for i in range(fa.shape[0]):
        s += fa[i] * fb[i]
    return s


@njit(cache=True)
def pcg_solve(diag0, off, flat_a, flat_b, coef, scale, rhs, x, tol, max_iter, fixed,
              work, pdiag, scratch):
    """Preconditioned CG for (M + dt C / 2) x = rhs, warm-started from ``x`` (updated in place).

    The preconditioner is the per-worm tridiagonal with the friction diagonal added (a block
    Jacobi over worms), factored once per call. With ``fixed`` it runs exactly ``max_iter``
    iterations (the sweeps variant); otherwise it stops when |r| <= tol |rhs|. Returns the
    iterations used, or -1 if the tolerance was not reached.
    ``work`` is (4, N, n, 3) scratch; ``pdiag`` (N, n); ``scratch`` (2, N, n).
    """
    n_worms, n = rhs.shape[0], rhs.shape[1]
    r = work[0]
    z = work[1]
    p = work[2]
    q = work[3]
    for w in range(n_worms):
        for k in range(n):
            pdiag[w, k] = diag0[k]
    for i in range(flat_a.shape[0]):
        s = scale * coef[i]
        pdiag[flat_a[i] // n, flat_a[i] % n] += s
        pdiag[flat_b[i] // n, flat_b[i] % n] += s
    factor_per_worm(pdiag, off, scratch[0], scratch[1])
    _apply_system(diag0, off, flat_a, flat_b, coef, scale, x, q)
    fr = r.ravel()
    fq = q.ravel()
    fb = rhs.ravel()
    for i in range(fr.shape[0]):
        fr[i] = fb[i] - fq[i]
    b_norm = math.sqrt(_dot(rhs, rhs))
    threshold = tol * b_norm
    if not fixed and math.sqrt(_dot(r, r)) <= threshold:
        return 0
    tridiagonal_solve_per_worm(scratch[0], scratch[1], off, r, z)
    fz = z.ravel()
    fp = p.ravel()
    fx = x.ravel()
    for i in range(fp.shape[0]):
        fp[i] = fz[i]
    rz = _dot(r, z)
    for it in range(1, max_iter + 1):
        _apply_system(diag0, off, flat_a, flat_b, coef, scale, p, q)
        pq = _dot(p, q)
        if pq <= 0.0:
            return it - 1 if fixed else -1
        step = rz / pq
        for i in range(fx.shape[0]):
            fx[i] += step * fp[i]
            fr[i] -= step * fq[i]
        if not fixed and math.sqrt(_dot(r, r)) <= threshold:
            return it
        tridiagonal_solve_per_worm(scratch[0], scratch[1], off, r, z)
        rz_new = _dot(r, z)
        beta = rz_new / rz
        rz = rz_new
        for i in range(fp.shape[0]):
            fp[i] = fz[i] + beta * fp[i]
    return max_iter if fixed else -1


@njit(cache=True)
def finish_step(v_new, v, a, dt, a_out):
    """a' = 2 (v' - v) / dt - a; returns False if any velocity or acceleration is not finite."""
    inv = 2.0 / dt
    ok = True
    for w in range(v.shape[0]):
        for k in range(v.shape[1]):
            for c in range(3):
                val = inv * (v_new[w, k, c] - v[w, k, c]) - a[w, k, c]
                a_out[w, k, c] = val
                if not (math.isfinite(val) and math.isfinite(v_new[w, k, c])):
                    ok = False
    return ok


@njit(cache=True)
def warm_start(v, a, dt, out):
    """v + dt a: the velocity extrapolated one step, the CG's initial guess."""
    for w in range(v.shape[0]):
        for k in range(v.shape[1]):
            for c in range(3):
                out[w, k, c] = v[w, k, c] + dt * a[w, k, c]


@njit(cache=True)
def kinetic_energy(mass, v):
    """sum_k m_k |v_k|^2 / 2, nJ."""
    e = 0.0
    for w in range(v.shape[0]):
        for k in range(v.shape[1]):
            e += 0.5 * mass[k] * (v[w, k, 0] ** 2 + v[w, k, 1] ** 2 + v[w, k, 2] ** 2)
    return e


@njit(cache=True)
def add_force_noise(amplitude, xi, forces):
    """forces += amplitude_k xi: white force noise, amplitude_k = sqrt(2 D_b l_k / dt)."""
    for w in range(forces.shape[0]):
        for k in range(forces.shape[1]):
            for c in range(3):
                forces[w, k, c] += amplitude[k] * xi[w, k, c]


@njit(cache=True)
def lagged_coupling_solve(diag0, off, flat_a, flat_b, coef, scale, v, rhs, pdiag, scratch, out):
    """(M + dt C_worm / 2 + s D) v' = rhs + s A v: friction's diagonal implicit, its coupling lagged.

    The friction Laplacian is L = D - A (D: each vertex's sum of coefficients c_ab, A: the
    coupling to the other worm's vertex), s = dt/2 zeta A. Taking all of L at the old velocity
    (the scheme before 2026-12-18) is stable only while s D / m < 1/2 (for a pair, the relative
    velocity and the scheme's acceleration follow a 2 x 2 map with determinant 2 s c / m), and
    c_ab = l0^2 / |x_a - x_b|^2 grows without bound as two vertices close in: at the paper's
    dt, zeta A dt / m = 0.10, so any vertex whose coefficients sum beyond ~10 (a single
    partner within 0.31 mm, as where a head crosses another worm steeply and the authors'
    weight |e_i . e_j| barely pushes) made `fast` blow up. With D implicit the same map has
    determinant s c / (m + s c) < 1 and stays stable for every c (Jury's conditions hold for
    any s c / m > 0). ``rhs`` is overwritten; ``pdiag`` (N, n) and ``scratch`` (2, N, n) are
    workspace.
    """
    n_worms, n = v.shape[0], v.shape[1]
    for w in range(n_worms):
        for k in range(n):
            pdiag[w, k] = diag0[k]
    for i in range(flat_a.shape[0]):
        wa, ka = flat_a[i] // n, flat_a[i] % n
        wb, kb = flat_b[i] // n, flat_b[i] % n
        g = scale * coef[i]
        pdiag[wa, ka] += g
        pdiag[wb, kb] += g
        for c in range(3):
            rhs[wa, ka, c] += g * v[wb, kb, c]
            rhs[wb, kb, c] += g * v[wa, ka, c]
    factor_per_worm(pdiag, off, scratch[0], scratch[1])
    tridiagonal_solve_per_worm(scratch[0], scratch[1], off, rhs, out)


@njit(cache=True)
def solve_velocity(integrator, mass, c_prime, inv_denom, diag, off, friction_scale, tol,
                   max_iter, sweeps, v, a, forces, dt, fa, fb, coef, rhs, work, pdiag, scratch,
                   v_out):
    """v' of the scheme into ``v_out``: the one velocity solve of the step (module docstring).

    ``integrator`` 0 ``implicit-cg``, 1 ``implicit-sweeps``, 2 ``implicit-lagged``; (``fa``,
    ``fb``, ``coef``) the friction pairs of `friction.friction_pairs` (empty without friction);
    ``friction_scale`` = dt/2 zeta A. Without friction pairs every integrator is the direct
    per-worm tridiagonal solve. Returns the CG iterations (0 for a direct solve, -1 if the
    tolerance was missed). ``rhs`` (N, n, 3), ``work`` (4, N, n, 3), ``pdiag`` (N, n),
    ``scratch`` (2, N, n) are workspace.
    """
    velocity_rhs(mass, v, a, forces, dt, rhs)
    if fa.shape[0] == 0:
        tridiagonal_solve(c_prime, inv_denom, off, rhs, v_out)
        return 0
    if integrator == 2:
        lagged_coupling_solve(diag, off, fa, fb, coef, friction_scale, v, rhs, pdiag, scratch,
                              v_out)
        return 0
    fixed = integrator == 1
    n_worms, n = v.shape[0], v.shape[1]
    # Friction couples only the worms it touches: the system is block diagonal over the rest.
    # Worms without a friction pair are solved exactly by their tridiagonal; the CG runs on the
    # coupled worms alone, compacted, to the same relative tolerance of their own right-hand side.
    slot = np.full(n_worms, -1, dtype=np.int64)
    m = 0
    for i in range(fa.shape[0]):
        for flat in (fa[i], fb[i]):
            w = flat // n
            if slot[w] < 0:
                slot[w] = m
                m += 1
    if m == n_worms:
        warm_start(v, a, dt, v_out)
        return pcg_solve(diag, off, fa, fb, coef, friction_scale, rhs, v_out, tol,
                         sweeps if fixed else max_iter, fixed, work, pdiag, scratch)
    rhs_c = np.empty((m, n, 3))
    v_c = np.empty((m, n, 3))
    for w in range(n_worms):
        k = slot[w]
        if k < 0:
            tridiagonal_solve(c_prime, inv_denom, off, rhs[w:w + 1], v_out[w:w + 1])
        else:
            rhs_c[k] = rhs[w]
            warm_start(v[w:w + 1], a[w:w + 1], dt, v_c[k:k + 1])
    fa_c = np.empty_like(fa)
    fb_c = np.empty_like(fb)
    for i in range(fa.shape[0]):
        fa_c[i] = slot[fa[i] // n] * n + fa[i] % n
        fb_c[i] = slot[fb[i] // n] * n + fb[i] % n
    iters = pcg_solve(diag, off, fa_c, fb_c, coef, friction_scale, rhs_c, v_c, tol,
                      sweeps if fixed else max_iter, fixed, np.empty((4, m, n, 3)),
                      np.empty((m, n)), np.empty((2, m, n)))
    for w in range(n_worms):
        if slot[w] >= 0:
            v_out[w] = v_c[slot[w]]
    return iters


# --- dynamic twist (eq. 6b) -------------------------------------------------------------------
@njit(cache=True)
def twist_velocity_solve(x, omega, alpha, torques, inertia, drag, viscous, dt, omega_out,
                         diag, off, rhs):
    """The twist rate of the same scheme: (I + dt C_tw / 2) w' = I (w + dt a_w / 2) + dt tau / 2.

    Per edge: I = rho J l0, drag gamma_d J l0, and the viscous twist operator of eq. 6b between
    neighbouring edges (``twist.twist_viscous_torques``): eta J / l0 on the diagonal per
    neighbour and -eta J cos(phi_i) / l0 off it, phi_i the turning angle at the vertex between.
    One tridiagonal solve per worm; ``diag``, ``rhs`` (n_edges,), ``off`` (n_edges - 1,) scratch.
    """
    n_worms, n_edges = omega.shape[0], omega.shape[1]
    half = 0.5 * dt
    for w in range(n_worms):
        for e in range(n_edges):
            diag[e] = inertia + half * drag
            rhs[e] = inertia * (omega[w, e] + half * alpha[w, e]) + half * torques[w, e]
        for i in range(1, n_edges):
            a0, a1, a2, b0, b1, b2, la, lb = edge_pair(x, w, i)
            cos_phi = (a0 * b0 + a1 * b1 + a2 * b2) / (la * lb) if la * lb > 0.0 else 1.0
            g = half * viscous
            diag[i - 1] += g
            diag[i] += g
            off[i - 1] = -g * cos_phi
        # Thomas, in place: forward elimination then back substitution
        for e in range(1, n_edges):
            m = off[e - 1] / diag[e - 1]
            diag[e] -= m * off[e - 1]
            rhs[e] -= m * rhs[e - 1]
        omega_out[w, n_edges - 1] = rhs[n_edges - 1] / diag[n_edges - 1]
        for e in range(n_edges - 2, -1, -1):
            omega_out[w, e] = (rhs[e] - off[e] * omega_out[w, e + 1]) / diag[e]


@njit(cache=True)
def advance_angles(theta, omega, alpha, dt, out):
    """theta' = theta + dt omega + dt^2 alpha / 2."""
    half_dt2 = 0.5 * dt * dt
    for w in range(theta.shape[0]):
        for e in range(theta.shape[1]):
            out[w, e] = theta[w, e] + dt * omega[w, e] + half_dt2 * alpha[w, e]


@njit(cache=True)
def finish_twist(omega_new, omega, alpha, dt, alpha_out):
    """a_w' = 2 (w' - w) / dt - a_w; False if anything is not finite."""
    inv = 2.0 / dt
    ok = True
    for w in range(omega.shape[0]):
        for e in range(omega.shape[1]):
            val = inv * (omega_new[w, e] - omega[w, e]) - alpha[w, e]
            alpha_out[w, e] = val
            if not (math.isfinite(val) and math.isfinite(omega_new[w, e])):
                ok = False
    return ok


# --- the linearly implicit stiff terms (Fidelity.stiff_terms = "linear-implicit") ---------------
# With the stiffness K (the positive semi-definite Hessian of the stiff energies at x',
# `elastic.stretching_stiffness`, `contact.*_stiffness`) the step's kick takes the force at the
# next position linearised, F(x') - theta dt K v_{n+3/2}, where v_{n+3/2} = v_half' = 2 v' - v_half
# is the velocity the next position update uses (theta = 1: backward Euler's linearisation):
#
#     (M + dt C / 2 + theta dt^2 K) v' = M v_half + dt F(x') / 2 + (theta dt^2 / 2) K v_half,
#     v_half = v + dt a / 2,
#
# and a' = 2 (v' - v) / dt - a as before. On a spring of stiffness k the step's amplification
# has |z|^2 = 1 / (1 + theta (omega dt)^2) (theta = 1), so every stiff mode is damped and none
# grows at any dt, and where the true stiffness exceeds K (the dropped parts, the end rules'
# doubled forces) the scheme stays stable up to twice K (Jury's conditions:
# (omega dt)^2 (k_true / k - 2 theta) < 4). The price is a damping of the K-modes at a rate
# theta omega^2 dt / 2: along each worm an added viscosity theta dt EA per edge (equal to the
# eta of the preset at its dt and theta = 1), and a normal dashpot theta dt k in each contact.

@njit(cache=True)
def _stretch_apply(springs, tangents, scale, p, out, worms):
    """out += scale K_s p for the worms listed: each edge k t t^T on p_k - p_{k+1}."""
    for ii in range(worms.shape[0]):
        w = worms[ii]
        for e in range(springs.shape[1]):
            t0, t1, t2 = tangents[w, e, 0], tangents[w, e, 1], tangents[w, e, 2]
            s = scale * springs[w, e] * (t0 * (p[w, e, 0] - p[w, e + 1, 0])
                                         + t1 * (p[w, e, 1] - p[w, e + 1, 1])
                                         + t2 * (p[w, e, 2] - p[w, e + 1, 2]))
            out[w, e, 0] += s * t0
            out[w, e, 1] += s * t1
            out[w, e, 2] += s * t2
            out[w, e + 1, 0] -= s * t0
            out[w, e + 1, 1] -= s * t1
            out[w, e + 1, 2] -= s * t2


@njit(cache=True)
def _pairs_apply(flat, weights, normal, stiffness, n_pairs, scale, p, out):
    """out += scale K_c p: each pair k (g . n p) g n over its four vertex slots."""
    n = p.shape[1]
    for q in range(n_pairs):
        s = 0.0
        for l in range(4):
            g = weights[q, l]
            if g != 0.0:
                w, k = flat[q, l] // n, flat[q, l] % n
                s += g * (normal[q, 0] * p[w, k, 0] + normal[q, 1] * p[w, k, 1]
                          + normal[q, 2] * p[w, k, 2])
        s *= scale * stiffness[q]
        for l in range(4):
            g = weights[q, l]
            if g != 0.0:
                w, k = flat[q, l] // n, flat[q, l] % n
                out[w, k, 0] += s * g * normal[q, 0]
                out[w, k, 1] += s * g * normal[q, 1]
                out[w, k, 2] += s * g * normal[q, 2]


@njit(cache=True)
def stiffness_apply(springs, tangents, flat, weights, normal, stiffness, n_pairs, scale, p, out):
    """out += scale K p, K the stiffness of stretching (all worms) and of the touching pairs."""
    worms = np.arange(p.shape[0])
    _stretch_apply(springs, tangents, scale, p, out, worms)
    _pairs_apply(flat, weights, normal, stiffness, n_pairs, scale, p, out)


@njit(cache=True)
def _stiff_system_apply(diag0, off, springs, tangents, s2, flat, weights, normal, stiffness,
                        n_pairs, fa, fb, coef, fscale, friction_mode, p, out, worms):
    """out = A p on the worms listed, A = M + dt C / 2 + theta dt^2 K; friction_mode 1 adds
    the friction Laplacian, 2 only its diagonal (the lagged solver moves the rest to the rhs)."""
    for ii in range(worms.shape[0]):
        _tridiagonal_apply(diag0, off, p, worms[ii], out)
    _stretch_apply(springs, tangents, s2, p, out, worms)
    _pairs_apply(flat, weights, normal, stiffness, n_pairs, s2, p, out)
    if friction_mode == 1:
        friction_apply(fa, fb, coef, fscale, p, out)
    elif friction_mode == 2:
        n = p.shape[1]
        for i in range(fa.shape[0]):
            g = fscale * coef[i]
            for flat_v in (fa[i], fb[i]):
                w, k = flat_v // n, flat_v % n
                for c in range(3):
                    out[w, k, c] += g * p[w, k, c]


@njit(cache=True)
def _add_outer(B, w, k, s, n0, n1, n2):
    """B[w, k] += s n n^T (3 x 3)."""
    B[w, k, 0, 0] += s * n0 * n0
    B[w, k, 0, 1] += s * n0 * n1
    B[w, k, 0, 2] += s * n0 * n2
    B[w, k, 1, 0] += s * n1 * n0
    B[w, k, 1, 1] += s * n1 * n1
    B[w, k, 1, 2] += s * n1 * n2
    B[w, k, 2, 0] += s * n2 * n0
    B[w, k, 2, 1] += s * n2 * n1
    B[w, k, 2, 2] += s * n2 * n2


@njit(cache=True)
def stiff_blocks(diag0, off, springs, tangents, s2, flat, weights, normal, stiffness, n_pairs,
                 fa, fb, coef, fscale, D, U):
    """Each worm's block-tridiagonal part of A = M + dt C / 2 + theta dt^2 K: diagonal blocks
    ``D`` (N, n, 3, 3) and the blocks ``U`` (N, n - 1, 3, 3) between vertex k and k + 1
    (symmetric). It holds drag, viscous term and stretching whole, friction's diagonal, and of
    each touching pair the two rank-one pieces on its own two links' vertices (g_a g_a^T and
    g_b g_b^T, each positive semi-definite), so it is SPD: the direct solve of a worm that
    touches nothing and the preconditioner of the conjugate gradients."""
    n_worms, n = D.shape[0], D.shape[1]
    for w in range(n_worms):
        for k in range(n):
            for i in range(3):
                for j in range(3):
                    D[w, k, i, j] = diag0[k] if i == j else 0.0
                    if k < n - 1:
                        U[w, k, i, j] = off[k] if i == j else 0.0
        for e in range(n - 1):
            s = s2 * springs[w, e]
            t0, t1, t2 = tangents[w, e, 0], tangents[w, e, 1], tangents[w, e, 2]
            _add_outer(D, w, e, s, t0, t1, t2)
            _add_outer(D, w, e + 1, s, t0, t1, t2)
            _add_outer(U, w, e, -s, t0, t1, t2)
    for i in range(fa.shape[0]):
        g = fscale * coef[i]
        for flat_v in (fa[i], fb[i]):
            w, k = flat_v // n, flat_v % n
            for c in range(3):
                D[w, k, c, c] += g
    for q in range(n_pairs):
        s = s2 * stiffness[q]
        n0, n1, n2 = normal[q, 0], normal[q, 1], normal[q, 2]
        for half in range(2):
            la, lb = 2 * half, 2 * half + 1
            ga, gb = weights[q, la], weights[q, lb]
            va, vb = flat[q, la], flat[q, lb]
            wa, ka = va // n, va % n
            if ga != 0.0:
                _add_outer(D, wa, ka, s * ga * ga, n0, n1, n2)
            if gb != 0.0:
                _add_outer(D, vb // n, vb % n, s * gb * gb, n0, n1, n2)
                if vb == va + 1 and ka < n - 1 and ga != 0.0:
                    _add_outer(U, wa, ka, s * ga * gb, n0, n1, n2)


@njit(cache=True)
def _inverse3(B, w, k, out):
    """out[w, k] = B[w, k]^-1 for a symmetric positive definite 3 x 3 block (cofactors)."""
    a00, a01, a02 = B[w, k, 0, 0], B[w, k, 0, 1], B[w, k, 0, 2]
    a11, a12, a22 = B[w, k, 1, 1], B[w, k, 1, 2], B[w, k, 2, 2]
    c00 = a11 * a22 - a12 * a12
    c01 = a02 * a12 - a01 * a22
    c02 = a01 * a12 - a02 * a11
    inv_det = 1.0 / (a00 * c00 + a01 * c01 + a02 * c02)
    out[w, k, 0, 0] = c00 * inv_det
    out[w, k, 0, 1] = out[w, k, 1, 0] = c01 * inv_det
    out[w, k, 0, 2] = out[w, k, 2, 0] = c02 * inv_det
    out[w, k, 1, 1] = (a00 * a22 - a02 * a02) * inv_det
    out[w, k, 1, 2] = out[w, k, 2, 1] = (a01 * a02 - a00 * a12) * inv_det
    out[w, k, 2, 2] = (a00 * a11 - a01 * a01) * inv_det


@njit(cache=True)
def block_factor(D, U, Wm):
    """Block LDL^T of each worm's symmetric block-tridiagonal matrix (D, U), in place:
    ``D`` becomes S_k^-1 (S_0 = D_0, S_{k+1} = D_{k+1} - U_k S_k^-1 U_k) and ``Wm`` (N, n - 1,
    3, 3) holds W_k = S_k^-1 U_k."""
    n_worms, n = D.shape[0], D.shape[1]
    for w in range(n_worms):
        for k in range(n):
            if k > 0:
                # S_k = D_k - U_{k-1} W_{k-1}
                for i in range(3):
                    for j in range(3):
                        D[w, k, i, j] -= (U[w, k - 1, i, 0] * Wm[w, k - 1, 0, j]
                                          + U[w, k - 1, i, 1] * Wm[w, k - 1, 1, j]
                                          + U[w, k - 1, i, 2] * Wm[w, k - 1, 2, j])
            _inverse3(D, w, k, D)
            if k < n - 1:
                for i in range(3):
                    for j in range(3):
                        Wm[w, k, i, j] = (D[w, k, i, 0] * U[w, k, 0, j]
                                          + D[w, k, i, 1] * U[w, k, 1, j]
                                          + D[w, k, i, 2] * U[w, k, 2, j])


@njit(cache=True)
def block_solve(Sinv, Wm, rhs, out, worms):
    """Solve the factored block-tridiagonal system of each worm listed (`block_factor`)."""
    n = rhs.shape[1]
    for ii in range(worms.shape[0]):
        w = worms[ii]
        # forward: y_k = b_k - W_{k-1}^T y_{k-1}
        y0, y1, y2 = rhs[w, 0, 0], rhs[w, 0, 1], rhs[w, 0, 2]
        out[w, 0, 0], out[w, 0, 1], out[w, 0, 2] = y0, y1, y2
        for k in range(1, n):
            m = k - 1
            z0 = rhs[w, k, 0] - (Wm[w, m, 0, 0] * y0 + Wm[w, m, 1, 0] * y1 + Wm[w, m, 2, 0] * y2)
            z1 = rhs[w, k, 1] - (Wm[w, m, 0, 1] * y0 + Wm[w, m, 1, 1] * y1 + Wm[w, m, 2, 1] * y2)
            z2 = rhs[w, k, 2] - (Wm[w, m, 0, 2] * y0 + Wm[w, m, 1, 2] * y1 + Wm[w, m, 2, 2] * y2)
            y0, y1, y2 = z0, z1, z2
            out[w, k, 0], out[w, k, 1], out[w, k, 2] = y0, y1, y2
        # back: x_k = S_k^-1 y_k - W_k x_{k+1}
        k = n - 1
        x0 = Sinv[w, k, 0, 0] * y0 + Sinv[w, k, 0, 1] * y1 + Sinv[w, k, 0, 2] * y2
        x1 = Sinv[w, k, 1, 0] * y0 + Sinv[w, k, 1, 1] * y1 + Sinv[w, k, 1, 2] * y2
        x2 = Sinv[w, k, 2, 0] * y0 + Sinv[w, k, 2, 1] * y1 + Sinv[w, k, 2, 2] * y2
        out[w, k, 0], out[w, k, 1], out[w, k, 2] = x0, x1, x2
        for k in range(n - 2, -1, -1):
            y0, y1, y2 = out[w, k, 0], out[w, k, 1], out[w, k, 2]
            z0 = (Sinv[w, k, 0, 0] * y0 + Sinv[w, k, 0, 1] * y1 + Sinv[w, k, 0, 2] * y2
                  - (Wm[w, k, 0, 0] * x0 + Wm[w, k, 0, 1] * x1 + Wm[w, k, 0, 2] * x2))
            z1 = (Sinv[w, k, 1, 0] * y0 + Sinv[w, k, 1, 1] * y1 + Sinv[w, k, 1, 2] * y2
                  - (Wm[w, k, 1, 0] * x0 + Wm[w, k, 1, 1] * x1 + Wm[w, k, 1, 2] * x2))
            z2 = (Sinv[w, k, 2, 0] * y0 + Sinv[w, k, 2, 1] * y1 + Sinv[w, k, 2, 2] * y2
                  - (Wm[w, k, 2, 0] * x0 + Wm[w, k, 2, 1] * x1 + Wm[w, k, 2, 2] * x2))
            x0, x1, x2 = z0, z1, z2
            out[w, k, 0], out[w, k, 1], out[w, k, 2] = x0, x1, x2


@njit(cache=True)
def _dot_worms(a, b, worms):
    s = 0.0
    for ii in range(worms.shape[0]):
        w = worms[ii]
        for k in range(a.shape[1]):
            s += a[w, k, 0] * b[w, k, 0] + a[w, k, 1] * b[w, k, 1] + a[w, k, 2] * b[w, k, 2]
    return s


@njit(cache=True)
def stiff_pcg(diag0, off, springs, tangents, s2, flat, weights, normal, stiffness, n_pairs,
              fa, fb, coef, fscale, friction_mode, Sinv, Wm, rhs, x, tol, max_iter, fixed,
              work, worms):
    """Preconditioned CG for A x = rhs on the worms listed (`_stiff_system_apply`), with the
    factored block-tridiagonal preconditioner (`stiff_blocks`, `block_factor`), warm-started
    from ``x``; as `pcg_solve`: ``fixed`` runs exactly ``max_iter`` iterations, otherwise to
    |r| <= tol |rhs|. Returns the iterations, -1 if the tolerance was missed. ``work`` is
    (4, N, n, 3) scratch."""
    r = work[0]
    z = work[1]
    p = work[2]
    q = work[3]
    n = rhs.shape[1]
    _stiff_system_apply(diag0, off, springs, tangents, s2, flat, weights, normal, stiffness,
                        n_pairs, fa, fb, coef, fscale, friction_mode, x, q, worms)
    for ii in range(worms.shape[0]):
        w = worms[ii]
        for k in range(n):
            for c in range(3):
                r[w, k, c] = rhs[w, k, c] - q[w, k, c]
    threshold = tol * math.sqrt(_dot_worms(rhs, rhs, worms))
    if not fixed and math.sqrt(_dot_worms(r, r, worms)) <= threshold:
        return 0
    block_solve(Sinv, Wm, r, z, worms)
    for ii in range(worms.shape[0]):
        w = worms[ii]
        p[w] = z[w]
    rz = _dot_worms(r, z, worms)
    for it_ in range(1, max_iter + 1):
        _stiff_system_apply(diag0, off, springs, tangents, s2, flat, weights, normal,
                            stiffness, n_pairs, fa, fb, coef, fscale, friction_mode, p, q, worms)
        pq = _dot_worms(p, q, worms)
        if pq <= 0.0:
            return it_ - 1 if fixed else -1
        step = rz / pq
        for ii in range(worms.shape[0]):
            w = worms[ii]
            for k in range(n):
                for c in range(3):
                    x[w, k, c] += step * p[w, k, c]
                    r[w, k, c] -= step * q[w, k, c]
        if not fixed and math.sqrt(_dot_worms(r, r, worms)) <= threshold:
            return it_
        block_solve(Sinv, Wm, r, z, worms)
        rz_new = _dot_worms(r, z, worms)
        beta = rz_new / rz
        rz = rz_new
        for ii in range(worms.shape[0]):
            w = worms[ii]
            for k in range(n):
                for c in range(3):
                    p[w, k, c] = z[w, k, c] + beta * p[w, k, c]
    return max_iter if fixed else -1


@njit(cache=True)
def solve_velocity_stiff(integrator, mass, diag, off, friction_scale, theta, tol, max_iter,
                         sweeps, v, a, forces, dt, fa, fb, coef, springs, tangents, flat,
                         weights, normal, stiffness, n_pairs, rhs, work, blocks, v_out):
    """v' of the linearly implicit scheme (the comment above `_stretch_apply`) into ``v_out``.

    (M + dt C / 2 + theta dt^2 K) v' = M v_half + dt F / 2 + (theta dt^2 / 2) K v_half, K the
    stretching stiffness (``springs``, ``tangents``: `elastic.stretching_stiffness`) and the
    touching pairs' normal stiffness (``flat``, ``weights``, ``normal``, ``stiffness``, the
    first ``n_pairs`` rows: `contact.*_stiffness`). A worm that touches nothing is solved
    directly (its block-tridiagonal LDL^T); the worms that contact couples (and friction, but
    for ``implicit-lagged``, which takes friction's coupling at the old velocity as
    `lagged_coupling_solve` does) by `stiff_pcg` to ``tol`` (``implicit-sweeps``: ``sweeps``
    iterations). Returns the CG iterations (0: direct solves only, -1: tolerance missed).
    ``rhs`` (N, n, 3), ``work`` (4, N, n, 3), ``blocks`` (3, N, n, 3, 3) are workspace.
    """
    n_worms, n = v.shape[0], v.shape[1]
    s2 = theta * dt * dt
    velocity_rhs(mass, v, a, forces, dt, rhs)
    vh = work[0]
    half = 0.5 * dt
    for w in range(n_worms):
        for k in range(n):
            for c in range(3):
                vh[w, k, c] = v[w, k, c] + half * a[w, k, c]
    stiffness_apply(springs, tangents, flat, weights, normal, stiffness, n_pairs, 0.5 * s2, vh,
                    rhs)
    lagged = integrator == 2
    if lagged:
        nf = fa.shape[0]
        for i in range(nf):
            wa, ka = fa[i] // n, fa[i] % n
            wb, kb = fb[i] // n, fb[i] % n
            g = friction_scale * coef[i]
            for c in range(3):
                rhs[wa, ka, c] += g * v[wb, kb, c]
                rhs[wb, kb, c] += g * v[wa, ka, c]
    D, U, Wm = blocks[0], blocks[1], blocks[2]
    stiff_blocks(diag, off, springs, tangents, s2, flat, weights, normal, stiffness, n_pairs,
                 fa, fb, coef, friction_scale, D, U)
    block_factor(D, U, Wm)
    # a row with weight in both halves couples two links (of two worms, or of one worm far
    # apart along it: outside the block tridiagonal); a one-vertex row (a wall) does not
    coupled = np.zeros(n_worms, dtype=np.bool_)
    for q in range(n_pairs):
        if (weights[q, 0] != 0.0 or weights[q, 1] != 0.0) and (weights[q, 2] != 0.0
                                                               or weights[q, 3] != 0.0):
            for l in range(4):
                coupled[flat[q, l] // n] = True
    if not lagged:
        for i in range(fa.shape[0]):
            coupled[fa[i] // n] = True
            coupled[fb[i] // n] = True
    m = 0
    for w in range(n_worms):
        if coupled[w]:
            m += 1
    free = np.empty(n_worms - m, dtype=np.int64)
    tied = np.empty(m, dtype=np.int64)
    i_free = 0
    i_tied = 0
    for w in range(n_worms):
        if coupled[w]:
            tied[i_tied] = w
            i_tied += 1
        else:
            free[i_free] = w
            i_free += 1
    block_solve(D, Wm, rhs, v_out, free)
    if m == 0:
        return 0
    for ii in range(m):
        w = tied[ii]
        for k in range(n):
            for c in range(3):
                v_out[w, k, c] = v[w, k, c] + dt * a[w, k, c]
    fixed = integrator == 1
    return stiff_pcg(diag, off, springs, tangents, s2, flat, weights, normal, stiffness,
                     n_pairs, fa, fb, coef, friction_scale, 2 if lagged else 1, D, Wm, rhs,
                     v_out, tol, sweeps if fixed else max_iter, fixed, work, tied)
