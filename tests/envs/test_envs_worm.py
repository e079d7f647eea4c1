"""WormTangle-v0, WormUntangle-v0 and the PettingZoo worm_tangle_v0: API checkers, conventions."""
from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import wormenv  # noqa: F401  (registers the ids)
from agents import ChiralityGait
from wormenv.envs import worm_tangle_v0
from wormenv.envs.worm_tangle import WormTangleEnv, WormUntangleEnv

SMALL = {"n_worms": 3, "duration": 0.05}          # a few control steps, three worms


def test_registered_ids_and_module_prefix():
    for env_id, entry in [("WormTangle-v0", "worm_tangle:WormTangleEnv"),
                          ("WormUntangle-v0", "worm_tangle:WormUntangleEnv"),
                          ("MeanFieldTangle-v0", "meanfield_tangle:MeanFieldTangleEnv")]:
        assert gym.spec(env_id).entry_point == f"wormenv.envs.{entry}"
    # "module:id" imports wormenv first, so the ids work without an explicit import
    env = gym.make("wormenv:WormTangle-v0", **SMALL)
    assert isinstance(env.unwrapped, WormTangleEnv) and env.unwrapped.world.n_worms == 3
    assert gym.make("wormenv:MeanFieldTangle-v0").spec.id == "MeanFieldTangle-v0"


def test_gymnasium_and_sb3_checkers():
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make("WormTangle-v0", render_mode="rgb_array", width=32, height=32, **SMALL)
    check_env(env.unwrapped)                     # render check included (rgb_array)
    sb3_check_env(WormTangleEnv(**SMALL), warn=True)


def test_topology_once_per_control_step(monkeypatch):
    import wormenv.topology

    calls = []
    real = wormenv.topology.batch_tangle_stats

    def counting(curves, r=None, **kwargs):
        calls.append(np.shape(curves))
        return real(curves, r, **kwargs)

    monkeypatch.setattr(wormenv.topology, "batch_tangle_stats", counting)
    env = WormTangleEnv(**SMALL)
    env.reset(seed=0)
    for _ in range(3):
        env.step(env.action_space.sample())
    assert len(calls) == 1 + 3                    # reset, then one per step, not per term
    penv = worm_tangle_v0.parallel_env(**SMALL)
    calls.clear()
    penv.reset(seed=0)
    penv.step({a: penv.action_space(a).sample() for a in penv.agents})
    assert len(calls) == 2                        # shared by the three agents


def test_default_env_steps_with_finite_float32_observations():
    env = gym.make("WormTangle-v0")
    obs, info = env.reset(seed=1)
    assert obs.shape == (64,) and obs.dtype == np.float32
    assert info["total_contact_link"] == 0.0            # straight worms 4.2 mm apart
    gait = ChiralityGait.for_env(env, 2.0, seed=1)
    assert gait.template.tolist() == [1.0, 0.0]          # the gait is (+-1, 0) by default
    for _ in range(5):
        new, reward, terminated, truncated, info = env.step(gait.act())
        assert new is not obs and env.observation_space.contains(new)
        assert type(terminated) is bool and type(truncated) is bool
        assert isinstance(reward, float) and math.isfinite(reward)
        terms = [v for k, v in info.items() if k.startswith("reward_")]
        assert reward == pytest.approx(sum(terms))
        obs = new
    assert info["time"] == pytest.approx(5 * env.unwrapped.world.control_dt)


def test_kwargs_reach_the_simulator():
    from wormenv.params import preset

    env = WormTangleEnv(alpha=50.0, head_force=30.0, control_dt=10.2 * preset("paper-slow").dt,
                        scene="free", gamma=0.5, **SMALL)
    env.reset(seed=0)
    drive = env.world.params.drive
    assert (drive.alpha, drive.force, drive.gamma) == (50.0, 30.0, 0.5)
    assert env.world.force_max == 60.0 and env.world.alpha_max == 50.0
    assert env.world.substeps == 10                       # rounded to whole dt
    assert env.world.control_dt == pytest.approx(10 * env.simulator.dt)
    assert env.simulator.scene.kind == "free"
    assert env.gait_spec["alpha"] == 50.0


