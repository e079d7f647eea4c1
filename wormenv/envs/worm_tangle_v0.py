"""PettingZoo worm_tangle_v0: every worm in the dish is an agent with identical spaces.

    from wormenv.envs import worm_tangle_v0
    env = worm_tangle_v0.parallel_env(n_worms=8, max_cycles=500)
    observations, infos = env.reset(seed=0)
    actions = {agent: env.action_space(agent).sample() for agent in env.agents}
    observations, rewards, terminations, truncations, infos = env.step(actions)

``parallel_env`` is the native parallel env; ``raw_env`` its AEC form (``parallel_to_aec``) and
``env`` the AEC form with PettingZoo's order-enforcing checks.

Each agent ``worm_i`` sees the observation table of ``WormTangleEnv`` from its own head and acts
with the same Box(-1, 1, (n_a,)) head command (n_a = 2, 3 with ``vertical_force``). Rewards, per control step, with s = +1 (tangle) or
-1 (untangle):

    r_i = s (w_c dT_c + w_f dT_f)          shared team term (the same for every agent)
          + s w_l dC_i - c_e |a_i|^2        per-agent terms (own contact link, effort)
          + b [success_i]                   untangle only

and every term is in ``infos[agent]``. With ``success="agent"`` (default) the bonus is paid on
every step that worm i has no tangle-graph edge, since agents do not leave the episode one by one
(their worms stay in the dish); with ``success="all"`` it is paid once, to every agent, on the
step the graph loses its last edge, and with ``success="untangled"`` on the step T_c falls below
``untangled_below`` (default 1.3, the paper's untangled band). All agents end together:
``terminations`` on a numerical blow-up (``info["unstable"]``) or, in the untangle task, when the
tangle graph has no edge left (``success="untangled"``: when T_c < ``untangled_below``);
``truncations`` after ``max_cycles`` steps (default: ``duration`` / ``control_dt``, alpha t = 100).
Arguments are those of ``WormTangleEnv`` (``agent`` excepted) plus ``max_cycles``.
"""
from __future__ import annotations

import functools
from collections.abc import Mapping

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv
from pettingzoo.utils import parallel_to_aec, wrappers

from wormenv._validate import UnknownArgumentError, check_int, check_keys
from wormenv.envs.boundary import as_action
from wormenv.envs.rendering import RENDER_MODES, FrameRenderer, world_frame
from wormenv.envs.worm_core import WormEnvConfig, WormWorld, observation_size


