"""train.ppo / train.evaluate / agents loaders: a run is written, resumed, reloaded and compared."""
from __future__ import annotations

import csv
import json
import shutil

import numpy as np
import pytest

import wormenv  # noqa: F401
from agents import ChiralityGait, RandomPolicy, StraightPolicy, load_policy
from agents.trained import read_normalizer
from train import evaluate, ppo

TINY = ["n_envs=2", "n_steps=256", "batch_size=128", "n_epochs=2", "normalize=true",
        "eval_freq=512", "eval_episodes=3", "final_eval_episodes=3", "checkpoint_freq=512",
        "gammas=[2.0]"]


def _strict_json(path):
    """The file read as standard JSON: NaN or Infinity (which Python writes by default) fail."""
    return json.loads(path.read_text(),
                      parse_constant=lambda c: pytest.fail(f"{path.name} holds {c}"))


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """1024 steps of PPO with VecNormalize on MeanFieldTangle-v0 (seed 3)."""
    config = ppo.make_config("MeanFieldTangle-v0", seed=3, overrides=TINY)
    config["n_timesteps"] = 1024
    run = tmp_path_factory.mktemp("runs") / "tiny"
    results = ppo.train(config, run)
    return run, results


def test_the_older_nested_form_still_works():
    nested = ppo.load_hyperparams("MeanFieldTangle-v0", overrides=["ppo.gamma=0.9"])
    assert nested["ppo"]["gamma"] == 0.9 and "n_steps" in nested["ppo"]
    assert "n_steps" not in nested and nested["n_envs"] == 8
    flat = ppo.flatten_config(nested)
    assert flat["gamma"] == 0.9 and "ppo" not in flat


def test_config_is_the_zoo_block_plus_the_extras_and_rejects_unknown_envs():
    config = ppo.make_config("WormTangle-v0", seed=5, overrides=["learning_rate=1e-3",
                                                                 "env_kwargs.gamma=0.5"])
    assert config["seed"] == 5 and config["vec_env"] == "batched"     # from the wormenv: block
    assert config["learning_rate"] == 1e-3 and config["env_kwargs"] == {"gamma": 0.5}
    kwargs = ppo.ppo_kwargs(config)
    assert "n_steps" in kwargs and not {"vec_env", "n_envs", "eval_freq", "seed"} & set(kwargs)
    assert ppo.make_config("worm_tangle_v0")["multi_agent"] is True
    with pytest.raises(ValueError, match="env"):
        ppo.make_config("CartPole-v1")
    with pytest.raises(ValueError, match="env"):
        ppo.make_config("wormenv")
    with pytest.raises(ValueError, match="learning_rate"):
        ppo.ppo_kwargs({"learning_rate": "cos_1e-3"})
    assert ppo.ppo_kwargs({"learning_rate": "lin_1e-3"})["learning_rate"](0.5) == 5e-4


def test_a_run_writes_config_seed_results_curve_checkpoints_and_tensorboard(tiny_run):
    run, results = tiny_run
    config = json.loads((run / "config.json").read_text())
    assert config["seed"] == 3 and config["env_id"] == "MeanFieldTangle-v0"
    assert "stable_baselines3" in config["versions"]
    assert results["timesteps"] == 1024
    assert _strict_json(run / "results.json")["timesteps"] == 1024
    rows = {r["policy"]: r for r in results["comparison"]["rows"]}
    assert set(rows) == {"ppo", "gait_gamma_2"} and rows["ppo"]["episodes"] == 3
    assert results["evaluation"]["ppo"]["n_episodes"] == 3          # compare()'s form
    assert "mean_final_winding_count" in results["evaluation"]["gait_gamma_2"]
    # checkpoints every 512 env steps (256 calls of 2 envs), each with its normaliser
    names = sorted(p.name for p in (run / "checkpoints").iterdir())
    assert names == ["ppo_1024_steps.zip", "ppo_512_steps.zip",
                     "ppo_vecnormalize_1024_steps.npz", "ppo_vecnormalize_512_steps.npz"]
    curve = ppo.read_curve(run)
    assert list(curve["timesteps"]) == [512, 1024]
    assert (run / "learning_curve.png").stat().st_size > 1000
    assert list((run / "tb").rglob("events.out.tfevents.*"))
    assert (run / "vecnormalize.npz").is_file() and (run / "baselines.json").is_file()
    with pytest.raises(ValueError, match="already holds a run"):
        ppo.train(json.loads((run / "config.json").read_text()), run)


