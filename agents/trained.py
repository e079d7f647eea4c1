"""Loaders for trained policies: a model saved by ``train/ppo.py`` acts like a scripted gait.

**Security.** A stable-baselines3 ``model.zip`` holds cloudpickle data (its ``data`` entry), and
``PPO.load`` unpickles it, which runs whatever code the file's author put there. So
:func:`load_policy` never calls ``PPO.load`` on a run folder of ours: it reads only the zip's
``policy.pth`` with ``torch.load(weights_only=True)`` and rebuilds the policy from the run's own
``config.json`` (env id, env kwargs, policy kwargs), and reads the observation normaliser from
``vecnormalize.npz`` (``numpy.load(allow_pickle=False)``). A foreign SB3 zip, with no config of
ours beside it, can only be loaded by unpickling; that is refused unless ``trust=True``
(``--trust`` on the command line).
"""
from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np

NORMALIZER_FILE = "vecnormalize.npz"
CONFIG_FILE = "config.json"
WEIGHTS_FILE = "policy.pth"     # a model zip's weights entry, also shipped alone (pretrained/)
PRETRAINED_DIR = Path(__file__).resolve().parent / "pretrained"

# policy_kwargs["activation_fn"] may be given by name (as in RL Zoo's YAML): only these names.
ACTIVATIONS = ("Tanh", "ReLU", "ELU", "LeakyReLU", "GELU", "SiLU", "Sigmoid")


def build_policy_kwargs(policy_kwargs: dict | None) -> dict:
    """``policy_kwargs`` from a config (JSON / YAML) with ``activation_fn`` given by name."""
    import torch.nn as nn

    kwargs = dict(policy_kwargs or {})
    act = kwargs.get("activation_fn")
    if isinstance(act, str):
        name = act.split(".")[-1]
        if name not in ACTIVATIONS:
            raise ValueError(f"policy_kwargs.activation_fn must be one of {list(ACTIVATIONS)}, "
                             f"got {act!r}")
        kwargs["activation_fn"] = getattr(nn, name)
    return kwargs


# ---- the observation / reward normaliser, saved without pickle ----------------------------------

def save_normalizer(venv, path) -> Path:
    """Write a ``VecNormalize``'s statistics and settings as a plain ``.npz`` (no pickle)."""
    path = Path(path)
    arrays = {"clip_obs": venv.clip_obs, "clip_reward": venv.clip_reward, "gamma": venv.gamma,
              "epsilon": venv.epsilon, "norm_obs": venv.norm_obs,
              "norm_reward": venv.norm_reward}
    if venv.norm_obs:
        arrays.update(obs_mean=venv.obs_rms.mean, obs_var=venv.obs_rms.var,
                      obs_count=venv.obs_rms.count)
    arrays.update(ret_mean=venv.ret_rms.mean, ret_var=venv.ret_rms.var,
                  ret_count=venv.ret_rms.count)
    np.savez(path, **{k: np.asarray(v, dtype=np.float64) for k, v in arrays.items()})
    return path


def read_normalizer(path) -> dict:
    """The arrays written by :func:`save_normalizer` (float64; flags as bools)."""
    with np.load(path, allow_pickle=False) as data:
        out = {k: np.array(data[k]) for k in data.files}
    for flag in ("norm_obs", "norm_reward"):
        out[flag] = bool(out[flag])
    return out


def apply_normalizer(venv, stats: dict) -> None:
    """Load statistics from :func:`read_normalizer` into a ``VecNormalize`` (shapes checked)."""
    if stats["norm_obs"]:
        if venv.obs_rms.mean.shape != stats["obs_mean"].shape:
            raise ValueError(f"normaliser has observation shape {stats['obs_mean'].shape}, the "
                             f"env {venv.obs_rms.mean.shape}")
        venv.obs_rms.mean = stats["obs_mean"].copy()
        venv.obs_rms.var = stats["obs_var"].copy()
        venv.obs_rms.count = float(stats["obs_count"])
    venv.ret_rms.mean = stats["ret_mean"].copy()
    venv.ret_rms.var = stats["ret_var"].copy()
    venv.ret_rms.count = float(stats["ret_count"])


