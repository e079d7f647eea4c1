"""Run a sweep: one Ray task per grid point, each result written the moment it arrives.

The sweep folder::

    DIR/sweep.yaml              the spec of the latest run (kind, fixed, grid, ...)
    DIR/results/<key>.json      one per finished point: label, config, measures, attempts, timing
    DIR/artifacts/<key>/...     its files when asked (trajectory.npz; a train run's model.zip, ...)
    DIR/failed/<key>.json       a point that failed 1 + retries times, with every attempt's error
    DIR/running/<key>.json      a point being computed on this machine (its pid and attempt)

Every file is written to a temporary name in its folder and renamed into place (``os.replace``),
so that a crash or a kill never leaves a half-written result; the artifacts are in place before
their result file appears. ``<key>`` is the stable hash of the point's normalised config
(:func:`wormenv.sweep.grid.point_key`): a rerun skips every key with a result and a changed grid
runs only its new points.

Threads: a task that asks Ray for ``c`` CPUs runs numba and torch with ``c`` threads
(:func:`limit_threads`); Ray starts no more tasks than it has CPUs, so the threads of all the
tasks on a node never outnumber its CPUs.
"""
from __future__ import annotations

import json
import os
import socket
import sys
import tempfile
import time
import traceback
from collections import defaultdict
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import yaml

from wormenv._validate import check_int
from wormenv.sweep.grid import Point, SweepSpec, parse_spec

RESULTS, ARTIFACTS, FAILED, RUNNING = "results", "artifacts", "failed", "running"


class RayMissing(RuntimeError):
    """Ray is not installed (it is the optional extra ``cluster``)."""


def _stamp() -> str:
    return datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")


def atomic_write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to a temporary file next to ``path``, flush it to disk, rename it over."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_json(path, obj) -> Path:
    return atomic_write_bytes(path, (json.dumps(obj, indent=1, allow_nan=False) + "\n").encode())


def limit_threads(cpus: int) -> int:
    """The one thread rule: numba (and torch, when loaded) use as many threads as the task's CPUs.

    Returns the numba thread count set (at most numba's NUMBA_NUM_THREADS, its pool size).
    """
    import numba

    os.environ["OMP_NUM_THREADS"] = str(cpus)        # for libraries that start threads later
    threads = max(1, min(int(cpus), numba.config.NUMBA_NUM_THREADS))
    numba.set_num_threads(threads)
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(threads)
    return threads


def code_version() -> dict:
    """wormenv's version and, in a git checkout, its commit (and whether files were modified):
    the config key does not cover the code, so each result says which code computed it."""
    import subprocess

    import wormenv

    out = {"wormenv": wormenv.__version__}
    root = Path(wormenv.__file__).resolve().parent.parent
    try:
        git = ["git", "-C", str(root)]
        out["commit"] = subprocess.run(git + ["rev-parse", "HEAD"], capture_output=True,
                                       text=True, timeout=10, check=True).stdout.strip()
        out["modified"] = bool(subprocess.run(git + ["status", "--porcelain", "--", "wormenv",
                                                     "train", "agents"], capture_output=True,
                                              text=True, timeout=10, check=True).stdout.strip())
    except (OSError, subprocess.SubprocessError):
        pass                                        # not a checkout (an installed wheel)
    return out


def execute_point(kind: str, config: dict, key: str, cpus: int, attempt: int,
                  marker_dir: str | None = None, driver_host: str | None = None) -> dict:
    """Run one point: the function each Ray task runs (and ``--serial`` calls in-process).

    On the driver's machine it first leaves ``running/<key>.json`` (pid, attempt) behind, so that
    one can see, or stop, what runs where.
    """
    from wormenv.sweep.tasks import run_task

    host, pid, started = socket.gethostname(), os.getpid(), _stamp()
    if marker_dir is not None and host == driver_host:
        atomic_write_json(Path(marker_dir) / f"{key}.json",
                          {"key": key, "pid": pid, "host": host, "attempt": attempt,
                           "started": started})
    threads = limit_threads(cpus)
    t0, cpu0 = time.perf_counter(), time.process_time()
    out = run_task(kind, config)
    return {"measures": out.measures, "files": out.files,
            "timing": {**out.timing, "elapsed_s": time.perf_counter() - t0,
                       "cpu_s": time.process_time() - cpu0},   # CPU time: the budget
            "host": host, "pid": pid, "threads": threads, "started": started,
            "finished": _stamp(), "code": code_version()}