def test_vertical_head_force_is_an_optional_third_action():
    # a_2 = +1 pushes the agent's head up, -1 down (onto the dish floor)
    def head_height(a2):
        env = WormTangleEnv(vertical_force=True, vertical_max=None, **SMALL)
        assert env.action_space.shape == (3,) and env.observation_space.shape == (65,)
        assert env.gait_spec["action"][2] == 0.0
        env.reset(seed=0)
        for _ in range(4):
            obs, *_ = env.step(np.array([0.0, 0.0, a2], np.float32))
        assert obs[59:62].tolist() == [0.0, 0.0, a2]          # last action, three entries
        return env.simulator.positions[0, -1, 2]

    up, level, down = head_height(1.0), head_height(0.0), head_height(-1.0)
    assert up > level + 1.0 and level > down              # mm, after 4 control steps (24 ms)
    penv = worm_tangle_v0.parallel_env(vertical_force=True, **SMALL)
    assert penv.action_space("worm_0").shape == (3,)


def test_seeding_reproduces_and_distinguishes():
    def rollout(seed):
        env = WormTangleEnv(**SMALL)
        out = [env.reset(seed=seed)[0]]
        for i in range(3):
            out.append(env.step(np.array([0.5, 0.2 * i], np.float32))[0])
        return np.array(out)

    a, b, c = rollout(3), rollout(3), rollout(4)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_truncation_only_at_time_limit():
    env = WormTangleEnv(**SMALL)
    env.reset(seed=0)
    n = env.max_steps
    assert n == math.ceil(0.05 / env.world.control_dt - 1e-9)
    flags = [env.step(env.action_space.sample())[2:4] for _ in range(n)]
    assert all(not t and not tr for t, tr in flags[:-1])
    assert flags[-1] == (False, True)


def test_blow_up_terminates_with_flag_and_finite_values():
    # a head force 1000 q moves the head tens of mm per step: the simulator must raise
    env = WormTangleEnv(force_max=2.7e4, **SMALL)
    env.reset(seed=0)
    assert env.unstable_message == ""
    with pytest.warns(RuntimeWarning, match="the episode ends"):
        obs, reward, terminated, truncated, info = env.step(np.array([0.0, 1.0], np.float32))
    assert terminated and not truncated and info["unstable"]
    assert np.all(np.isfinite(obs)) and math.isfinite(reward)
    assert env.unstable_message              # the simulator says what blew up


def test_pettingzoo_bad_kwargs():
    for kwargs, name in [({"agent": 0}, "agent"), ({"max_cycles": 0}, "max_cycles"),
                         ({"colour": 1}, "colour"), ({"n_worms": 1.5}, "n_worms"),
                         ({"render_mode": "ansi"}, "render_mode"), ({"width": 2}, "width")]:
        with pytest.raises(ValueError, match=name):
            worm_tangle_v0.parallel_env(**kwargs)


@pytest.mark.parametrize("kwargs, name", [
    ({"n_worms": 0}, "n_worms"), ({"gamma": -1.0}, "gamma"), ({"task": "knit"}, "task"),
    ({"fidelity": "ultra"}, "fidelity"), ({"scene": "box"}, "scene"), ({"ic": "9_worms"}, "ic"),
    ({"control_dt": 0.0}, "control_dt"), ({"agent": 8}, "agent"), ({"alpha": float("inf")}, "alpha"),
    ({"success": "some"}, "success"), ({"untangled_below": 0.0}, "untangled_below"),
    ({"vertical_force": 1}, "vertical_force"),
    ({"vertical_max": 1e9}, "vertical_max"), ({"force_max": 1e9}, "force_max"), ({"render_mode": "ansi"}, "render_mode"),
    ({"colour": "red"}, "colour"), ({"preset": "slow"}, "preset"),
])
def test_bad_kwargs_fail_at_make(kwargs, name):
    with pytest.raises(ValueError, match=name):
        gym.make("WormTangle-v0", **kwargs)


