"""The Simulator: one world of the rod model of sec. 2.2-2.3 (docs/sim_api.md).

A `Simulator` is a `wormenv.sim.Batch` of one world with the single-world API: its state is one
`wormenv.sim.state.State` record, and `step` runs the same compiled `wormenv.sim.step.run_world`
that steps K worlds of a batch. The step itself (forces, pair lists, velocity solve, the retry of
a failed step in substeps) is described in `wormenv.sim.step`.

Randomness: one `numpy.random.Generator` per simulator. Each step consumes a fixed number of
normals and uniforms, drawn in blocks; a checkpoint stores the generator's state with the unused
rest of the block, so a restored run continues bit-identically whatever the sizes of the
``step(n)`` calls.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from wormenv._validate import check_int, check_positive
from wormenv.errors import SimulationUnstable
from wormenv.params import Params, preset
from wormenv.sim import state as st
from wormenv.sim.batch import (MAX_STEP_FRACTION, MIN_INITIAL_SEGMENT_GAP,  # noqa: F401
                               MIN_INITIAL_SEPARATION, SKIN_FRACTION, WALL_STIFFNESS_FACTOR,
                               Batch)
from wormenv.sim.drive import head_direction
from wormenv.sim.initial import resolve_initial_condition
from wormenv.sim.state import CHECKPOINT_VERSION, ENERGY_TERMS  # noqa: F401


class Simulator:
    """Active worms as discrete elastic rods (docs/sim_api.md).

    ``ic``: an `InitialCondition`, an (N, n, 3) array in mm, or a callable ``ic(worm_params,
    rng)`` returning one (drawn from the simulator's own Generator). Names and paths are
    resolved by `from_preset` (`wormenv.sim.initial.resolve_initial_condition`).
    """

    def __init__(self, params: Params, ic, scene="dish", fidelity="paper", seed=None):
        self._batch = Batch(params, ic, [seed], scene=scene, fidelity=fidelity, threads=1)

    @classmethod
    def from_preset(cls, preset_name: str = "paper-slow", ic="8_worms", gamma=None, seed=0,
                    fidelity="paper", scene="dish", **param_changes) -> "Simulator":
        """A simulator from a preset name, an initial condition (name, path, array) and options.

        ``gamma`` sets the chirality number; other ``param_changes`` go to `Params.replace`
        (``dt=...``, ``worm__friction=...``, ``drive__alpha=...``).
        """
        if gamma is not None:
            param_changes["drive__gamma"] = gamma
        params = preset(preset_name, **param_changes)
        return cls(params, resolve_initial_condition(ic, params.worm), scene=scene,
                   fidelity=fidelity, seed=seed)

    # ------------------------------------------------------------------ the batch of one
    @property
    def batch(self) -> Batch:
        """The one-world `Batch` behind this simulator (its state record is ``batch.state``)."""
        return self._batch

    @property
    def state(self) -> st.State:
        return self._batch.state

    @property
    def consts(self) -> st.Consts:
        return self._batch.consts

    params = property(lambda self: self._batch.params)
    fidelity = property(lambda self: self._batch.fidelity)
    scene = property(lambda self: self._batch.scene)
    n_worms = property(lambda self: self._batch.n_worms)
    n_vertices = property(lambda self: self._batch.n_vertices)
    dt = property(lambda self: self._batch.dt)
    dt_bound = property(lambda self: self._batch.dt_bound)
    pieces = property(lambda self: self._batch.pieces)
    rng = property(lambda self: self._batch.rngs[0])
    seed = property(lambda self: self._batch.seeds[0])
    ic_name = property(lambda self: self._batch.ic_names[0])
    active_terms = property(lambda self: self._batch.active_terms)

    @property
    def rest_length(self) -> float:
        return self.consts.rest_length

    @property
    def mass(self) -> np.ndarray:
        """(n,) vertex masses, g."""
        return self.consts.mass.copy()

    @property
    def substepped(self) -> int:
        """How many steps were taken in more than one piece: retried in `Fidelity.substeps`
        substeps (a vertex moving more than 0.3 h, a contact stiff enough for omega dt >
        `adaptive.OMEGA_DT_LIMIT`, a non-finite velocity), or every step when dt is above the
        stability bound (`pieces`; `wormenv.sim.adaptive`)."""
        return int(self.state.substepped[0])

    @property
    def last_iterations(self) -> int:
        """CG iterations of the last step's velocity solve (0: direct solve, -1: not converged)."""
        return int(self.state.iterations[0])

    # ------------------------------------------------------------------ stepping
    def step(self, n: int = 1) -> None:
        """Advance ``n`` steps; raises SimulationUnstable (state at the last good step)."""
        n = check_int("n", n, lo=0)
        self._batch.clear_unstable(0)
        self._batch.step(n)
        self._batch.raise_if_unstable(0)

    def run(self, t: float, record_every: float | None = None, progress: bool = False,
            every_steps: int | None = None):
        """Run for ``t`` seconds and return the `Trajectory` of the frames recorded.

        Frames are taken every ``record_every`` seconds (rounded to whole steps) or every
        ``every_steps`` steps; with neither, about 200 frames evenly over the run. The first
        frame is the state before the run, the last one the state at its end.
        """
        from wormenv.sim.trajectory import Trajectory
        t = check_positive("t", t)
        n_steps = max(1, int(round(t / self.dt)))
        if every_steps is not None:
            every = check_int("every_steps", every_steps, lo=1)
        elif record_every is not None:
            every = max(1, int(round(check_positive("record_every", record_every) / self.dt)))
        else:
            every = max(1, n_steps // 200)
        marks = list(range(0, n_steps, every)) + [n_steps]
        n_frames = len(marks)
        pos = np.empty((n_frames, self.n_worms, self.n_vertices, 3))
        times = np.empty(n_frames)
        heads = {k: np.empty((n_frames, self.n_worms)) for k in ("theta", "sign", "force")}
        heads["controlled"] = np.empty((n_frames, self.n_worms), dtype=bool)
        bar = None
        if progress:
            from tqdm import tqdm
            bar = tqdm(total=n_steps, unit="step", desc="simulate")

        def record(i):
            pos[i] = self.positions
            times[i] = self.time
            for k, v in self.head_state.items():
                heads[k][i] = v

        record(0)
        done = 0
        try:
            for i, mark in enumerate(marks[1:], start=1):
                self.step(mark - done)
                if bar is not None:
                    bar.update(mark - done)
                done = mark
                record(i)
        finally:
            if bar is not None:
                bar.close()
        return Trajectory(times, pos, heads, self._meta())

    def _meta(self) -> dict:
        return {"dish_radius": self.scene.dish_radius, "dt": self.dt, "seed": self.seed,
                "params": self.params.to_dict(), "fidelity": self.fidelity.to_dict(),
                "scene": self.scene.to_dict(), "ic": self.ic_name,
                "active_terms": list(self.active_terms)}

    # ------------------------------------------------------------------ state access
    @property
    def positions(self) -> np.ndarray:
        """(N, n, 3) float64, mm: a fresh copy."""
        return self._batch.world_positions(0)

    @property
    def velocities(self) -> np.ndarray:
        return self.state.v[0, self.state.parity[0]].copy()

    @property
    def time(self) -> float:
        return float(self._batch.times[0])

    @property
    def steps(self) -> int:
        return int(self.state.steps[0])

    @property
    def head_direction(self) -> np.ndarray:
        return head_direction(self.state.head_theta[0])

    @property
    def head_state(self) -> dict:
        return self._batch.head_state(0)

    def set_head_command(self, worm: int, turn_rate: float, force: float,
                         vertical: float = 0.0) -> None:
        """Replace the scripted +-alpha and q of ``worm`` by a turning rate (rad/s) and force (uN).

        ``force`` acts along the horizontal heading n_theta as q does; ``vertical`` (uN, + up)
        adds a force along z on the head vertex (not in eq. 11: a control input).
        """
        self._batch.set_head_command(0, worm, turn_rate, force, vertical)

    def set_params(self, params: Params | None = None, **changes) -> None:
        """Go on under other parameters from the next step: ``params``, or the current ones
        with ``changes`` (`Params.replace` keys: ``drive__gamma=0.2``, ``dt=...``).

        A gait switch in mid-run, as the slow-then-fast runs of Fig. 4E: positions,
        velocities, headings and random streams carry over, `time` stays continuous when dt
        changes (`Batch.set_params` says what is recomputed).

        >>> sim = Simulator.from_preset("paper-s10", ic="8_worms", gamma=1.0)  # doctest: +SKIP
        >>> sim.step(100)                                                        # doctest: +SKIP
        >>> sim.set_params(preset("paper-fast", drive__gamma=0.2))              # doctest: +SKIP
        """
        if params is None:
            params = self.params
        elif not isinstance(params, Params):
            raise ValueError(f"params must be a wormenv.params.Params or None, got "
                             f"{type(params).__name__}")
        self._batch.set_params(params.replace(**changes) if changes else params)

    def release_head_command(self, worm: int) -> None:
        self._batch.release_head_command(0, worm)

    def current(self, field: str) -> np.ndarray:
        """A writable view of the current slot of a field of the state record (``x``, ``v``,
        ``twist_angle``, ...); call `restart` after editing positions or twist by hand."""
        return self._batch.current(0, field)

    def restart(self) -> None:
        """Pair lists and accelerations recomputed from the current positions and twist."""
        self._batch.restart(0)

    def forces(self) -> np.ndarray:
        """(N, n, 3) conservative forces (uN) at the current state (no noise, no drive)."""
        return self._batch.forces(0)

    def energy(self) -> dict:
        """Energies (nJ) of the current state by term, with ``kinetic`` and ``total``.

        ``total`` = elastic + contact + walls + kinetic: with noise and drive off it never rises.
        """
        return self._batch.energy(0)

    # ------------------------------------------------------------------ checkpoints
    def save(self, path) -> Path:
        """Write the whole state record (RNG and pre-drawn noise included) to an ``.npz``
        (``.npz`` is appended as numpy does); returns the path of the file written."""
        header = dict(self._batch._header(), kind="simulator")
        return st.save_record(path, header, self.state)

    @classmethod
    def load(cls, path) -> "Simulator":
        """A simulator restored from `save`; it continues bit-identically.

        The file is checked as strictly as a fresh start (dtype, shape and finiteness of every
        field, the version, an allowed bit generator): a ValueError names the file and field.
        """
        header, state = st.load_record(path)
        if state.x.shape[0] != 1:
            raise ValueError(f"checkpoint {path}: x: holds {state.x.shape[0]} worlds; load it "
                             f"with wormenv.sim.Batch.load")
        sim = cls.__new__(cls)
        sim._batch = Batch._restore(path, header, state)
        sim._batch.threads = 1
        return sim

    def __repr__(self) -> str:
        if not hasattr(self, "_batch"):          # failed in construction
            return "Simulator(<not constructed>)"
        return (f"Simulator(n_worms={self.n_worms}, n_vertices={self.n_vertices}, "
                f"t={self.time:.4g} s, dt={self.dt:.4g} s, scene={self.scene.kind!r}, "
                f"fidelity={self.fidelity.name!r}, terms={self.active_terms})")


__all__ = ["Simulator", "SimulationUnstable"]