class ObservationNormalizer:
    """``VecNormalize.normalize_obs`` with saved statistics (frozen, as at evaluation)."""

    def __init__(self, stats: dict):
        self.enabled = stats["norm_obs"]
        self.mean = stats.get("obs_mean")
        self.scale = (np.sqrt(stats["obs_var"] + stats["epsilon"]) if self.enabled else None)
        self.clip = float(stats["clip_obs"])

    def __call__(self, obs):
        if not self.enabled:
            return obs
        obs = np.asarray(obs, dtype=np.float64)
        return np.clip((obs - self.mean) / self.scale, -self.clip, self.clip).astype(np.float32)


# ---- policies --------------------------------------------------------------------------------

class TrainedPolicy:
    """A trained SB3 policy with ``act(obs)`` / ``predict(...)``, plus the run's config.

    ``model`` is an SB3 algorithm or a bare ``BasePolicy`` (both have ``predict``);
    ``normalizer`` maps a raw env observation to what the policy saw in training.
    """

    def __init__(self, model, config: dict | None = None, deterministic: bool = True,
                 normalizer=None):
        self.model = model
        self.config = config or {}
        self.deterministic = deterministic
        self.normalizer = normalizer

    def reset(self, seed=None) -> None:
        """Trained policies here are feed-forward: nothing to reset (kept for the gait API)."""

    def _obs(self, observation):
        return self.normalizer(observation) if self.normalizer is not None else observation

    def act(self, observation):
        action, _ = self.model.predict(self._obs(observation), deterministic=self.deterministic)
        return action

    def predict(self, observation, state=None, episode_start=None, deterministic=None):
        det = self.deterministic if deterministic is None else deterministic
        return self.model.predict(self._obs(observation), state=state,
                                  episode_start=episode_start, deterministic=det)


def _find_config(model_path: Path) -> Path | None:
    """config.json beside the model, or one folder up (checkpoints/ and best/ of a run)."""
    for folder in (model_path.parent, model_path.parent.parent):
        if (folder / CONFIG_FILE).is_file():
            return folder / CONFIG_FILE
    return None


def _normalizer_path(model_path: Path, run: Path) -> Path | None:
    """The normaliser saved with this model: a checkpoint's own, else the run's."""
    name = model_path.name
    if "_steps.zip" in name:              # checkpoints/ppo_<N>_steps.zip
        prefix, steps = name[:-len("_steps.zip")].rsplit("_", 1)
        own = model_path.parent / f"{prefix}_vecnormalize_{steps}_steps.npz"
        if own.is_file():
            return own
    for candidate in (model_path.parent / NORMALIZER_FILE, run / NORMALIZER_FILE):
        if candidate.is_file():
            return candidate
    return None


def read_policy_weights(model_path) -> dict:
    """The policy's state dict from an SB3 zip, read with ``torch.load(weights_only=True)``.

    Only the ``policy.pth`` entry is read: no pickle runs (the ``data`` entry is not touched).
    A bare ``policy.pth`` file (that entry on its own, as ``agents/pretrained/`` ships it) is
    read the same way.
    """
    import torch

    model_path = Path(model_path)
    if model_path.name == WEIGHTS_FILE:
        raw = model_path.read_bytes()
    else:
        try:
            with zipfile.ZipFile(model_path) as archive:
                if WEIGHTS_FILE not in archive.namelist():
                    raise ValueError(f"{model_path}: not an SB3 model zip (no policy.pth)")
                raw = archive.read(WEIGHTS_FILE)
        except zipfile.BadZipFile as exc:
            raise ValueError(f"{model_path}: not a zip file ({exc})") from None
    try:
        return torch.load(io.BytesIO(raw), map_location="cpu", weights_only=True)
    except Exception as exc:   # torch's UnpicklingError for anything but tensors and primitives
        raise ValueError(f"{model_path}: policy.pth holds more than weights; refused "
                         f"({type(exc).__name__}: {str(exc).splitlines()[0]})") from None


def read_zip_counters(model_path) -> dict:
    """The plain-JSON counters of an SB3 zip's ``data`` entry (``num_timesteps``, ...).

    The entry is parsed as JSON only; its cloudpickled (``:serialized:``) values are skipped.
    """
    with zipfile.ZipFile(model_path) as archive:
        data = json.loads(archive.read("data"))
    return {k: data[k] for k in ("num_timesteps", "_n_updates", "_episode_num")
            if k in data and isinstance(data[k], (int, float))}


