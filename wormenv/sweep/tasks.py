"""The task kinds of a sweep: ``simulate``, ``train`` and ``evaluate``.

Each kind has ``normalize(config) -> config`` (fill defaults, check every value, raise ValueError
naming the setting; runs on the driver before anything is submitted) and
``run(config, workdir) -> TaskOutput`` (runs on a Ray worker, or in-process with ``--serial``).
Measures are plain JSON (no NaN: a measure that cannot be computed is ``None``); files (a
trajectory, a model) come back as bytes so that the driver can write them wherever the sweep
folder is, also when the worker runs on another machine.
"""
from __future__ import annotations

import hashlib
import inspect
import json
import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from wormenv._validate import check_int, check_positive
from wormenv.io import jsonable
# alpha t after which T_c is averaged into T_c^e (eq. 18; T_f is read there, eq. 20), and the
# length of that window the topology module asks for
from wormenv.topology.stats import EQUILIBRIUM_MIN_WINDOW, EQUILIBRIUM_START

KINDS = ("simulate", "train", "evaluate")

#: Measures the simulate kind can record (``measures:`` in the sweep file).
SIMULATE_MEASURES = ("tc_t", "tc_e", "tf", "head_speed")
# alpha t over which a run's tangle spacing l = <l_0> is averaged (eq. 17, as Fig. S10 places runs)
SPACING_WINDOW = (50.0, 100.0)
#: Frames per chunk of a simulate run: a blow-up loses at most one chunk of recorded frames.
CHUNK_FRAMES = 20


@dataclass
class TaskOutput:
    """What a task hands back: measures (JSON), files {relative name: bytes}, timings (JSON)."""

    measures: dict
    files: dict = field(default_factory=dict)
    timing: dict = field(default_factory=dict)


def _finite_or_none(value):
    value = float(value)
    return value if math.isfinite(value) else None


def _check_keys(kind: str, config: dict, allowed) -> None:
    unknown = sorted(set(config) - set(allowed))
    if unknown:
        raise ValueError(f"{kind}: unknown settings {unknown}; allowed {sorted(allowed)}")


def _check_json(kind: str, config: dict) -> None:
    try:
        json.dumps(config, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{kind}: settings must be plain numbers, strings, lists and "
                         f"mappings (no NaN): {exc}") from None