def test_resume_continues_the_step_count_and_the_normaliser(tiny_run, tmp_path):
    run = tmp_path / "resumed"
    shutil.copytree(tiny_run[0], run)
    before = read_normalizer(run / "checkpoints" / "ppo_vecnormalize_1024_steps.npz")
    episodes = ppo.read_monitor(run)
    results = ppo.resume(run, n_timesteps=2048)
    assert results["timesteps"] == 2048 and results["resumed_from"].endswith("ppo_1024_steps.zip")
    after = read_normalizer(run / "vecnormalize.npz")
    # 1024 more observations (plus the resets') on top of the checkpoint's count, not from zero
    assert before["obs_count"] + 1024 <= after["obs_count"] <= before["obs_count"] + 1024 + 16
    assert not np.allclose(before["obs_mean"], after["obs_mean"])
    assert list(ppo.read_curve(run)["timesteps"]) == [512, 1024, 1536, 2048]
    assert (run / "checkpoints" / "ppo_2048_steps.zip").is_file()
    # the first part's training episodes are kept, the resumed part's counted from step 1024
    after_episodes = ppo.read_monitor(run)
    n = len(episodes["returns"])
    assert n > 0 and len(after_episodes["returns"]) > n
    assert list(after_episodes["returns"][:n]) == list(episodes["returns"])
    assert after_episodes["timesteps"][n] > 1024 and after_episodes["timesteps"].max() <= 2048 + 16
    with pytest.raises(ValueError, match="no checkpoints"):
        ppo.train(json.loads((run / "config.json").read_text()), tmp_path / "empty", resume=True)