def test_untangle_env_starts_tangled():
    env = gym.make("WormUntangle-v0", duration=0.002)
    obs, info = env.reset(seed=0)
    unwrapped = env.unwrapped
    assert unwrapped.world.n_worms == 21 and unwrapped.config.preset == "paper-fast"
    assert info["total_contact_link"] > 1.0
    assert info["own_contact_link"] == max(unwrapped.world.own)   # the most tangled worm
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert math.isfinite(reward) and "reward_success" in info
    # untangling is rewarded: the topology terms carry the opposite sign of the change
    assert info["reward_total_contact_link"] * (
        info["total_contact_link"] - unwrapped.world.previous["total_contact_link"]) <= 0


def test_untangle_env_with_segment_contact_starts_from_the_relaxed_tangle(reference_dir):
    # the reference tangle interpenetrates under closest-point contact, which the simulator
    # refuses; the env relaxes it first, keeping its topology
    env = gym.make("WormUntangle-v0", fidelity="accurate", duration=0.001)
    obs, info = env.reset(seed=0)
    assert np.all(np.isfinite(obs))
    assert info["total_contact_link"] > 4.0          # 5.8 for the unrelaxed tangle at 1.25 h
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert math.isfinite(reward) and not info.get("unstable", False)


def test_untangle_fallback_tangle_is_made_once_per_env(monkeypatch, tmp_path):
    # without ../shared the env starts from wormenv.sim.scenes' generated tangle; a stand-in
    # for tangled_blob (the real one simulates ~30 s; tests/sim checks it) records the calls
    from wormenv.sim import initial, scenes

    reference = initial.reference_dir() / "21_worms_tangled_IC.mat"
    if not reference.is_file():
        pytest.skip("the stand-in tangle is the reference file; without it "
                    "test_untangle_env_starts_tangled already runs the real fallback")
    worm = WormUntangleEnv(duration=0.002).world.params.worm
    tangle = initial.load_mat(reference).resampled(worm.n_edges)
    calls = []

    def fake_blob(n_worms, worm_params=None, rng=None, **kwargs):
        calls.append(n_worms)
        return initial.InitialCondition(tangle.positions.copy(), tangle.dish_radius,
                                        kwargs.get("name", "fake"))

    monkeypatch.setenv("WORMENV_SHARED", str(tmp_path / "no_shared"))
    monkeypatch.setenv("WORMENV_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(scenes, "_TANGLE_CACHE", {})
    monkeypatch.setattr(scenes, "tangled_blob", fake_blob)
    env = gym.make("WormUntangle-v0", duration=0.002)
    starts = []
    for seed in (0, 1):
        _, info = env.reset(seed=seed)
        starts.append(env.unwrapped.simulator.positions)
        assert info["total_contact_link"] > 1.0
    assert calls == [21]                                   # made once: at make, not per reset
    assert np.array_equal(starts[0], starts[1])             # the same tangle every episode
    assert np.allclose(starts[0], tangle.positions)
    first = []
    for seed in (0, 1, 1):
        env.reset(seed=seed)
        first.append(env.step(np.zeros(2, np.float32))[0])
    assert not np.array_equal(first[0], first[1])           # episodes differ by the seed
    assert np.array_equal(first[1], first[2])


def test_render_rgb_array():
    env = gym.make("WormTangle-v0", render_mode="rgb_array", width=64, height=48, **SMALL)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 3      # worms drawn on the dish


def test_pettingzoo_api_seed_and_render():
    from pettingzoo.test import parallel_api_test, parallel_seed_test, render_test

    parallel_api_test(worm_tangle_v0.parallel_env(**SMALL), num_cycles=6)
    parallel_seed_test(lambda: worm_tangle_v0.parallel_env(**SMALL), num_cycles=4)
    render_test(lambda render_mode=None: worm_tangle_v0.env(render_mode=render_mode, width=32,
                                                            height=32, **SMALL))


def test_pettingzoo_max_cycles():
    from pettingzoo.test import max_cycles_test

    class Small:
        @staticmethod
        def parallel_env(**kw):
            return worm_tangle_v0.parallel_env(**SMALL, **kw)

        @staticmethod
        def env(**kw):
            return worm_tangle_v0.env(**SMALL, **kw)

    max_cycles_test(Small)


def test_pettingzoo_team_and_own_reward_terms():
    env = worm_tangle_v0.parallel_env(n_worms=3, effort_weight=0.1)
    obs, infos = env.reset(seed=2)
    assert set(obs) == {"worm_0", "worm_1", "worm_2"}
    actions = {a: np.array([1.0, 0.0], np.float32) for a in env.agents}
    actions["worm_1"] = np.array([1.0, 1.0], np.float32)
    _, rewards, terms, truncs, infos = env.step(actions)
    team = {a: infos[a]["reward_total_contact_link"] + infos[a]["reward_tangled_fraction"]
            for a in infos}
    assert len({round(v, 12) for v in team.values()}) == 1        # shared by every agent
    assert infos["worm_0"]["reward_effort"] == pytest.approx(-0.1)
    assert infos["worm_1"]["reward_effort"] == pytest.approx(-0.2)
    for a, r in rewards.items():
        assert r == pytest.approx(sum(v for k, v in infos[a].items() if k.startswith("reward_")))


def test_observation_table_against_numpy():
    env = WormTangleEnv(n_worms=4)
    env.reset(seed=5)
    for _ in range(20):
        env.step(np.array([1.0, 0.5], np.float32))
    world = env.world
    x, v, theta = world.x, world.v, world.theta[0]
    obs = world.observe(0).astype(np.float64)
    c, s = np.cos(theta), np.sin(theta)
    rot = np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])
    head, scale = x[0, -1], world.length_scale
    assert obs[:2] == pytest.approx([c, s], abs=1e-6)
    assert obs[2:5] == pytest.approx(rot @ v[0, -1] / world.speed_scale, abs=1e-5)
    idx = np.round(np.linspace(0, x.shape[1] - 2, 8)).astype(int)
    body = (x[0, idx] - head) @ rot.T / scale
    assert obs[5:29] == pytest.approx(np.clip(body, -4, 4).ravel(), abs=1e-5)
    mids = (0.5 * (x[1:, 1:] + x[1:, :-1])).reshape(-1, 3)
    nearest = mids[np.argsort(np.linalg.norm(mids - head, axis=1))[:8]]
    assert obs[29:53] == pytest.approx(np.clip((nearest - head) @ rot.T / scale, -4, 4).ravel(),
                                       abs=1e-5)
    row = world.stats.contact_link[0]
    assert obs[53:56] == pytest.approx([row.sum(), row.max(), np.sum(row >= 0.5)], abs=1e-5)
    assert obs[56] == pytest.approx(world.stats.total_contact_link, abs=1e-5)
    assert obs[57] == pytest.approx(world.stats.tangled_fraction, abs=1e-6)
    assert obs[58] == pytest.approx(20 / env.max_steps)
    assert obs[59:61] == pytest.approx([1.0, 0.5])
    dish = env.simulator.scene.dish_radius
    assert obs[61:64] == pytest.approx([head[0] / dish, head[1] / dish, head[2] / scale],
                                       abs=1e-6)
    assert obs.size == 16 + 3 * (8 + 8) == env.observation_space.shape[0]


