"""Policies for the wormenv environments: scripted chirality-number gaits and trained models."""
from agents.scripted import ChiralityGait, RandomPolicy, StraightPolicy
from agents.trained import TrainedPolicy, load_policy, load_pretrained, pretrained_models

__all__ = ["ChiralityGait", "RandomPolicy", "StraightPolicy", "TrainedPolicy", "load_policy",
           "load_pretrained", "pretrained_models"]