class WormTangleParallelEnv(FrameRenderer, ParallelEnv):
    """Every worm an agent; shared team reward from T_c and T_f plus per-agent terms."""

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 30, "name": "worm_tangle_v0",
                "is_parallelizable": True}

    def __init__(self, render_mode: str | None = None, max_cycles: int | None = None,
                 width: int = 256, height: int = 256, **kwargs):
        if "agent" in kwargs:
            raise UnknownArgumentError("worm_tangle_v0 got an unexpected keyword argument "
                                       "'agent': every worm is an agent")
        check_keys("worm_tangle_v0", kwargs,
                   ["render_mode", "max_cycles", "width", "height",
                    *(f for f in WormEnvConfig.__dataclass_fields__ if f != "agent")])
        self._init_render(render_mode, width, height)
        self.config = WormEnvConfig(**kwargs)
        self.world = WormWorld(self.config)
        self.max_cycles = (self.world.max_steps if max_cycles is None
                           else check_int("max_cycles", max_cycles, 1, 10 ** 8))
        self.possible_agents = [f"worm_{i}" for i in range(self.world.n_worms)]
        self.agents = []
        self._index = {a: i for i, a in enumerate(self.possible_agents)}
        n = observation_size(self.config)
        self._obs_space = spaces.Box(self.world.low.astype(np.float32),
                                     self.world.high.astype(np.float32), (n,), np.float32)
        self._act_space = spaces.Box(-1.0, 1.0, (self.config.n_actions,), np.float32)
        self._rng = None
        self._started = False

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent):
        return self._obs_space

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent):
        return self._act_space

    @property
    def gait_spec(self) -> dict:
        return self.world.gait_spec()

    def reset(self, seed=None, options=None):
        if seed is not None or self._rng is None:
            self._rng = np.random.default_rng(seed)
        self.world.reset(self._rng)
        # every worm is commanded from the first step on; until then it holds the gait
        self.agents = list(self.possible_agents)
        self._steps = 0
        self._started = True
        observations = {a: self.world.observe(self._index[a]) for a in self.agents}
        infos = {a: self._info(self._index[a], None) for a in self.agents}
        return observations, infos

    def step(self, actions):
        world = self.world
        if not self._started:
            raise RuntimeError("worm_tangle_v0: call reset() before step()")
        if not self.agents:
            raise RuntimeError("worm_tangle_v0: the episode has ended (terminated or "
                               "truncated); call reset() before step()")
        if not isinstance(actions, Mapping):
            raise ValueError(f"actions must be a dict from agent names ({self.agents[0]!r}, "
                             f"...) to actions, got {type(actions).__name__}")
        unknown = [a for a in actions if a not in self._index]
        if unknown:
            # a typo would silently leave that worm on the scripted gait
            raise ValueError(f"actions has unknown agent(s) {unknown}; agents are "
                             f"{self.agents}")
        # check every action before any reaches the simulator
        checked = {agent: as_action(actions[agent], self._act_space.shape, f"actions[{agent!r}]")
                   for agent in self.agents if agent in actions}
        # an agent with no action this step keeps the scripted gait's command
        used = {agent: world.command(self._index[agent],
                                     checked.get(agent, world.gait_spec()["action"]))
                for agent in self.agents}
        ok = world.advance()
        self._steps += 1
        # the team's end of the untangle task: no tangle-graph edge left, or with
        # success="untangled" T_c below the untangled band (WormWorld.success_agents)
        cfg = self.config
        if cfg.task != "untangle":
            all_out = False
        elif cfg.success == "untangled":
            all_out = ok and world.stats.total_contact_link < cfg.untangled_below
        else:
            all_out = ok and not np.any(world.stats.adjacency)
        terminated = (not ok) or all_out
        truncated = (not terminated) and self._steps >= self.max_cycles
        observations, rewards, terminations, truncations, infos = {}, {}, {}, {}, {}
        for agent in self.agents:
            i = self._index[agent]
            terms = world.reward_terms(i, used[agent])
            if cfg.task == "untangle" and cfg.success in ("all", "untangled"):
                terms["reward_success"] = self.config.success_bonus if all_out else 0.0
            observations[agent] = world.observe(i)
            rewards[agent] = float(sum(terms.values()))
            terminations[agent] = bool(terminated)
            truncations[agent] = bool(truncated)
            infos[agent] = self._info(i, terms, success=ok and world.success(i))
        if terminated or truncated:
            self.agents = []
        if self.render_mode == "human":
            self.render()
        return observations, rewards, terminations, truncations, infos

    def _info(self, i, terms, success=False) -> dict:
        return self.world.info(i, terms, success)

    _window_title = "worm_tangle_v0"

    def _frame(self):
        if self.world.sim is None:
            raise RuntimeError("call reset() before render()")
        # every worm is an agent here, so none is singled out: the corner says step and T_c
        return world_frame(self.world, self.width, self.height)


def parallel_env(**kwargs) -> WormTangleParallelEnv:
    """The native parallel env (arguments: see the module docstring)."""
    return WormTangleParallelEnv(**kwargs)


def raw_env(**kwargs):
    """The AEC form of the parallel env, without checks."""
    return parallel_to_aec(WormTangleParallelEnv(**kwargs))


def env(**kwargs):
    """The AEC env with PettingZoo's order-enforcing wrapper."""
    return wrappers.OrderEnforcingWrapper(raw_env(**kwargs))
