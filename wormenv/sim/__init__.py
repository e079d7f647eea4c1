"""The 3D rod simulator of active worms (supplement sec. 2.2-2.3); see docs/sim_api.md and docs/sim.md.

Layout (a newcomer's map; each module imports only from the rows above it):

| module | holds |
|---|---|
| `state` | the `State` record of K worlds, its `Consts`, checkpoints of exactly that record |
| `elastic`, `twist`, `contact`, `friction`, `boundaries`, `drive` | one law each (kernels) |
| `neighbours` | Verlet lists, over `wormenv.broadphase` (the one cell list, shared with the topology) |
| `forces` | all forces of one world composed from the laws |
| `integrator` | the scheme's pieces and the one velocity solve |
| `step` | the one compiled step, and its loops over worlds (serial and threaded) |
| `batch` | `Batch`: K worlds stepped together |
| `simulator` | `Simulator`: one world with the single-world API |
| `scenes` | starts made by simulating or relaxing; resolving names and paths |

Below the simulator, shared with `wormenv.topology`: `wormenv.geometry` (closest points of two
segments), `wormenv.broadphase` (the cell list of pair search) and `wormenv.periodic` (the
minimum image of a periodic box).

>>> from wormenv.sim import Simulator
>>> sim = Simulator.from_preset("paper-slow", ic="8_worms", gamma=2.0, seed=0)  # doctest: +SKIP
>>> sim.step(100); sim.positions.shape                                          # doctest: +SKIP
(8, 42, 3)
"""
from wormenv.errors import SimulationUnstable
from wormenv.sim.batch import Batch
from wormenv.sim.boundaries import Scene
from wormenv.sim.fidelity import FIDELITY_PRESETS, Fidelity
from wormenv.sim.initial import InitialCondition
from wormenv.sim.scenes import named_initial_condition, relax_overlaps, tangled_blob
from wormenv.sim.simulator import Simulator
from wormenv.sim.trajectory import Trajectory

__all__ = ["Simulator", "Batch", "Fidelity", "FIDELITY_PRESETS", "Scene", "SimulationUnstable",
           "InitialCondition", "named_initial_condition", "relax_overlaps", "tangled_blob",
           "Trajectory"]