def rebuild_policy(config: dict, observation_space, action_space, state_dict=None):
    """The ``ActorCriticPolicy`` of a run from its config (and weights, when given)."""
    from stable_baselines3.common.policies import ActorCriticPolicy

    name = config.get("policy", "MlpPolicy")
    if name != "MlpPolicy":
        raise ValueError(f"policy must be 'MlpPolicy' for weights-only loading, got {name!r}")
    policy = ActorCriticPolicy(observation_space, action_space, lambda _: 0.0,
                               **build_policy_kwargs(config.get("policy_kwargs")))
    if state_dict is not None:
        policy.load_state_dict(state_dict, strict=True)
    policy.set_training_mode(False)
    return policy


def load_policy(path, deterministic: bool = True, device: str = "cpu", *,
                trust: bool = False, algo: str = "ppo", env=None) -> TrainedPolicy:
    """Load a trained policy: a run folder of ``train/ppo.py``, a model zip in it, or (trusted) any SB3 zip.

    - A run folder or a zip with our ``config.json`` beside it (or one folder up, for
      ``checkpoints/`` and ``best/``), or a folder of weights only (``policy.pth``,
      ``config.json``, ``vecnormalize.npz``, as in ``agents/pretrained/``): weights-only. ``policy.pth`` is read with
      ``torch.load(weights_only=True)``, the policy rebuilt from the config's env and
      ``policy_kwargs``, the observation normaliser read from ``vecnormalize.npz``. No pickle.
    - Any other SB3 zip: loading it unpickles code from the file (SB3's ``load``), so this
      raises ``ValueError`` unless ``trust=True``; then ``algo`` (``"ppo"``, ``"a2c"``,
      ``"sac"``, ``"td3"``, ``"dqn"``) names its class, and ``env`` (an env or id) may be given
      for its spaces. Pass ``trust=True`` only for files you made or whose author you trust.

    The run's config, when there is one, is attached as ``.config``.
    """
    path = Path(path)
    model_path = path
    if path.is_dir():
        model_path = path / "model.zip"
        if not model_path.is_file() and (path / WEIGHTS_FILE).is_file():
            model_path = path / WEIGHTS_FILE
    if not model_path.is_file():
        raise ValueError(f"path must name a model zip or a run folder holding model.zip (or "
                         f"{WEIGHTS_FILE} and {CONFIG_FILE}), got {str(path)!r}")
    config_path = _find_config(model_path)
    config = json.loads(config_path.read_text()) if config_path else {}
    if model_path.name == WEIGHTS_FILE and not config.get("env_id"):
        raise ValueError(f"{model_path}: weights without a wormenv run {CONFIG_FILE} (naming "
                         f"env_id) beside them")
    if config.get("env_id"):
        from train.envs import policy_spaces

        obs_space, act_space = policy_spaces(config)
        policy = rebuild_policy(config, obs_space, act_space, read_policy_weights(model_path))
        norm_path = _normalizer_path(model_path, config_path.parent)
        normalizer = ObservationNormalizer(read_normalizer(norm_path)) if norm_path else None
        return TrainedPolicy(policy, config, deterministic, normalizer)
    if not trust:
        raise ValueError(
            f"{model_path} has no wormenv run config ({CONFIG_FILE}) beside it, so it can only be "
            f"loaded through SB3's load, which unpickles (runs) code from the file; pass "
            f"trust=True (--trust) if you trust its author")
    import stable_baselines3 as sb3

    classes = {"ppo": sb3.PPO, "a2c": sb3.A2C, "sac": sb3.SAC, "td3": sb3.TD3, "dqn": sb3.DQN}
    if algo.lower() not in classes:
        raise ValueError(f"algo must be one of {sorted(classes)}, got {algo!r}")
    if isinstance(env, str):
        from train.envs import make_env
        env = make_env(env)
    model = classes[algo.lower()].load(model_path, env=env, device=device)
    return TrainedPolicy(model, config, deterministic)


def pretrained_models() -> list[str]:
    """Names of the models shipped in ``agents/pretrained/`` (each a folder with a README)."""
    if not PRETRAINED_DIR.is_dir():
        return []
    return sorted(p.name for p in PRETRAINED_DIR.iterdir() if (p / WEIGHTS_FILE).is_file())


def load_pretrained(name: str, deterministic: bool = True) -> TrainedPolicy:
    """A model shipped in ``agents/pretrained/<name>`` (weights-only, see its README)."""
    names = pretrained_models()
    if name not in names:
        raise ValueError(f"name must be one of {names} (agents/pretrained/), got {name!r}")
    return load_policy(PRETRAINED_DIR / name, deterministic)
