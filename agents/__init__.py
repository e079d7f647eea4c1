"""Policies for the wormenv environments: scripted chirality-number gaits and trained models."""
from agents.scripted import ChiralityGait
from agents.trained import TrainedPolicy, load_policy

__all__ = ["ChiralityGait", "TrainedPolicy", "load_policy"]
