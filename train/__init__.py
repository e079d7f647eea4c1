"""Training and evaluation scripts: ``python -m train.ppo`` and ``python -m train.evaluate``."""
