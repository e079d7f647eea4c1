"""The engine shared by WormTangle-v0, WormUntangle-v0 and the PettingZoo worm_tangle_v0.

``WormWorld`` composes a :class:`wormenv.sim.Simulator` (which knows nothing of rewards) with
:func:`wormenv.topology.tangle_stats` (contact link only for touching pairs, once per control
step) and the observation and reward modules. The envs are thin: they decide which worms are
controlled and how the per-worm terms become rewards.

Units: mm, s, uN as in the simulator; observations are scaled to order one (table in
``WormTangleEnv``'s docstring).
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from wormenv._validate import (UnknownArgumentError, as_real_array, check_choice, check_int,
                               check_positive, check_range)
from wormenv.envs.boundary import as_action, typed_info
from wormenv.envs import observations as obs_lib
from wormenv.envs import rewards
from wormenv.params import PRESETS, preset as make_preset

TASKS = ("tangle", "untangle")
SCENES = ("dish", "free")
SUCCESS_MODES = ("agent", "all", "untangled")
# the paper's untangled band: runs with T_c^e < 1.3 are untangled, > 2.3 tangled (sec. 4)
UNTANGLED_T_C = 1.3
FIDELITIES = ("fast", "paper", "accurate")
# default sim steps per control step: alpha dt_c = 0.05 at paper-slow, and >= 200 env steps/s
DEFAULT_SUBSTEPS = 16
TANGLED_IC = "21_worms_tangled_IC"
FAR = 4.0   # where absent neighbours sit (units of L/4 = 10 mm): beyond any contact
# at most this many simulator steps per control step: control_dt = 1000 s would make one step()
# run for minutes (4096 dt is 1.5 s of paper-slow, 0.15 s of paper-fast)
MAX_SUBSTEPS = 4096


@dataclass(frozen=True)
class WormEnvConfig:
    """Validated arguments of the worm envs (the tables of ``WormTangleEnv``'s docstring)."""

    task: str = "tangle"
    n_worms: int | None = 8
    gamma: float | None = 2.0
    alpha: float | None = None
    head_force: float | None = None
    alpha_max: float | None = None
    force_max: float | None = None
    vertical_force: bool = False
    vertical_max: float | None = None
    control_dt: float | None = None
    duration: float | None = None
    fidelity: object = "fast"
    scene: str = "dish"
    ic: object = None
    preset: str = "paper-slow"
    agent: int | None = 0
    n_nearest: int = 8
    n_body: int = 8
    contact_radius: float | None = None
    weight_total_contact_link: float = 1.0
    weight_tangled_fraction: float = 1.0
    weight_own_contact_link: float = 0.5
    effort_weight: float = 1e-3
    success: str = "agent"
    untangled_below: float = UNTANGLED_T_C
    success_bonus: float = 10.0
    param_changes: dict = field(default_factory=dict)

    def __post_init__(self):
        check_choice("task", self.task, TASKS)
        if self.n_worms is not None:
            check_int("n_worms", self.n_worms, 1, 200)
        if self.gamma is not None:
            check_range("gamma", self.gamma, 1e-4, 1e4)
        if not isinstance(self.vertical_force, (bool, np.bool_)):
            raise ValueError(f"vertical_force must be a bool, got {self.vertical_force!r}")
        for name in ("alpha", "head_force", "alpha_max", "force_max", "vertical_max",
                     "control_dt", "duration", "contact_radius"):
            value = getattr(self, name)
            if value is not None:
                check_positive(name, value)
        if isinstance(self.fidelity, str) and self.fidelity not in FIDELITIES:
            raise ValueError(f"fidelity must be one of {FIDELITIES} or a Fidelity, "
                             f"got {self.fidelity!r}")
        check_choice("scene", self.scene, SCENES)
        check_choice("preset", self.preset, sorted(PRESETS))
        if self.agent is not None:
            check_int("agent", self.agent, 0, 10_000)
        check_int("n_nearest", self.n_nearest, 1, 64)
        check_int("n_body", self.n_body, 2, 64)
        for name in ("weight_total_contact_link", "weight_tangled_fraction",
                     "weight_own_contact_link", "effort_weight", "success_bonus"):
            check_positive(name, getattr(self, name), allow_zero=True)
        check_choice("success", self.success, SUCCESS_MODES)
        check_range("untangled_below", self.untangled_below, 0.0, 100.0, lo_open=True)
        if not isinstance(self.param_changes, dict):
            raise ValueError(f"param_changes must be a dict, got {self.param_changes!r}")

    @property
    def task_sign(self) -> float:
        return 1.0 if self.task == "tangle" else -1.0

    @property
    def n_actions(self) -> int:
        """Turning rate, force magnitude and, with ``vertical_force``, the vertical head force."""
        return 3 if self.vertical_force else 2

    @property
    def weights(self) -> dict:
        return {"total_contact_link": self.weight_total_contact_link,
                "tangled_fraction": self.weight_tangled_fraction,
                "own_contact_link": self.weight_own_contact_link}


def observation_size(config: WormEnvConfig) -> int:
    return 14 + config.n_actions + 3 * (config.n_body + config.n_nearest)


def observation_bounds(config: WormEnvConfig):
    """(low, high) of the observation table; values are clipped into them."""
    k, b = config.n_nearest, config.n_body
    high = ([1.0, 1.0] + [10.0] * 3 + [4.0] * (3 * b) + [FAR] * (3 * k)
            + [100.0, 100.0, 100.0] + [100.0, 1.0] + [1.0] + [1.0] * config.n_actions
            + [2.0, 2.0, 10.0])
    high = np.array(high, dtype=np.float64)
    low = -high
    start = 5 + 3 * b + 3 * k
    low[start:start + 6] = 0.0           # contact-link summary, T_c, T_f, elapsed
    low[-1] = 0.0                        # head height
    return low, high


class WormWorld:
    """K worlds of one env config: their `wormenv.sim.Batch` and the per-world observations,
    topology and reward terms, computed for all worlds at once.

    The single envs hold a WormWorld of one world (``worlds=1``: each episode a fresh
    `wormenv.sim.Simulator`, which is a batch of one); the vector envs (`wormenv.envs.vector`)
    hold one of K worlds whose physics runs in one ``Batch.step`` call per control step. Each
    control step has three phases: `command_agents` (actions to head commands), `advance_worlds`
    (physics) and `refresh` (positions, then `wormenv.topology.batch_tangle_stats` of all K
    worlds in one call). The per-worm methods (`command`, `observe`, `reward_terms`, `info`, ...)
    read one world (``world=0``) through the same batched code.
    """

    def __init__(self, config: WormEnvConfig, worlds: int = 1, threads: int | None = None):
        self.config = config
        self.n_worlds = check_int("num_envs", worlds, 1, 100_000)
        if threads is not None:
            import numba

            threads = check_int("threads", threads, 1, numba.config.NUMBA_NUM_THREADS)
        self.threads = threads
        changes = dict(config.param_changes)
        if config.gamma is not None:
            changes["drive__gamma"] = config.gamma
        if config.alpha is not None:
            changes["drive__alpha"] = config.alpha
        if config.head_force is not None:
            changes["drive__force"] = config.head_force
        try:
            self.params = make_preset(config.preset, **changes)
        except UnknownArgumentError as exc:       # a typo in param_changes
            raise UnknownArgumentError(f"param_changes: {exc}") from None
        drive = self.params.drive
        self.alpha = drive.alpha
        self.alpha_max = config.alpha_max if config.alpha_max is not None else drive.alpha
        self.force_max = (config.force_max if config.force_max is not None
                          else 2.0 * drive.force)
        if self.force_max <= 0:
            raise ValueError("force_max must be > 0 (the preset's head force is 0: give force_max)")
        self.vertical_max = (config.vertical_max if config.vertical_max is not None
                             else drive.force)
        limit = 1e3 * max(drive.force, 1.0)     # the simulator's bound on head commands
        for name in ("force_max", "vertical_max"):
            if getattr(self, name) > limit:
                raise ValueError(f"{name} must be <= {limit:.4g} uN (1000 q), "
                                 f"got {getattr(self, name):.4g}")
        dt = self.params.dt * self._fidelity_dt_factor()
        control_dt = config.control_dt if config.control_dt is not None else DEFAULT_SUBSTEPS * dt
        if control_dt > MAX_SUBSTEPS * dt:
            raise ValueError(f"control_dt must lie in (0, {MAX_SUBSTEPS * dt:.4g}] s (at most "
                             f"{MAX_SUBSTEPS} simulator steps of dt = {dt:.4g} s per action), "
                             f"got {control_dt!r}")
        self.substeps = max(1, int(round(control_dt / dt)))
        self.control_dt = self.substeps * dt
        duration = config.duration if config.duration is not None else (
            (100.0 if config.task == "tangle" else 300.0) / self.alpha)
        self.max_steps = max(1, int(math.ceil(duration / self.control_dt - 1e-9)))
        worm = self.params.worm
        self.radius = config.contact_radius or worm.link_contact_radius
        self.length_scale = worm.length / 4.0
        self.speed_scale = self.alpha * worm.length / 4.0
        self.low, self.high = observation_bounds(config)
        self.sim = None          # worlds=1: the current episode's Simulator
        self.batch = None
        self._tangled = None
        self._probe_ic()

    # ------------------------------------------------------------------ setup
    def _fidelity(self):
        from wormenv.sim.fidelity import as_fidelity

        try:
            return as_fidelity(self.config.fidelity)
        except ValueError as exc:
            raise ValueError(f"fidelity: {exc}") from None

    def _fidelity_dt_factor(self) -> float:
        return self._fidelity().dt_factor

    def _initial_condition(self, rng):
        from wormenv.sim import initial, scenes

        cfg, worm = self.config, self.params.worm
        ic = cfg.ic
        if ic is None:
            ic = "8_worms" if cfg.task == "tangle" and cfg.n_worms in (None, 8) else None
            if cfg.task == "untangle":
                ic = "21_worms_tangled_IC"
        if ic is None:
            n = cfg.n_worms
            spacing = 25.0 / 6.0                # the 8_worms spacing, mm
            dish = max(35.0, math.hypot(0.5 * worm.length + spacing,
                                        0.5 * n * spacing + spacing))
            return initial.straight_worms(n, spacing, dish, worm, rng=rng,
                                          jitter=initial.REFERENCE_JITTER,
                                          name=f"{n}_straight_worms")
        if isinstance(ic, str):
            if ic not in initial.NAMED:
                raise ValueError(f"ic must be one of {initial.NAMED}, an InitialCondition or an "
                                 f"(N, n, 3) array, got {ic!r}")
            if ic == TANGLED_IC:
                # the reference tangle (or, without ../shared, a blob that takes ~30 s to
                # simulate) is made once per env; episodes differ by the simulator's seed
                if self._tangled is None:
                    self._tangled = scenes.named_initial_condition(ic, worm)
                    if self._fidelity().contact_model == "segment":
                        # made for midpoint contact, the tangle's tubes interpenetrate under
                        # closest-point contact: move them just apart, keeping the topology
                        self._tangled = scenes.relax_overlaps(self._tangled, worm)
                return self._tangled
            return initial.named_initial_condition(ic, worm, rng=rng)
        if hasattr(ic, "positions"):             # an InitialCondition
            return ic
        # an array: checked and converted here (C-contiguous float64, no complex, finite)
        return as_real_array("ic", ic, shape=(None, None, 3),
                             what="a named layout, an InitialCondition or an (N, n, 3) array")

    def _probe_ic(self):
        """Build one initial condition now, so that a bad ic or n_worms fails at make()."""
        ic = self._initial_condition(np.random.default_rng(0))
        positions = np.asarray(getattr(ic, "positions", ic))
        if positions.ndim != 3 or positions.shape[2] != 3:
            raise ValueError(f"ic must give (N, n, 3) positions, got shape {positions.shape}")
        self.n_worms = positions.shape[0]
        if self.config.n_worms is not None and self.config.n_worms != self.n_worms:
            raise ValueError(f"n_worms={self.config.n_worms} does not match the "
                             f"{self.n_worms} worms of ic={self.config.ic!r}")
        if self.config.agent is not None and self.config.agent >= self.n_worms:
            raise ValueError(f"agent must be a worm index in [0, {self.n_worms - 1}], "
                             f"got {self.config.agent}")

    # ------------------------------------------------------------------ episodes
    def reset(self, rng: np.random.Generator):
        """Start world 0 (the single envs' only world) from ``rng``."""
        self.reset_worlds({0: rng})

    def reset_worlds(self, rngs: dict) -> None:
        """Start each world k of ``rngs`` ({k: Generator}) on a new episode: its initial
        condition, then its simulator seed, drawn from that Generator (as a single env draws
        them from its ``np_random``), so world k equals a single env reset with the same rng."""
        from wormenv.sim import Batch, Simulator

        K = self.n_worlds
        scene = self.config.scene if self.config.scene == "dish" else "free"
        starts = {}
        for k in sorted(rngs):
            ic = self._initial_condition(rngs[k])
            starts[k] = (ic, int(rngs[k].integers(2 ** 63)))
        if K == 1:
            ic, seed = starts[0]
            self.sim = Simulator(self.params, ic, scene=scene, fidelity=self.config.fidelity,
                                 seed=seed)
            self.batch = self.sim.batch
        elif self.batch is None or len(starts) == K:
            if len(starts) != K:
                raise ValueError(f"the first reset must start all {K} worlds")
            self.batch = Batch(self.params, [starts[k][0] for k in range(K)],
                               [starts[k][1] for k in range(K)], scene=scene,
                               fidelity=self.config.fidelity, threads=self.threads)
        else:
            for k, (ic, seed) in starts.items():
                self.batch.reset_world(k, seed, ic=ic)
        if not hasattr(self, "episode_steps"):
            self.episode_steps = np.zeros(K, dtype=np.int64)
            self.unstable_worlds = np.zeros(K, dtype=bool)
            self.unstable_messages = [""] * K
            self.substepped = np.zeros(K, dtype=np.int64)
            self.last_actions = np.zeros((K, self.n_worms, self.config.n_actions))
        ks = np.fromiter(starts, dtype=np.int64)
        self.episode_steps[ks] = 0
        self.unstable_worlds[ks] = False
        self.substepped[ks] = 0
        for k in ks:
            self.unstable_messages[k] = ""
        self.last_actions[ks] = 0.0
        self.refresh()
        if not hasattr(self, "previous_values"):
            self.previous_values = self._topology_arrays()
        for name, value in self._topology_arrays().items():
            self.previous_values[name][ks] = value[ks]

    # ------------------------------------------------------------------ actions and stepping
    def _clip_actions(self, actions, m: int, name: str = "actions") -> np.ndarray:
        """``m`` checked actions as an (m, n_a) array clipped to [-1, 1]; for m = 1 one (n_a,)
        action will do. A malformed action (None, complex, NaN, inf, another shape) raises a
        ValueError naming ``name`` (see ``envs.boundary``)."""
        n = self.config.n_actions
        try:
            batch = m != 1 or np.shape(actions) == (1, n)
        except ValueError:          # ragged: as_action says so
            batch = m != 1
        a = as_action(actions, (m, n) if batch else (n,), name)
        return np.clip(a.reshape(m, n), -1.0, 1.0)

    def command_agents(self, worlds, agents, actions, name: str = "actions") -> np.ndarray:
        """Apply one Box(-1, 1) action per listed world to the head of its agent worm;
        returns the clipped (len(worlds), n_a) actions used."""
        a = self._clip_actions(actions, len(worlds), name)
        turn = a[:, 0] * self.alpha_max
        force = 0.5 * (a[:, 1] + 1.0) * self.force_max
        vertical = a[:, 2] * self.vertical_max if a.shape[1] == 3 else np.zeros(len(a))
        for i, (k, worm) in enumerate(zip(worlds, agents)):
            self.batch.set_head_command(int(k), int(worm), turn[i], force[i], vertical[i])
            self.last_actions[k, worm] = a[i]
        return a

    def command(self, worm: int, action, world: int = 0, name: str = "action") -> np.ndarray:
        """Apply a Box(-1, 1) action to ``worm``'s head; returns the clipped action used.

        A malformed action raises a ValueError naming ``name``."""
        return self.command_agents([world], [worm], action, name)[0]

    def advance_worlds(self, worlds=None) -> np.ndarray:
        """One control interval of the worlds of the (K,) bool mask ``worlds`` (all if None) in
        one ``Batch.step`` call, then `refresh`; returns the (K,) bool array of worlds that have
        not blown up (a blown-up world keeps its last good state, ``unstable_worlds[k]``)."""
        mask = np.ones(self.n_worlds, bool) if worlds is None else np.asarray(worlds, bool)
        self.previous_values = self._topology_arrays()
        before = self.batch.state.substepped.copy()
        failed = self.batch.step(self.substeps, worlds=None if mask.all() else mask)
        # simulator steps of this control interval taken in pieces (`wormenv.sim.adaptive`)
        self.substepped[mask] = (self.batch.state.substepped - before)[mask]
        for k in np.flatnonzero(failed):
            self.unstable_worlds[k] = True
            self.unstable_messages[k] = str(self.batch.messages[k])
        self.episode_steps[mask] += 1
        self.refresh()
        return ~self.unstable_worlds

    def advance(self) -> bool:
        """Run one control interval of world 0; False (and ``unstable``, a RuntimeWarning with
        the simulator's message) if it blew up."""
        was_unstable = self.unstable
        ok = bool(self.advance_worlds()[0])
        if not ok and not was_unstable:
            warnings.warn(f"the episode ends: {self.unstable_message}", RuntimeWarning,
                          stacklevel=3)
        return ok

    def refresh(self):
        """Cache the state and the topology of every world's current (last good) configuration:
        one `batch_tangle_stats` call for all K worlds."""
        from wormenv import topology

        b = self.batch
        self.positions = b.positions
        self.velocities = b.velocities
        self.head_theta = b.state.head_theta.copy()
        self.topology = topology.batch_tangle_stats(self.positions, self.radius,
                                                    threads=self.threads)
        self.own_contact_link = self.topology.contact_link.sum(axis=2)

    # ------------------------------------------------------------------ world 0 (single envs)
    x = property(lambda self: self.positions[0])
    v = property(lambda self: self.velocities[0])
    theta = property(lambda self: self.head_theta[0])
    own = property(lambda self: self.own_contact_link[0])
    steps = property(lambda self: int(self.episode_steps[0]))
    unstable = property(lambda self: bool(self.unstable_worlds[0]))
    unstable_message = property(lambda self: self.unstable_messages[0])
    last_action = property(lambda self: self.last_actions[0])

    @property
    def stats(self):
        """World 0's tangle measures (`wormenv.topology.stats.WorldTangleStats`)."""
        return self.topology.world(0)

    @property
    def previous(self) -> dict:
        """World 0's topology values before the last control step."""
        p = self.previous_values
        return {"total_contact_link": float(p["total_contact_link"][0]),
                "tangled_fraction": float(p["tangled_fraction"][0]),
                "own_contact_link": p["own_contact_link"][0].copy()}

    # ------------------------------------------------------------------ topology and rewards
    def _topology_arrays(self) -> dict:
        return {"total_contact_link": self.topology.total_contact_link.copy(),
                "tangled_fraction": self.topology.tangled_fraction.copy(),
                "own_contact_link": self.own_contact_link.copy()}

    def topology_values(self, worm: int | None = None, world: int = 0) -> dict:
        """T_c, T_f and, per worm, the row sum of contact link (all worms if worm is None)."""
        own = self.own_contact_link[world]
        own = own.copy() if worm is None else float(own[worm])
        return {"total_contact_link": float(self.topology.total_contact_link[world]),
                "tangled_fraction": float(self.topology.tangled_fraction[world]),
                "own_contact_link": own}

    def out_of_tangle(self, worm: int, world: int = 0) -> bool:
        """No edge of the tangle graph (C_wj >= 1/2) at worm ``worm``."""
        return not bool(np.any(self.topology.adjacency[world, worm]))

    def success_agents(self, worlds, agents) -> np.ndarray:
        """Per listed world: the untangle task's success of its agent (always False for
        "tangle"): no tangle-graph edge at the agent, with ``success="all"`` none at all, with
        ``success="untangled"`` T_c below ``untangled_below`` (the paper's untangled band)."""
        worlds = np.asarray(worlds, dtype=np.int64)
        if self.config.task != "untangle":
            return np.zeros(len(worlds), bool)
        if self.config.success == "untangled":
            return self.topology.total_contact_link[worlds] < self.config.untangled_below
        adjacency = self.topology.adjacency[worlds]
        if self.config.success == "all":
            return ~adjacency.reshape(len(worlds), -1).any(axis=1)
        return ~adjacency[np.arange(len(worlds)), np.asarray(agents, dtype=np.int64)].any(axis=1)

    def success(self, worm: int, world: int = 0) -> bool:
        return bool(self.success_agents([world], [worm])[0])

    def reward_terms_agents(self, worlds, agents, actions) -> dict:
        """The reward terms of each listed world's agent for the last control step, as arrays
        (rewards module): the same arithmetic for one world as for K."""
        cfg = self.config
        worlds = np.asarray(worlds, dtype=np.int64)
        agents = np.asarray(agents, dtype=np.int64)
        top, prev = self.topology, self.previous_values
        now = {"total_contact_link": top.total_contact_link[worlds],
               "tangled_fraction": top.tangled_fraction[worlds],
               "own_contact_link": self.own_contact_link[worlds, agents]}
        before = {"total_contact_link": prev["total_contact_link"][worlds],
                  "tangled_fraction": prev["tangled_fraction"][worlds],
                  "own_contact_link": prev["own_contact_link"][worlds, agents]}
        unstable = self.unstable_worlds[worlds]
        for name in before:            # no change is credited across a blow-up
            before[name] = np.where(unstable, now[name], before[name])
        terms = {f"reward_{name}": cfg.task_sign * cfg.weights[name] * (now[name] - before[name])
                 for name in now}
        terms["reward_effort"] = -np.array([rewards.effort(a, cfg.effort_weight)
                                            for a in self._clip_actions(actions, len(worlds))])
        success = self.success_agents(worlds, agents) & ~unstable
        terms["reward_success"] = np.where(success, float(cfg.success_bonus), 0.0)
        return terms

    def reward_terms(self, worm: int, action, world: int = 0) -> dict:
        """The reward of ``worm`` for the last control step, term by term (rewards module)."""
        terms = self.reward_terms_agents([world], [worm], action)
        return {name: float(value[0]) for name, value in terms.items()}

    # ------------------------------------------------------------------ observations
    def observe_agents(self, worlds, agents) -> np.ndarray:
        """The observation table of ``WormTangleEnv`` for each listed world's agent worm: a
        fresh (len(worlds), size) float32 array."""
        cfg = self.config
        worlds = np.asarray(worlds, dtype=np.int64)
        agents = np.asarray(agents, dtype=np.int64)
        m = len(worlds)
        n_geo = 5 + 3 * (cfg.n_body + cfg.n_nearest)
        out = np.empty((m, observation_size(cfg)))
        for i in range(m):
            k, worm = worlds[i], agents[i]
            obs_lib.worm_observation_kernel(self.positions[k], self.velocities[k],
                                            float(self.head_theta[k, worm]), worm, cfg.n_body,
                                            cfg.n_nearest, self.length_scale, self.speed_scale,
                                            FAR, out[i, :n_geo])
        rows = self.topology.contact_link[worlds, agents]
        head = self.positions[worlds, agents, -1]
        scene = self.batch.scene
        c = n_geo
        out[:, c] = rows.sum(axis=1)
        out[:, c + 1] = rows.max(axis=1, initial=0.0)
        out[:, c + 2] = np.count_nonzero(rows >= 0.5, axis=1)
        out[:, c + 3] = self.topology.total_contact_link[worlds]
        out[:, c + 4] = self.topology.tangled_fraction[worlds]
        out[:, c + 5] = self.episode_steps[worlds] / self.max_steps
        na = cfg.n_actions
        out[:, c + 6:c + 6 + na] = self.last_actions[worlds, agents]
        if scene.kind == "dish":
            out[:, c + 6 + na] = head[:, 0] / scene.dish_radius
            out[:, c + 7 + na] = head[:, 1] / scene.dish_radius
        else:
            out[:, c + 6 + na:c + 8 + na] = 0.0
        out[:, c + 8 + na] = head[:, 2] / self.length_scale
        out = np.nan_to_num(out, nan=0.0, posinf=0.0, neginf=0.0)
        return np.clip(out, self.low, self.high).astype(np.float32)

    def observe(self, worm: int, world: int = 0) -> np.ndarray:
        """The observation table of ``WormTangleEnv`` for ``worm`` (a fresh float32 array)."""
        return self.observe_agents([world], [worm])[0]

    def info_agents(self, worlds, agents, terms, success) -> dict:
        """The ``info`` of each listed world's agent as arrays: current scores, flags and the
        reward terms (``unstable_message`` as an object array when any world blew up)."""
        worlds = np.asarray(worlds, dtype=np.int64)
        agents = np.asarray(agents, dtype=np.int64)
        top = self.topology
        info = {"total_contact_link": top.total_contact_link[worlds].copy(),
                "tangled_fraction": top.tangled_fraction[worlds].copy(),
                "own_contact_link": self.own_contact_link[worlds, agents].copy(),
                "mean_degree": top.mean_degree[worlds].copy(),
                "time": self.batch.times[worlds].astype(np.float64),
                "success": np.asarray(success, dtype=bool).reshape(len(worlds)).copy(),
                "unstable": self.unstable_worlds[worlds].copy(),
                "substepped": self.substepped[worlds].copy()}
        if info["unstable"].any():
            info["unstable_message"] = np.array([self.unstable_messages[k] for k in worlds],
                                                dtype=object)
        # the reward terms at zero where there are none (a reset): the same keys as a step
        info.update(terms if terms else {name: np.zeros(len(worlds))
                                         for name in self.zero_terms()})
        return info

    def info(self, worm: int, terms, success: bool = False, world: int = 0) -> dict:
        """The ``info`` of ``worm``: current scores, flags and the reward terms (if any)."""
        arrays = self.info_agents([world], [worm], None, [bool(success)])
        # the same keys at reset as after a step, numbers only (TorchRL builds its info spec
        # from reset and makes tensors of the values): the blow-up's message is the env's
        # ``unstable_message`` and a RuntimeWarning, not an info string
        arrays.pop("unstable_message", None)
        info = {name: value[0] for name, value in arrays.items()}
        if terms:
            info.update(terms)
        return typed_info(info)

    @staticmethod
    def zero_terms() -> dict:
        """Every reward term of ``reward_terms``, at zero: the ``info`` of a reset."""
        zeros = dict.fromkeys(rewards.TOPOLOGY_SCORES, 0.0)
        terms = rewards.topology_terms(zeros, zeros, 1.0, zeros)
        return {**terms, "reward_effort": 0.0, "reward_success": 0.0}

    def gait_spec(self) -> dict:
        drive = self.params.drive
        force_action = 2.0 * drive.force / self.force_max - 1.0
        return {"alpha": self.alpha, "control_dt": self.control_dt,
                "action": [self.alpha / self.alpha_max, float(np.clip(force_action, -1, 1))]
                + [0.0] * (self.config.n_actions - 2)}

    def render(self, width: int, height: int, world: int = 0) -> np.ndarray:
        from wormenv.render import render_frame

        scene = self.batch.scene
        dish = scene.dish_radius if scene.kind == "dish" else None
        return render_frame(self.positions[world], dish, width, height,
                            radius=self.params.worm.radius)