def _files_under(folder: Path) -> dict:
    return {str(p.relative_to(folder)): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


# --- simulate ---------------------------------------------------------------------------------
class SimulateTask:
    """One run of the rod simulator through its public API, measured with ``tangle_stats``.

    Settings: ``preset``, ``ic`` (a named initial condition, a .mat/.npz path, or
    ``random:N[:R]``), ``fidelity``, ``scene``, ``gamma`` (None: the preset's), ``seed``,
    ``t_alpha`` (duration alpha t), ``sample_alpha_t`` (alpha t between recorded frames),
    ``measures`` (subset of SIMULATE_MEASURES), ``equilibrium_alpha_t`` (eq. 18's 200) and
    ``equilibrium_min_window`` (alpha t of that window a run must cover, 100), ``tc_radius``
    (mm; None: h_eff = 1.25 h), ``tc_distance`` (the contact test of tangle_stats), ``set``
    (Params.replace changes) and ``save_npz``.
    """

    name = "simulate"
    defaults = {"preset": "paper-slow", "ic": "8_worms", "fidelity": "paper", "scene": "dish",
                "gamma": None, "seed": 0, "t_alpha": 300.0, "sample_alpha_t": 0.5,
                "measures": list(SIMULATE_MEASURES), "equilibrium_alpha_t": EQUILIBRIUM_START,
                "equilibrium_min_window": EQUILIBRIUM_MIN_WINDOW, "tc_radius": None,
                "tc_distance": "segment", "set": {}, "save_npz": False}

    def normalize(self, config: dict) -> dict:
        from wormenv.params import preset
        from wormenv.sim import FIDELITY_PRESETS
        from wormenv.sim.initial import NAMED

        _check_keys(self.name, config, self.defaults)
        c = {**self.defaults, **config}
        for key in ("preset", "ic", "fidelity", "scene"):
            if not isinstance(c[key], str):
                raise ValueError(f"simulate: {key} must be a string, got {c[key]!r}")
        if c["fidelity"] not in FIDELITY_PRESETS:
            raise ValueError(f"simulate: fidelity must be one of {sorted(FIDELITY_PRESETS)}, "
                             f"got {c['fidelity']!r}")
        if c["scene"] not in ("dish", "free", "periodic"):
            raise ValueError(f"simulate: scene must be dish, free or periodic, got {c['scene']!r}")
        ic = c["ic"]
        if ic.startswith("random:"):
            _random_ic(ic)                       # raises on a bad spec
        elif ic not in NAMED and not (Path(ic).suffix.lower() in (".mat", ".npz")
                                      and Path(ic).is_file()):
            raise ValueError(f"simulate: ic must be one of {list(NAMED)}, random:N[:R] or an "
                             f"existing .mat/.npz file, got {ic!r}")
        if c["gamma"] is not None:
            c["gamma"] = check_positive("simulate: gamma", c["gamma"])
        c["seed"] = check_int("simulate: seed", c["seed"], lo=0)
        c["t_alpha"] = check_positive("simulate: t_alpha", c["t_alpha"])
        c["sample_alpha_t"] = check_positive("simulate: sample_alpha_t", c["sample_alpha_t"])
        c["equilibrium_alpha_t"] = check_positive("simulate: equilibrium_alpha_t",
                                                  c["equilibrium_alpha_t"])
        c["equilibrium_min_window"] = check_positive("simulate: equilibrium_min_window",
                                                     c["equilibrium_min_window"], allow_zero=True)
        if c["tc_distance"] not in ("segment", "vertex", "midpoint"):
            raise ValueError(f"simulate: tc_distance must be segment, vertex or midpoint, got "
                             f"{c['tc_distance']!r}")
        if c["tc_radius"] is not None:
            c["tc_radius"] = check_positive("simulate: tc_radius", c["tc_radius"])
        measures = c["measures"] if isinstance(c["measures"], list) else [c["measures"]]
        bad = sorted(set(measures) - set(SIMULATE_MEASURES))
        if bad or not measures:
            raise ValueError(f"simulate: measures must be a non-empty subset of "
                             f"{list(SIMULATE_MEASURES)}, got {measures!r}")
        c["measures"] = [m for m in SIMULATE_MEASURES if m in measures]   # one order, one key
        need = c["equilibrium_alpha_t"] + c["equilibrium_min_window"]
        if "tc_e" in measures and c["t_alpha"] < need:
            raise ValueError(f"simulate: tc_e averages T_c over alpha t > "
                             f"{c['equilibrium_alpha_t']:g} (eq. 18) for at least "
                             f"{c['equilibrium_min_window']:g}: t_alpha must be >= {need:g}, "
                             f"got {c['t_alpha']:g}")
        if "tf" in measures and c["t_alpha"] < c["equilibrium_alpha_t"]:
            raise ValueError(f"simulate: tf is read at alpha t = {c['equilibrium_alpha_t']:g} "
                             f"(eq. 20): t_alpha must reach it, got {c['t_alpha']:g}")
        if not isinstance(c["set"], dict):
            raise ValueError(f"simulate: set must map parameter names to values, got {c['set']!r}")
        if not isinstance(c["save_npz"], bool):
            raise ValueError(f"simulate: save_npz must be true or false, got {c['save_npz']!r}")
        changes = dict(c["set"])
        if c["gamma"] is not None:
            changes["drive__gamma"] = c["gamma"]
        try:                                    # unknown preset or parameter: fail now
            preset(c["preset"], **changes)
        except TypeError as exc:                # Params.replace of an unknown nested field
            raise ValueError(f"simulate: set: {exc}") from None
        _check_json(self.name, c)
        return c

    def run(self, c: dict, workdir: Path) -> TaskOutput:
        import time

        from wormenv.errors import SimulationUnstable
        from wormenv.sim import Simulator
        from wormenv.sim.trajectory import Trajectory
        from wormenv.params import loop_number
        from wormenv.topology import equilibrium_contact_link, tangle_spacing, tangle_stats

        t0 = time.perf_counter()
        ic = _random_ic(c["ic"]) if c["ic"].startswith("random:") else c["ic"]
        sim = Simulator.from_preset(c["preset"], ic=ic, gamma=c["gamma"], seed=c["seed"],
                                    fidelity=c["fidelity"], scene=c["scene"], **c["set"])
        alpha = sim.params.drive.alpha
        every = max(1, int(round(c["sample_alpha_t"] / alpha / sim.dt)))
        total = max(1, math.ceil(c["t_alpha"] / alpha / sim.dt - 1e-9))   # reach t_alpha
        parts, done, unstable = [], 0, None
        while done < total:
            n = min(CHUNK_FRAMES * every, total - done)
            try:
                parts.append(sim.run(n * sim.dt, every_steps=every))
            except SimulationUnstable as exc:   # deterministic for a seed: a result, not a retry
                unstable = str(exc)
                break
            done += n
        t_sim = time.perf_counter() - t0
        traj = Trajectory.concatenate(parts) if parts else None
        frames = traj.positions if traj is not None else sim.positions[None]
        times = traj.times if traj is not None else np.array([sim.time])
        alpha_t = times * alpha
        stats = [tangle_stats(f, c["tc_radius"], distance=c["tc_distance"]) for f in frames]
        tc = np.array([s.total_contact_link for s in stats])
        tf = np.array([s.tangled_fraction for s in stats])
        spacing = np.array([tangle_spacing(f) for f in frames])          # l_0(t), eq. 17
        m = {"n_worms": int(sim.n_worms), "gamma": float(sim.params.drive.gamma),
             "alpha": float(alpha), "dt": float(sim.dt), "steps": int(sim.steps),
             "alpha_t_end": float(alpha_t[-1]), "unstable": unstable,
             "final_total_contact_link": float(tc[-1]), "final_tangled_fraction": float(tf[-1])}
        if "tc_t" in c["measures"]:
            m["series"] = {"alpha_t": alpha_t.tolist(), "total_contact_link": tc.tolist(),
                           "tangled_fraction": tf.tolist(), "spacing": spacing.tolist()}
        # l = <l_0> over alpha t in [50, 100] (eq. 17; sec. 3's placing of runs on the
        # (gamma, R) diagram); None for a run that ends before the window.
        lo, hi = SPACING_WINDOW
        window = (alpha_t >= lo) & (alpha_t <= hi)
        m["spacing"] = float(spacing[window].mean()) if window.any() else None
        t_eq = c["equilibrium_alpha_t"]
        if "tc_e" in c["measures"]:
            try:                                                         # eq. 18
                m["tc_e"] = equilibrium_contact_link(times, tc, alpha, t_eq,
                                                     min_window=c["equilibrium_min_window"])
            except ValueError:                   # a blow-up cut the run short of the window
                m["tc_e"] = None
            m["tc_e_frames"] = int((alpha_t > t_eq).sum())
        if "tf" in c["measures"]:
            i = int(np.argmin(np.abs(alpha_t - t_eq)))
            near = abs(alpha_t[i] - t_eq) <= c["sample_alpha_t"]
            m["tf"] = float(tf[i]) if near else None                     # eq. 20's snapshot
            m["tf_alpha_t"] = float(alpha_t[i]) if near else None
        if "head_speed" in c["measures"]:
            m["head_speed"] = (_finite_or_none(traj.mean_head_speed())
                               if traj is not None and len(traj) > 1 else None)
            m["loop_number"] = (_finite_or_none(loop_number(m["head_speed"], alpha, m["spacing"]))
                                if m["head_speed"] and m["spacing"] else None)   # R, eq. 15
        files = {}
        if c["save_npz"] and traj is not None:
            path = traj.save(Path(workdir) / "trajectory.npz")
            files["trajectory.npz"] = path.read_bytes()
        return TaskOutput(m, files, {"simulate_s": t_sim,
                                     "measure_s": time.perf_counter() - t0 - t_sim})


def _random_ic(spec: str):
    """``random:N[:R]``: N random worms (initial.random_worms) in a dish of R mm (default 35),
    drawn from the simulator's own seeded Generator."""
    parts = spec.split(":")[1:]
    try:
        if not 1 <= len(parts) <= 2:
            raise ValueError
        n_worms = int(parts[0])
        radius = float(parts[1]) if len(parts) == 2 else 35.0
    except ValueError:
        raise ValueError(f"simulate: ic must look like random:N or random:N:R, got {spec!r}") from None
    check_int("simulate: ic random:N", n_worms, lo=1)
    check_positive("simulate: ic random:N:R", radius)

    def make(worm_params, rng):
        from wormenv.sim.initial import random_worms
        return random_worms(n_worms, radius, worm_params, rng, name=spec)
    return make


# --- train and evaluate -----------------------------------------------------------------------
def evaluation_measures(evaluation: dict, main: str) -> dict:
    """Flatten train.evaluate.compare's table: return_<policy>, sem_return_<policy>,
    <score>_<policy>, and the paired advantage of ``main`` over every other policy."""
    out = {}
    for name, r in evaluation.items():
        out[f"return_{name}"] = _finite_or_none(r["mean_return"])
        out[f"sem_return_{name}"] = _finite_or_none(r["sem_return"])
        for key, value in r.items():
            if key.startswith("mean_final_"):
                out[f"{key[len('mean_final_'):]}_{name}"] = _finite_or_none(value)
    if main in evaluation:
        mine = np.asarray(evaluation[main]["returns"], dtype=float)
        for name, r in evaluation.items():
            other = np.asarray(r["returns"], dtype=float)
            if name == main or other.shape != mine.shape or not len(mine):
                continue
            diff = mine - other                  # same seeds: a paired difference
            out[f"advantage_vs_{name}"] = _finite_or_none(diff.mean())
            out[f"sem_advantage_vs_{name}"] = (_finite_or_none(diff.std(ddof=1) / math.sqrt(len(diff)))
                                              if len(diff) > 1 else 0.0)
    return out


def _gammas(kind: str, value) -> list:
    values = value if isinstance(value, list) else [value]
    return [check_positive(f"{kind}: gammas", g) for g in values]


class TrainTask:
    """PPO on an env through ``train.ppo.train(config, run_dir)``: ``env``, ``seed``,
    ``timesteps`` (None: the YAML's n_timesteps), ``eval_episodes`` (episodes of the final
    paired comparison with the gaits; None: the YAML's), ``gammas`` (scripted gaits compared
    with), ``hyperparams`` (YAML path; None: train/hyperparams/ppo.yml), and any other key a
    hyperparameter override as ``train.ppo --set`` takes it (``learning_rate``, ``n_envs``,
    ``policy_kwargs.net_arch``; the older ``ppo.learning_rate`` too)."""

    name = "train"
    defaults = {"env": "MeanFieldTangle-v0", "seed": 0, "timesteps": None, "eval_episodes": None,
                "gammas": [0.1, 2.0], "hyperparams": None}

    def normalize(self, config: dict) -> dict:
        from train import ppo

        own = {k: v for k, v in config.items() if k in self.defaults}
        overrides = {k: v for k, v in config.items() if k not in self.defaults}
        c = {**self.defaults, **own}
        c["seed"] = check_int("train: seed", c["seed"], lo=0)
        for key in ("timesteps", "eval_episodes"):
            if c[key] is not None:
                c[key] = check_int(f"train: {key}", c[key], lo=1)
        c["gammas"] = _gammas("train", c["gammas"])
        path = ppo.HYPERPARAMS if c["hyperparams"] is None else Path(c["hyperparams"]).resolve()
        if c["hyperparams"] is not None:
            if not path.is_file():
                raise ValueError(f"train: hyperparams {str(path)!r} is not a file")
            c["hyperparams"] = str(path)
        base = ppo.make_config(c["env"], c["seed"], (), path)        # unknown env: ValueError
        ppo_args = _ppo_arguments()
        for key in overrides:
            top, _, rest = key.partition(".")
            known = (top in base or top in ppo_args
                     or (top == "ppo" and rest.split(".")[0] in ppo_args))
            if not known:
                raise ValueError(f"train: {key!r} is neither a setting {sorted(self.defaults)}, "
                                 f"a key of {c['env']}'s config ({sorted(base)}) nor an "
                                 f"argument of stable_baselines3.PPO")
        c["overrides"] = dict(sorted(overrides.items()))
        resolved = ppo.make_config(c["env"], c["seed"], _assignments(c["overrides"]), path)
        if c["timesteps"] is not None:
            resolved["n_timesteps"] = c["timesteps"]
        if c["eval_episodes"] is not None:
            resolved["final_eval_episodes"] = c["eval_episodes"]
        resolved["gammas"] = c["gammas"]
        c["resolved"] = resolved               # a change of ppo.yml is a new point, too
        _check_json(self.name, c)
        return c

    def run(self, c: dict, workdir: Path) -> TaskOutput:
        from train import ppo

        run_dir = Path(workdir) / "run"
        results = ppo.train(dict(c["resolved"]), run_dir)
        m = {"timesteps": int(results.get("timesteps", c["resolved"]["n_timesteps"])),
             **evaluation_measures(results.get("evaluation", {}), "ppo")}
        timing = {k: results[k] for k in ("train_time_s", "steps_per_s") if k in results}
        return TaskOutput(m, _files_under(run_dir), timing)


def _ppo_arguments() -> set:
    from stable_baselines3 import PPO

    return set(inspect.signature(PPO.__init__).parameters) - {"self", "policy", "env"}


def _assignments(overrides: dict) -> list:
    """{key: value} as train.ppo's ``key=value`` strings (JSON is YAML)."""
    return [f"{k}={json.dumps(v)}" for k, v in overrides.items()]


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


class EvaluateTask:
    """A policy against the scripted gaits on the same seeds (train/evaluate.py's ``compare``).

    ``policy``: a run folder or model.zip written by train/ppo.py (or by a train sweep: its
    ``artifacts/<key>/``), or ``gait:G`` for a scripted gait; ``env`` (default: the run's
    env_id), ``env_kwargs``, ``episodes``, ``first_seed``, ``gammas``. The model's sha256 is
    part of the point, so a retrained model at the same path is a new point. Loading a model
    unpickles parts of SB3's zip: evaluate only models you made or trust.
    """

    name = "evaluate"
    defaults = {"policy": None, "env": None, "env_kwargs": None, "episodes": 100,
                "first_seed": 10_000, "gammas": [0.1, 2.0]}

    def normalize(self, config: dict) -> dict:
        _check_keys(self.name, config, self.defaults)
        c = {**self.defaults, **config}
        policy = c["policy"]
        if not isinstance(policy, str):
            raise ValueError(f"evaluate: policy must be a run folder, a model.zip or gait:G, "
                             f"got {policy!r}")
        if policy.startswith("gait:"):
            try:
                gamma = float(policy[5:])
            except ValueError:
                raise ValueError(f"evaluate: policy gait:G needs a number G, got {policy!r}") from None
            c["policy"] = f"gait:{check_positive('evaluate: policy gait:G', gamma)!r}"
            if c["env"] is None:
                raise ValueError("evaluate: a gait policy needs env (e.g. MeanFieldTangle-v0)")
        else:
            path = Path(policy).resolve()
            model = path / "model.zip" if path.is_dir() else path
            if not model.is_file():
                raise ValueError(f"evaluate: policy {policy!r} is neither a model.zip nor a "
                                 f"folder holding one")
            c["policy"] = str(path)
            c["policy_sha256"] = _sha256(model)
            if c["env"] is None:
                cfg = model.parent / "config.json"
                c["env"] = json.loads(cfg.read_text()).get("env_id") if cfg.is_file() else None
                if c["env"] is None:
                    raise ValueError(f"evaluate: policy {policy!r} has no config.json naming "
                                     f"env_id: give env")
                c["env_kwargs"] = c["env_kwargs"] or json.loads(cfg.read_text()).get("env_kwargs")
        if not isinstance(c["env"], str):
            raise ValueError(f"evaluate: env must be an env id, got {c['env']!r}")
        if c["env_kwargs"] is not None and not isinstance(c["env_kwargs"], dict):
            raise ValueError(f"evaluate: env_kwargs must be a mapping, got {c['env_kwargs']!r}")
        c["episodes"] = check_int("evaluate: episodes", c["episodes"], lo=1)
        c["first_seed"] = check_int("evaluate: first_seed", c["first_seed"], lo=0)
        c["gammas"] = _gammas("evaluate", c["gammas"])
        _check_json(self.name, c)
        return c

    def run(self, c: dict, workdir: Path) -> TaskOutput:
        from train.evaluate import compare

        if c["policy"].startswith("gait:"):
            policy = float(c["policy"][5:])
        else:
            from agents import load_policy
            policy = load_policy(c["policy"])
        policies = {"policy": policy, **{f"gait_gamma_{g:g}": g for g in c["gammas"]}}
        evaluation = compare(policies, c["env"], c["env_kwargs"], c["episodes"], c["first_seed"])
        return TaskOutput(evaluation_measures(evaluation, "policy"),
                          # standard JSON: a time never reached (NaN in memory) as null
                          {"evaluation.json": json.dumps(jsonable(evaluation, strict=True),
                                                         indent=2, allow_nan=False).encode()})


TASKS = {"simulate": SimulateTask(), "train": TrainTask(), "evaluate": EvaluateTask()}


def task_kind(kind: str):
    """The task object of a kind name."""
    if kind not in TASKS:
        raise ValueError(f"kind must be one of {list(KINDS)}, got {kind!r}")
    return TASKS[kind]


def run_task(kind: str, config: dict) -> TaskOutput:
    """Run one normalised point in a scratch folder (removed afterwards)."""
    with tempfile.TemporaryDirectory(prefix=f"wormenv-sweep-{kind}-") as workdir:
        return task_kind(kind).run(config, Path(workdir))
