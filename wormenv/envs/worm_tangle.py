"""WormTangle-v0 and WormUntangle-v0: steer one worm's head among scripted worms in a dish.

Both compose the rod simulator (:mod:`wormenv.sim`) and the tangle measures
(:mod:`wormenv.topology`) through :class:`wormenv.envs.worm_core.WormWorld`; the simulator knows
nothing of rewards. The other worms run the paper's stochastic chirality-number gait.
"""
from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from wormenv._validate import check_keys
from wormenv.envs.rendering import RENDER_MODES_3D, FrameRenderer, world_frame, world_frame_3d
from wormenv.envs.worm_core import WormEnvConfig, WormWorld, observation_size


class WormTangleEnv(FrameRenderer, gym.Env):
    """One learning worm among N scripted worms (default 8, the paper's ``8_worms`` dish).

    ## Description
    The rod model of supplement sec. 2.2 with the head drive of eq. 11 runs in a dish. Every worm
    but the agent's follows the stochastic gait (turn at +-alpha, reverse at rate
    alpha / (2 pi gamma)); the agent sets its worm's turning rate and head-force magnitude each
    control step. The score is how tangled the worms are: the total contact link per worm T_c
    (eq. 3), the tangled fraction T_f (eq. 19) and the agent's own contact link
    C_a = sum_j cLk_aj (eq. 2, tube radius r = h_eff = 1.25 h). Topology is computed once per
    control step, Lk only for pairs of worms that touch. With the scripted gait as the agent
    (``agents.ChiralityGait``), gamma = 2 raises T_c and gamma = 0.1 does not (tests/envs).

    ## Action space
    ``Box(-1, 1, (n_a,), float32)``, n_a = 2, or 3 with ``vertical_force=True``:

    | index | action                 | scaling                                      |
    |-------|------------------------|----------------------------------------------|
    | 0     | turning rate of n_theta| a * ``alpha_max`` rad/s (default alpha)      |
    | 1     | head-force magnitude   | (a + 1) / 2 * ``force_max`` uN (default 2 q) |
    | (2)   | vertical head force    | a * ``vertical_max`` uN, + up (default q)    |

    The scripted gait is a = (+-alpha / alpha_max, 2 q / force_max - 1) = (+-1, 0) by default
    (and a_2 = 0). The vertical force is a control input outside eq. 11, whose drive is
    horizontal (``Simulator.set_head_command``'s ``vertical``).

    ## Observation space
    ``Box(float32, (14 + n_a + 3 (n_body + n_nearest),))``, 64 by default. Lengths in units of L / 4
    (10 mm), velocities of alpha L / 4, vectors in the head frame (x along n_theta, z up):

    | index              | observation                                              |
    |--------------------|----------------------------------------------------------|
    | 0-1                | own head direction n_theta (cos theta, sin theta), world |
    | 2-4                | own head velocity                                        |
    | next 3 n_body      | own body: n_body vertices from tail to neck, rel. head   |
    | next 3 n_nearest   | the nearest link midpoints of other worms, rel. head     |
    |                    | (nearest first; absent ones at 4, i.e. 40 mm ahead)      |
    | next 3             | own contact-link row: sum_j cLk_aj, max_j, #{cLk >= 1/2} |
    | next 2             | T_c, T_f                                                 |
    | next 1             | elapsed fraction of the episode                          |
    | next n_a           | last action                                              |
    | last 3             | head x, y over the dish radius (0 without dish), z       |

    ## Rewards
    Per control step, with s = +1 ("tangle") or -1 ("untangle"):
    ``reward = s (w_c dT_c + w_f dT_f + w_l dC_a) - c_e |a|^2 + b [success]``.
    ``info`` holds each term (``reward_total_contact_link``, ``reward_tangled_fraction``,
    ``reward_own_contact_link``, ``reward_effort``, ``reward_success``) and the current
    ``total_contact_link``, ``tangled_fraction``, ``own_contact_link``, ``mean_degree``,
    ``time`` (s), ``agent``, ``success`` and ``unstable``.

    ## Starting state
    The ``ic`` layout (default ``8_worms``: straight worms 4.17 mm apart, heads alternating,
    dish radius 35 mm) with the reference files' spread of heights and in-plane jitter drawn
    from the reset seed; other ``n_worms`` get a column of straight worms at the same spacing.
    Head directions start along the heads' tangents, turning directions at random.

    ## Episode end
    ``terminated``: success (untangle task only, see WormUntangle-v0) or a numerical blow-up of
    the simulator (``info["unstable"] = True``; the last good state is observed, the step
    earns no topology reward). ``truncated``: after ``duration`` seconds (default alpha t = 100).

    ## Arguments
    | argument          | default        | meaning                                              |
    |-------------------|----------------|------------------------------------------------------|
    | ``n_worms``       | 8              | number of worms (with the default ic)                |
    | ``gamma``         | 2.0            | chirality number of the scripted worms               |
    | ``alpha``         | preset         | turning rate alpha of the gait, 1/s                  |
    | ``head_force``    | preset         | head force q, uN                                     |
    | ``alpha_max``     | alpha          | turning rate at a_0 = 1, rad/s                       |
    | ``force_max``     | 2 q            | force at a_1 = 1, uN (at most 1000 q)                |
    | ``vertical_force``| False          | add the vertical head force a_2                      |
    | ``vertical_max``  | q              | vertical force at a_2 = 1, uN (at most 1000 q)       |
    | ``control_dt``    | 16 dt          | seconds between actions (rounded to whole dt)        |
    | ``duration``      | 100 / alpha    | episode length, s                                    |
    | ``fidelity``      | "fast"         | simulator fidelity: "fast", "paper", "accurate"      |
    | ``scene``         | "dish"         | "dish" or "free"                                     |
    | ``ic``            | None           | a named layout (wormenv.sim.initial.NAMED), an       |
    |                   |                | InitialCondition or an (N, n, 3) array               |
    | ``preset``        | "paper-slow"   | parameter preset                                     |
    | ``task``          | "tangle"       | "tangle" or "untangle" (the reward's sign)           |
    | ``agent``         | 0              | index of the learning worm                           |
    | ``n_nearest``     | 8              | neighbour segments observed                          |
    | ``n_body``        | 8              | own body points observed                             |
    | ``contact_radius``| 1.25 h         | tube radius r of the contact link, mm                |
    | ``weight_*``      | 1, 1, 0.5      | w_c, w_f, w_l (``weight_total_contact_link``, ...)   |
    | ``effort_weight`` | 1e-3           | c_e                                                  |
    | ``success``       | "agent"        | untangle: "agent" or "all" worms out of the tangle,  |
    |                   |                | or "untangled": T_c < ``untangled_below``            |
    | ``untangled_below``| 1.3           | T_c of "untangled" (the paper's untangled band)      |
    | ``success_bonus`` | 10             | b                                                    |
    | ``param_changes`` | {}             | more changes to the preset (``Params.replace`` keys) |
    | ``render_mode``   | None           | "rgb_array" or "human"                               |
    | ``width``, ``height`` | 256        | frame size                                           |
    """

    metadata = {"render_modes": list(RENDER_MODES_3D), "render_fps": 30}
    _defaults: dict = {}

    def __init__(self, render_mode: str | None = None, width: int = 256, height: int = 256,
                 **kwargs):
        check_keys(f"{type(self).__name__}.__init__()", kwargs,
                   ["render_mode", "width", "height", *WormEnvConfig.__dataclass_fields__])
        self._init_render(render_mode, width, height)
        self.config = WormEnvConfig(**{**self._defaults, **kwargs})
        self.world = WormWorld(self.config)
        self.action_space = spaces.Box(-1.0, 1.0, (self.config.n_actions,), np.float32)
        n = observation_size(self.config)
        self.observation_space = spaces.Box(self.world.low.astype(np.float32),
                                            self.world.high.astype(np.float32), (n,), np.float32)
        self.agent = self.config.agent
        self._ready = False

    @property
    def gait_spec(self) -> dict:
        """How the paper's gait reads in this env's actions (see ``agents.ChiralityGait``)."""
        return self.world.gait_spec()

    @property
    def max_steps(self) -> int:
        return self.world.max_steps

    @property
    def simulator(self):
        """The current episode's :class:`wormenv.sim.Simulator` (read it, do not step it)."""
        return self.world.sim

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.world.reset(self.np_random)
        if self.config.agent is None:    # the most tangled worm
            self.agent = int(np.argmax(self.world.own))
        # the agent's head is commanded from the first step; until then it keeps the gait
        self._ready = True
        return self.world.observe(self.agent), self._info(None)

    def step(self, action):
        if not self._ready:
            raise RuntimeError("call reset() before step()")
        world = self.world
        a = world.command(self.agent, action)
        ok = world.advance()
        terms = world.reward_terms(self.agent, a)
        reward = float(sum(terms.values()))
        success = ok and world.success(self.agent)
        terminated = bool(success or not ok)
        truncated = bool(not terminated and world.steps >= world.max_steps)
        if self.render_mode == "human":
            self.render()
        return world.observe(self.agent), reward, terminated, truncated, self._info(terms, success)

    def _info(self, terms, success=False) -> dict:
        return {**self.world.info(self.agent, terms, success), "agent": np.int64(self.agent)}

    @property
    def unstable_message(self) -> str:
        """What the simulator said when the episode ended on a blow-up ("" otherwise)."""
        return self.world.unstable_message

    @property
    def _window_title(self) -> str:
        return type(self).__name__

    def _frame(self):
        if not self._ready:
            raise RuntimeError("call reset() before render()")
        return world_frame(self.world, self.width, self.height, highlight=[self.agent])

    def _frame_3d(self):
        if not self._ready:
            raise RuntimeError("call reset() before render()")
        return world_frame_3d(self.world, self.width, self.height, highlight=[self.agent])