class SweepDir:
    """The files of one sweep folder (see the module docstring)."""

    def __init__(self, root):
        self.root = Path(root)

    def path(self, folder: str, key: str) -> Path:
        return self.root / folder / f"{key}.json"

    def _read(self, folder: str) -> list[dict]:
        out = []
        for p in sorted((self.root / folder).glob("[!.]*.json")):
            try:
                out.append(json.loads(p.read_text()))
            except (OSError, json.JSONDecodeError):   # not ours, or being replaced right now
                continue
        return out

    def results(self) -> list[dict]:
        return [r for r in self._read(RESULTS) if r.get("status") == "ok"]

    def failures(self) -> list[dict]:
        return self._read(FAILED)

    def running(self) -> list[dict]:
        return self._read(RUNNING)

    def done_keys(self) -> set:
        return {r["key"] for r in self.results() if "key" in r}

    def clear_marker(self, key: str) -> None:
        self.path(RUNNING, key).unlink(missing_ok=True)

    def write_result(self, point: Point, payload: dict, attempts: int, errors: list) -> Path:
        files = []
        for name, data in sorted(payload["files"].items()):
            atomic_write_bytes(self.root / ARTIFACTS / point.key / name, data)
            files.append(f"{ARTIFACTS}/{point.key}/{name}")
        record = {"key": point.key, "kind": point.kind, "status": "ok", "label": point.label,
                  "config": point.config, "measures": payload["measures"], "files": files,
                  "attempts": attempts, "errors": errors, "timing": payload["timing"],
                  "host": payload["host"], "threads": payload["threads"],
                  "code": payload.get("code"),
                  "started": payload["started"], "finished": payload["finished"]}
        path = atomic_write_json(self.path(RESULTS, point.key), record)
        self.path(FAILED, point.key).unlink(missing_ok=True)
        return path

    def write_failure(self, point: Point, attempts: int, errors: list) -> Path:
        return atomic_write_json(self.path(FAILED, point.key),
                                 {"key": point.key, "kind": point.kind, "status": "failed",
                                  "label": point.label, "config": point.config,
                                  "attempts": attempts, "errors": errors, "finished": _stamp()})

    def spec(self) -> SweepSpec:
        path = self.root / "sweep.yaml"
        if not path.is_file():
            raise ValueError(f"dir {str(self.root)!r} holds no sweep.yaml: not a sweep folder")
        return parse_spec(yaml.safe_load(path.read_text()), default_name=self.root.name)


def _describe(exc: BaseException, attempt: int) -> dict:
    text = str(exc)
    return {"attempt": attempt, "type": type(exc).__name__,
            "message": (text.strip().splitlines() or [""])[-1][:500],
            "traceback": "".join(traceback.format_exception(exc))[-8000:], "at": _stamp()}


class _SerialBackend:
    """Points one after another in this process: the reference the Ray results must equal."""

    def __init__(self):
        self._queue = {}
        self._next = 0

    def submit(self, args: tuple, cpus: int):
        self._next += 1
        self._queue[self._next] = args
        return self._next

    def next(self, handles):
        handle = min(handles)
        try:
            return handle, execute_point(*self._queue.pop(handle))
        except Exception as exc:                    # noqa: BLE001 - every failure is reported
            return handle, exc

    def cancel(self, handles):
        self._queue.clear()


class _RayBackend:
    """Each point a Ray task; retries are counted here (max_retries=0), so every error is kept."""

    def __init__(self):
        import ray

        self.ray = ray
        self.remote = ray.remote(max_retries=0)(execute_point)

    def submit(self, args: tuple, cpus: int):
        return self.remote.options(num_cpus=cpus, name=f"sweep:{args[2]}").remote(*args)

    def next(self, handles):
        ready, _ = self.ray.wait(list(handles), num_returns=1)
        try:
            return ready[0], self.ray.get(ready[0])
        except Exception as exc:                    # noqa: BLE001 - task errors, dead workers
            return ready[0], exc

    def cancel(self, handles):
        # Cancel only what has not finished: cancelling a task whose result is arriving races
        # with Ray's completion callback and can abort the driver (with Ray 2.61 here, about
        # one interrupt in four: "Check failed ... Tried to complete task that was not
        # pending"; the same kind of race as ray-project/ray PR 54798).
        if not handles:
            return
        _, running = self.ray.wait(list(handles), num_returns=len(handles), timeout=0)
        for ref in running:
            self.ray.cancel(ref, force=True)