def test_a_late_checkpoint_resumes_with_a_seed_numpy_accepts(tiny_run, tmp_path):
    """650k steps in, seed + 7919 * steps passed 2**32 and PPO's np.random.seed refused it
    (ValueError): the resume seed wraps into [0, 2**31), and differs between checkpoints."""
    assert ppo.resume_seed(0, 650_000) < 2 ** 31
    assert ppo.resume_seed(0, 10 ** 7) + 16 < 2 ** 32          # worlds take seed + k
    assert ppo.resume_seed(0, 650_000) != ppo.resume_seed(0, 700_000)
    assert ppo.resume_seed(3, 1024) == 3 + 7919 * 1024          # small runs: as before
    run = tmp_path / "late"
    shutil.copytree(tiny_run[0], run)
    # pretend the checkpoint is 10^6 steps old: rename it and its normaliser
    folder = run / "checkpoints"
    (folder / "ppo_1024_steps.zip").rename(folder / "ppo_1000000_steps.zip")
    (folder / "ppo_vecnormalize_1024_steps.npz").rename(
        folder / "ppo_vecnormalize_1000000_steps.npz")
    import zipfile
    with zipfile.ZipFile(folder / "ppo_1000000_steps.zip") as archive:
        entries = {name: archive.read(name) for name in archive.namelist()}
    data = json.loads(entries["data"])
    data["num_timesteps"] = 1_000_000
    entries["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(folder / "ppo_1000000_steps.zip", "w") as archive:
        for name, blob in entries.items():
            archive.writestr(name, blob)
    config = json.loads((run / "config.json").read_text())
    config["final_eval_episodes"] = 0
    (run / "config.json").write_text(json.dumps(config))
    results = ppo.resume(run, n_timesteps=1_000_512)
    assert results["timesteps"] == 1_000_512


def test_a_model_saved_with_vecnormalize_plays_back_with_the_same_returns(tiny_run):
    """Weights-only playback (load_policy) = SB3's own model + VecNormalize, on the same seeds."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from agents.trained import apply_normalizer
    from train.envs import SeedCycle, make_env

    run, _ = tiny_run
    seeds = [20_000, 20_001, 20_002]
    model = PPO.load(run / "model.zip", device="cpu")     # our own file, in a test
    venv = VecNormalize(DummyVecEnv([lambda: SeedCycle(make_env("MeanFieldTangle-v0"), seeds)]),
                        training=False, norm_reward=False)
    apply_normalizer(venv, read_normalizer(run / "vecnormalize.npz"))
    sb3_returns = []
    obs = venv.reset()
    total = 0.0
    while len(sb3_returns) < len(seeds):
        action, _ = model.predict(obs, deterministic=True)
        obs, reward, done, _ = venv.step(action)
        total += float(venv.get_original_reward()[0])
        if done[0]:
            sb3_returns.append(total)
            total = 0.0
    ours = evaluate.evaluate_policies({"ppo": load_policy(run)},
                                      {"env_id": "MeanFieldTangle-v0"}, seeds, progress=False)
    assert ours["ppo"]["returns"] == pytest.approx(sb3_returns, abs=1e-9)
    assert load_policy(run).normalizer.enabled


def test_evaluate_writes_the_documented_columns_plots_and_video(tiny_run, tmp_path):
    run, _ = tiny_run
    out = tmp_path / "eval"
    assert evaluate.main([str(run), "--gammas", "0.1", "2", "--straight", "--random",
                          "--episodes", "3", "--out", str(out), "--video", "--no-progress"]) == 0
    with (out / "evaluation.csv").open() as fh:
        reader = csv.DictReader(fh)
        rows = list(reader)
    assert tuple(reader.fieldnames) == evaluate.COLUMNS
    assert [r["policy"] for r in rows] == ["tiny", "gait_gamma_0.1", "gait_gamma_2", "straight",
                                           "random"]
    by = {r["policy"]: r for r in rows}
    assert float(by["tiny"]["diff_return_mean"]) == 0.0          # the reference is the model
    # paired differences are differences of the per-seed returns
    saved = _strict_json(out / "evaluation.json")
    diff = np.subtract(saved["returns"]["gait_gamma_2"], saved["returns"]["tiny"])
    assert float(by["gait_gamma_2"]["diff_return_mean"]) == pytest.approx(diff.mean())
    assert float(by["straight"]["effort"]) == 0.0 and float(by["gait_gamma_2"]["effort"]) == 1.0
    assert "| policy | episodes | return_mean |" in (out / "evaluation.md").read_text()
    for name in ("curves.png", "score_vs_gamma.png", "side_by_side.gif"):
        assert (out / name).stat().st_size > 1000


def test_evaluate_rejects_bad_input(tmp_path):
    with pytest.raises(ValueError, match="env"):
        evaluate.main(["--gammas", "2", "--episodes", "1"])
    with pytest.raises(ValueError, match="env-kwargs"):
        evaluate.main(["--env", "MeanFieldTangle-v0", "--env-kwargs", "[1]"])
    with pytest.raises(ValueError, match="episodes"):
        evaluate.main(["--env", "MeanFieldTangle-v0", "--episodes", "0"])
    with pytest.raises(ValueError, match="path"):
        load_policy(tmp_path)


def test_tiny_ppo_beats_a_random_policy_on_fixed_seeds(tmp_path):
    config = ppo.make_config("MeanFieldTangle-v0", seed=1, overrides=[
        "eval_freq=100000", "eval_episodes=2", "final_eval_episodes=0", "gammas=[]",
        "learning_rate=1e-3"])
    config["n_timesteps"] = 32768     # about 30 s of CPU; the default 300k reaches 3.8 (docs)
    ppo.train(config, tmp_path / "run")
    seeds = range(30_000, 30_100)
    results = evaluate.evaluate_policies({"ppo": load_policy(tmp_path / "run"), "random": "random"},
                                         config, seeds, progress=False)
    rows = {r["policy"]: r for r in evaluate.table_rows(results, "MeanFieldTangle-v0", "random")}
    # paired by seed: PPO's count exceeds the random policy's by more than 2.5 standard errors
    # (measured: 2.09 against 1.20, difference 0.89 +- 0.22)
    assert rows["ppo"]["diff_return_mean"] > 2.5 * rows["ppo"]["diff_return_sem"] > 0


def test_paired_evaluation_is_reproducible():
    a = evaluate.compare({"g": 2.0}, "MeanFieldTangle-v0", episodes=4)
    b = evaluate.compare({"g": 2.0}, "MeanFieldTangle-v0", episodes=4)
    assert a["g"]["returns"] == b["g"]["returns"]


def test_scripted_policies_reject_bad_arguments():
    with pytest.raises(ValueError, match="gamma"):
        ChiralityGait(0.0, [1.0])
    with pytest.raises(ValueError, match="action_template"):
        ChiralityGait(1.0, [])
    with pytest.raises(ValueError, match="action_template"):
        StraightPolicy([np.nan])
    with pytest.raises(ValueError, match="n_actions"):
        RandomPolicy(0)
    assert np.array_equal(RandomPolicy(2, seed=4).act(), RandomPolicy(2, seed=4).act())
    assert StraightPolicy([1.0, -0.5]).act().tolist() == [0.0, -0.5]


def test_export_writes_weights_only_that_act_as_the_run(tiny_run, tmp_path):
    from train.export import export_weights

    run, _ = tiny_run
    out = export_weights(run, tmp_path / "weights")
    assert sorted(p.name for p in out.iterdir()) == ["config.json", "policy.pth",
                                                    "vecnormalize.npz"]
    ours, theirs = load_policy(out), load_policy(run)
    assert ours.normalizer.enabled
    obs = np.random.default_rng(0).uniform(-1, 1, (16,) + theirs.model.observation_space.shape)
    obs = obs.astype(np.float32)
    assert np.array_equal(ours.act(obs), theirs.act(obs))
    (out / "config.json").unlink()
    with pytest.raises(ValueError, match="config.json"):
        load_policy(out)
