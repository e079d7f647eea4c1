"""Loaders for trained policies: a model saved by ``train/ppo.py`` acts like a scripted gait."""
from __future__ import annotations

import json
from pathlib import Path


class TrainedPolicy:
    """A stable-baselines3 model with ``act(obs)`` / ``predict(...)``, plus the run's config."""

    def __init__(self, model, config: dict | None = None, deterministic: bool = True):
        self.model = model
        self.config = config or {}
        self.deterministic = deterministic

    def reset(self, seed=None) -> None:
        """Trained policies here are feed-forward: nothing to reset (kept for the gait API)."""

    def act(self, observation):
        action, _ = self.model.predict(observation, deterministic=self.deterministic)
        return action

    def predict(self, observation, state=None, episode_start=None, deterministic=None):
        det = self.deterministic if deterministic is None else deterministic
        return self.model.predict(observation, state=state, episode_start=episode_start,
                                  deterministic=det)


def load_policy(path, deterministic: bool = True, device: str = "cpu") -> TrainedPolicy:
    """Load ``model.zip`` (or a run folder holding one) written by ``train/ppo.py``.

    The run's ``config.json`` next to the model, when present, is attached as ``.config``.
    """
    from stable_baselines3 import PPO

    path = Path(path)
    model_path = path / "model.zip" if path.is_dir() else path
    if not model_path.exists():
        raise ValueError(f"path must name a model.zip or a run folder holding one, got {str(path)!r}")
    config_path = model_path.parent / "config.json"
    config = json.loads(config_path.read_text()) if config_path.exists() else {}
    return TrainedPolicy(PPO.load(model_path, device=device), config, deterministic)