def local_cpus() -> int:
    """CPUs this process may use (its affinity mask), the default ``num_cpus`` of a local Ray."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:                         # pragma: no cover - not Linux
        return os.cpu_count() or 1


def connect(address: str | None = None, num_cpus: int | None = None,
            runtime_env: dict | None = None, object_store_mb: int | None = None,
            quiet: bool = False) -> bool:
    """Start a local Ray (``num_cpus`` default: this machine's) or join ``address``.

    Returns True when this call started the session (and the sweep should shut it down), False
    when a session was already there (a test's, a notebook's).
    """
    try:
        import ray
    except ImportError:
        raise RayMissing("wormenv sweep needs Ray: pip install 'wormenv[cluster]' "
                         "(or run the points in this process with --serial)") from None
    if ray.is_initialized():
        return False
    kwargs = {"runtime_env": runtime_env or None, "log_to_driver": not quiet}
    if address:
        if num_cpus is not None:
            raise ValueError("num_cpus is for a local Ray; a cluster at --address has its own CPUs")
        ray.init(address=address, **kwargs)
    else:
        num_cpus = local_cpus() if num_cpus is None else check_int("num_cpus", num_cpus, lo=1)
        if object_store_mb is not None:
            kwargs["object_store_memory"] = check_int("object_store_mb", object_store_mb,
                                                      lo=80) * 2**20
        ray.init(num_cpus=num_cpus, include_dashboard=False, **kwargs)
    return True


@dataclass
class SweepSummary:
    """What a run of :func:`run_sweep` did."""

    out: Path
    total: int
    skipped: int = 0
    ran: list = field(default_factory=list)
    failed: list = field(default_factory=list)
    interrupted: bool = False
    wall_s: float = 0.0

    def __str__(self) -> str:
        state = "interrupted" if self.interrupted else "done"
        return (f"sweep {state}: {self.total} points, {self.skipped} already done, "
                f"{len(self.ran)} computed, {len(self.failed)} failed, {self.wall_s:.1f} s "
                f"-> {self.out}")


def _check_out(out: Path, spec: SweepSpec) -> None:
    saved = out / "sweep.yaml"
    if saved.is_file():
        old = yaml.safe_load(saved.read_text()) or {}
        if old.get("kind") != spec.kind:
            raise ValueError(f"out {str(out)!r} holds a {old.get('kind')!r} sweep; this spec "
                             f"is {spec.kind!r}: give another --out")


def run_sweep(spec: SweepSpec, out, *, address: str | None = None, num_cpus: int | None = None,
              retries: int | None = None, cpus_per_task: int | None = None,
              runtime_env: dict | None = None, serial: bool = False, progress: bool = True,
              object_store_mb: int | None = None) -> SweepSummary:
    """Run every point of ``spec`` that ``out`` has no result for; return a summary.

    ``serial`` runs the points in this process, without Ray. A KeyboardInterrupt cancels what is
    still running and returns with ``interrupted`` set; every result already written stays.
    """
    from tqdm import tqdm

    t0 = time.perf_counter()
    retries = spec.retries if retries is None else check_int("retries", retries, 0, 100)
    cpus = spec.cpus_per_task if cpus_per_task is None else check_int("cpus_per_task",
                                                                      cpus_per_task, lo=1)
    points = spec.points()
    out = Path(out)
    _check_out(out, spec)
    sweep = SweepDir(out)
    atomic_write_bytes(out / "sweep.yaml", yaml.safe_dump(spec.source, sort_keys=False).encode())
    for marker in sweep.running():                 # left by a sweep that was killed
        sweep.clear_marker(marker.get("key", ""))
    done = sweep.done_keys()
    todo = [p for p in points if p.key not in done]
    summary = SweepSummary(out, len(points), skipped=len(points) - len(todo))
    if not todo:
        summary.wall_s = time.perf_counter() - t0
        return summary

    started = False
    if serial:
        backend = _SerialBackend()
    else:
        started = connect(address, num_cpus, runtime_env, object_store_mb, quiet=not progress)
        backend = _RayBackend()
        have = backend.ray.cluster_resources().get("CPU", 0)
        if cpus > have:
            if started:
                backend.ray.shutdown()
            raise ValueError(f"cpus_per_task = {cpus} exceeds the {have:g} CPUs of the Ray "
                             f"cluster: no task could ever start")
    marker_dir, host = str(out / RUNNING), socket.gethostname()
    pending, errors = {}, defaultdict(list)

    def submit(point: Point, attempt: int):
        args = (point.kind, point.config, point.key, cpus, attempt, marker_dir, host)
        pending[backend.submit(args, cpus)] = (point, attempt)

    for point in todo:
        submit(point, 1)
    bar = tqdm(total=len(points), initial=summary.skipped, unit="task", desc=f"sweep {spec.name}",
               disable=not progress, dynamic_ncols=True)
    try:
        while pending:
            handle, outcome = backend.next(pending)
            point, attempt = pending.pop(handle)
            sweep.clear_marker(point.key)
            if isinstance(outcome, BaseException):
                errors[point.key].append(_describe(outcome, attempt))
                if attempt <= retries:
                    submit(point, attempt + 1)
                    continue
                sweep.write_failure(point, attempt, errors[point.key])
                summary.failed.append(point.key)
                bar.set_postfix(failed=len(summary.failed))
            else:
                sweep.write_result(point, outcome, attempt, errors[point.key])
                summary.ran.append(point.key)
            bar.update(1)
    except KeyboardInterrupt:
        summary.interrupted = True
        backend.cancel(list(pending))
        for point, _ in pending.values():
            sweep.clear_marker(point.key)
    finally:
        bar.close()
        if started:
            backend.ray.shutdown()
    summary.wall_s = time.perf_counter() - t0
    return summary
