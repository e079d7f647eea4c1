"""The 3D rod simulator of active worms (supplement sec. 2.2-2.3); see docs/sim_api.md and docs/sim.md.

>>> from wormenv.sim import Simulator
>>> sim = Simulator.from_preset("paper-slow", ic="8_worms", gamma=2.0, seed=0)  # doctest: +SKIP
>>> sim.step(100); sim.positions.shape                                          # doctest: +SKIP
(8, 42, 3)
"""
from wormenv.errors import SimulationUnstable
from wormenv.sim.boundaries import Scene
from wormenv.sim.fidelity import FIDELITY_PRESETS, Fidelity
from wormenv.sim.simulator import Simulator

__all__ = ["Simulator", "Fidelity", "FIDELITY_PRESETS", "Scene", "SimulationUnstable"]

try:   # the initial conditions and trajectories (aux engineer), once they exist
    from wormenv.sim.initial import InitialCondition, named_initial_condition  # noqa: F401
    __all__ += ["InitialCondition", "named_initial_condition"]
except ModuleNotFoundError as _exc:   # pragma: no cover - only while initial.py is missing
    if _exc.name != "wormenv.sim.initial":
        raise
try:
    from wormenv.sim.trajectory import Trajectory  # noqa: F401
    __all__ += ["Trajectory"]
except ModuleNotFoundError as _exc:   # pragma: no cover
    if _exc.name != "wormenv.sim.trajectory":
        raise
