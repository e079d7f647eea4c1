"""The stochastic head drive of eq. 11 (supplement sec. 2.3.3), with the OU force of eq. 21.

Each worm carries a horizontal unit vector n_theta = (cos theta, sin theta, 0) that turns at
(-1)^S alpha, where S flips at the Poisson rate lambda = alpha / (2 pi gamma), plus rotational
noise of strength D_R (eq. 11a). The head vertex feels F_act = Q n_theta + xi_F (eq. 11b), with
Q = q, or Q an Ornstein-Uhlenbeck process about q (eq. 21b) when ``ou_rate`` > 0.

A controller may take over a worm: its turning rate and force magnitude then come from
`set_head_command` instead of +-alpha and Q; the noise (D_R, D_F) stays, being physics rather
than gait, and the flip and OU processes keep running underneath so that releasing the worm
returns it to an ordinary scripted gait.

The random numbers are drawn by the simulator from its one Generator and passed in, so that the
kernels here are deterministic functions of their inputs.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

# Random numbers the drive consumes per step and worm: normals (theta, head force x 3, OU Q)
# and one uniform (the flip).
DRIVE_NORMALS_PER_WORM = 5
DRIVE_UNIFORMS_PER_WORM = 1


def flip_probability(flip_rate: float, dt: float) -> float:
    """P(at least one Poisson event of rate lambda in dt) = 1 - exp(-lambda dt)."""
    return -math.expm1(-flip_rate * dt)


@njit(cache=True)
def head_drive_forces(theta, force, controlled, command_force, noise_amplitude, xi_force,
                      forces):
    """Add F_act = Q n_theta + xi_F to the head vertex of every worm (eq. 11b / 21a).

    ``noise_amplitude`` is sqrt(2 D_F / dt), so that the impulse of xi_F over a step has the
    variance 2 D_F dt of white noise; ``xi_force`` is (N, 3) standard normals.
    """
    n_worms = theta.shape[0]
    head = forces.shape[1] - 1
    for w in range(n_worms):
        q = command_force[w] if controlled[w] else force[w]
        forces[w, head, 0] += q * math.cos(theta[w]) + noise_amplitude * xi_force[w, 0]
        forces[w, head, 1] += q * math.sin(theta[w]) + noise_amplitude * xi_force[w, 1]
        forces[w, head, 2] += noise_amplitude * xi_force[w, 2]


@njit(cache=True)
def head_vertical_forces(controlled, command_vertical, forces):
    """Add a controller's vertical force (uN, along +z) to the head vertex of controlled worms.

    Not part of eq. 11, whose drive is horizontal: a control input that lets a head climb onto
    or dive under its neighbours.
    """
    head = forces.shape[1] - 1
    for w in range(controlled.shape[0]):
        if controlled[w]:
            forces[w, head, 2] += command_vertical[w]


@njit(cache=True)
def advance_head_drive(theta, sign, force, controlled, command_turn, alpha, dt,
                       rotation_amplitude, flip_prob, q, ou_decay, ou_amplitude,
                       xi_theta, u_flip, xi_q):
    """One Euler-Maruyama step of eq. 11a and the flip process, in place.

    theta += rate dt + sqrt(2 D_R dt) xi with rate = sign alpha (or the command); the sign flips
    with probability 1 - exp(-lambda dt). With the OU option (``ou_decay`` = exp(-phi dt) < 1)
    Q is advanced by the exact OU transition: Q' = q + (Q - q) e^{-phi dt} + s xi with
    s = sigma sqrt((1 - e^{-2 phi dt}) / (2 phi)) = ``ou_amplitude``.
    """
    for w in range(theta.shape[0]):
        rate = command_turn[w] if controlled[w] else sign[w] * alpha
        theta[w] += rate * dt + rotation_amplitude * xi_theta[w]
        if u_flip[w] < flip_prob:
            sign[w] = -sign[w]
        if ou_decay < 1.0:
            force[w] = q + (force[w] - q) * ou_decay + ou_amplitude * xi_q[w]


def head_direction(theta: np.ndarray) -> np.ndarray:
    """n_theta = (cos theta, sin theta, 0) for every worm, (N, 3)."""
    out = np.zeros((theta.shape[0], 3))
    out[:, 0] = np.cos(theta)
    out[:, 1] = np.sin(theta)
    return out


class HeadDrive:
    """The drive state of all worms and its constants for one time step ``dt``.

    State: ``theta`` (N,), ``sign`` (N,) of +-1, ``force`` Q (N,), ``controlled`` (N,) bool with
    ``command_turn`` (rad/s), ``command_force`` and ``command_vertical`` (uN) for controlled
    worms.
    """

    def __init__(self, drive_params, n_worms: int, dt: float, rng: np.random.Generator,
                 noise: bool = True, theta0: np.ndarray | None = None):
        self.params = drive_params
        self.dt = float(dt)
        self.noise = bool(noise)
        p = drive_params
        self.theta = (rng.uniform(0.0, 2.0 * np.pi, n_worms) if theta0 is None
                      else np.array(theta0, dtype=np.float64))
        # S_0 ~ Bernoulli(1/2) (sec. 2.3.1): each worm starts turning either way.
        self.sign = np.where(rng.random(n_worms) < 0.5, -1.0, 1.0)
        self.force = np.full(n_worms, p.force)
        self.controlled = np.zeros(n_worms, dtype=np.bool_)
        self.command_turn = np.zeros(n_worms)
        self.command_force = np.zeros(n_worms)
        self.command_vertical = np.zeros(n_worms)
        self.flip_prob = flip_probability(p.flip_rate, self.dt)
        self.rotation_amplitude = math.sqrt(2.0 * p.rotational_noise * self.dt) if noise else 0.0
        self.force_noise_amplitude = math.sqrt(2.0 * p.force_noise / self.dt) if noise else 0.0
        if p.ou_rate > 0:
            self.ou_decay = math.exp(-p.ou_rate * self.dt)
            self.ou_amplitude = (p.ou_sigma * math.sqrt(-math.expm1(-2.0 * p.ou_rate * self.dt)
                                                        / (2.0 * p.ou_rate)) if noise else 0.0)
        else:
            self.ou_decay, self.ou_amplitude = 1.0, 0.0

    # ------------------------------------------------------------------ per step
    def add_forces(self, xi_force: np.ndarray, forces: np.ndarray) -> None:
        head_drive_forces(self.theta, self.force, self.controlled, self.command_force,
                          self.force_noise_amplitude, xi_force, forces)
        head_vertical_forces(self.controlled, self.command_vertical, forces)

    def advance(self, xi_theta, u_flip, xi_q) -> None:
        p = self.params
        advance_head_drive(self.theta, self.sign, self.force, self.controlled,
                           self.command_turn, p.alpha, self.dt, self.rotation_amplitude,
                           self.flip_prob, p.force, self.ou_decay, self.ou_amplitude,
                           xi_theta, u_flip, xi_q)

    # ------------------------------------------------------------------ control
    def set_command(self, worm: int, turn_rate: float, force: float,
                    vertical: float = 0.0) -> None:
        self.controlled[worm] = True
        self.command_turn[worm] = turn_rate
        self.command_force[worm] = force
        self.command_vertical[worm] = vertical

    def release(self, worm: int) -> None:
        self.controlled[worm] = False
        self.command_turn[worm] = 0.0
        self.command_force[worm] = 0.0
        self.command_vertical[worm] = 0.0

    def state(self) -> dict:
        return {"theta": self.theta.copy(), "sign": self.sign.copy(), "force": self.force.copy(),
                "controlled": self.controlled.copy(), "command_turn": self.command_turn.copy(),
                "command_force": self.command_force.copy(),
                "command_vertical": self.command_vertical.copy()}

    def load_state(self, state: dict) -> None:
        for key in ("theta", "sign", "force", "command_turn", "command_force"):
            setattr(self, key, np.array(state[key], dtype=np.float64))
        # checkpoints written before the vertical command existed
        self.command_vertical = np.array(state.get("command_vertical",
                                                   np.zeros_like(self.command_force)),
                                         dtype=np.float64)
        self.controlled = np.array(state["controlled"], dtype=np.bool_)
