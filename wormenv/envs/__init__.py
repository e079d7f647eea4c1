"""Gymnasium and PettingZoo environments (registered on ``import wormenv``).

- ``MeanFieldTangle-v0``  :class:`wormenv.envs.meanfield_tangle.MeanFieldTangleEnv`
- ``WormTangle-v0``       :class:`wormenv.envs.worm_tangle.WormTangleEnv`
- ``WormUntangle-v0``     :class:`wormenv.envs.worm_tangle.WormUntangleEnv`
- PettingZoo              :mod:`wormenv.envs.worm_tangle_v0` (``env``, ``raw_env``, ``parallel_env``)

Modules are imported lazily so that the mean-field env never loads the simulator.
"""