def test_untangle_success_terminates_with_bonus():
    # separate straight worms are out of any tangle: the first step succeeds
    env = gym.make("WormUntangle-v0", ic="8_worms", preset="paper-slow", success_bonus=5.0)
    env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(np.array([0.0, 0.0], np.float32))
    assert terminated and not truncated and info["success"] and not info["unstable"]
    assert info["reward_success"] == 5.0
    assert reward == pytest.approx(sum(v for k, v in info.items() if k.startswith("reward_")))


def test_untangled_success_is_t_c_below_the_untangled_band():
    """success="untangled": T_c < untangled_below ends the episode with the bonus, in the
    single env and, once for every worm, in the PettingZoo env; the 21-worm tangle (T_c 5.8)
    does not end on its first step, separate straight worms (T_c = 0) do."""
    from wormenv.envs import worm_tangle_v0

    env = gym.make("WormUntangle-v0", ic="8_worms", preset="paper-slow", success="untangled")
    env.reset(seed=0)
    *_, terminated, truncated, info = env.step(np.array([0.0, 0.0], np.float32))
    assert terminated and info["success"] and info["reward_success"] == 10.0
    assert info["total_contact_link"] < 1.3
    tangle = gym.make("WormUntangle-v0", success="untangled", duration=0.01)
    obs, info = tangle.reset(seed=0)
    assert info["total_contact_link"] > 4.0
    *_, terminated, truncated, info = tangle.step(np.array([0.0, 0.0], np.float32))
    assert not terminated and not info["success"] and info["reward_success"] == 0.0
    # the threshold moves the rule: below 1e-3 a first step of straight worms still succeeds
    # (T_c = 0), and above the tangle's T_c the tangle succeeds at once
    tangle = gym.make("WormUntangle-v0", success="untangled", untangled_below=50.0,
                      duration=0.01)
    tangle.reset(seed=0)
    *_, terminated, truncated, info = tangle.step(np.array([0.0, 0.0], np.float32))
    assert terminated and info["success"]
    par = worm_tangle_v0.parallel_env(ic="8_worms", task="untangle", success="untangled",
                                      preset="paper-slow", max_cycles=5)
    par.reset(seed=0)
    actions = {a: par.action_space(a).sample() for a in par.agents}
    _, rewards, terms, truncs, infos = par.step(actions)
    assert all(terms.values()) and not any(truncs.values()) and not par.agents
    assert all(infos[a]["reward_success"] == 10.0 and infos[a]["success"] for a in infos)
    par = worm_tangle_v0.parallel_env(task="untangle", success="untangled", preset="paper-fast",
                                      ic="21_worms_tangled_IC", n_worms=None, max_cycles=5)
    par.reset(seed=0)
    _, rewards, terms, truncs, infos = par.step({a: par.action_space(a).sample()
                                                 for a in par.agents})
    assert not any(terms.values()) and len(par.agents) == 21
    assert all(infos[a]["reward_success"] == 0.0 for a in infos)


def test_record_video(tmp_path):
    pytest.importorskip("moviepy", reason="RecordVideo needs moviepy (not a project dependency)")
    from gymnasium.wrappers import RecordVideo

    env = RecordVideo(gym.make("WormTangle-v0", render_mode="rgb_array", width=64, height=64,
                               **SMALL), str(tmp_path / "videos"), disable_logger=True)
    env.reset(seed=0)
    truncated = False
    while not truncated:
        *_, truncated, _ = env.step(env.action_space.sample())
    env.close()
    assert list((tmp_path / "videos").glob("*.mp4"))


@pytest.mark.parametrize("env_id, kwargs", [("WormTangle-v0", SMALL), ("MeanFieldTangle-v0", {})])
def test_human_render_mode_runs_headless(env_id, kwargs):
    import matplotlib

    matplotlib.use("Agg")                     # no display here: the window is drawn off-screen
    env = gym.make(env_id, render_mode="human", width=32, height=32, **kwargs)
    env.reset(seed=0)
    env.step(env.action_space.sample())
    assert env.render() is None
    assert env.unwrapped._figure is not None
    env.close()
    assert env.unwrapped._figure is None