class WormUntangleEnv(WormTangleEnv):
    """Start in a tangle and get out: the fast (untangling) gait of the paper's 21-worm runs.

    Same observation, action and reward terms as :class:`WormTangleEnv` with s = -1 (decreases
    of T_c, T_f and C_a are rewarded) and a success bonus. Differences:

    ## Starting state
    ``ic`` = ``21_worms_tangled_IC``: the authors' simulated 21-worm tangle when
    ``../shared/reference`` is present, otherwise a tangle the project generates
    (``wormenv.sim.scenes.tangled_blob``), made once per env: episodes differ by the
    simulator's seed (noise, turning directions, flips). Preset ``paper-fast`` (alpha = 253 /s, q = 0.56 mN,
    dt = 37 us) with its gamma = 0.2 for the scripted worms. ``agent`` = None picks the worm with
    the largest own contact link at reset.

    ## Episode end
    ``terminated`` on success: the agent's worm has no tangle-graph edge left (C_aj < 1/2 for
    all j), with ``success="all"`` the graph has no edge at all, with ``success="untangled"``
    the total contact link T_c is below ``untangled_below`` (1.3: the paper's untangled runs
    have T_c^e < 1.3); or on a blow-up.
    ``truncated`` after alpha t = 300.

    ## Arguments
    As WormTangleEnv, with defaults ``task="untangle"``, ``preset="paper-fast"``,
    ``gamma=None`` (the preset's), ``n_worms=None`` (from the ic), ``agent=None``.
    """

    _defaults = {"task": "untangle", "preset": "paper-fast", "gamma": None, "n_worms": None,
                 "agent": None}
