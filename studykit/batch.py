"""Batch runs: many plans (or renders, or any pure job) through one ``concurrent.futures.Executor``,
with results cached on disk by a hash of their inputs.

A study plans every participant's shot with every method and renders the chosen clips; that
is hundreds of independent solves. This module runs them

- on any executor: a local process pool by default, :class:`SerialExecutor` for debugging,
  or a Dask cluster (``dask.distributed.Client(...).get_executor()``, see
  :func:`dask_executor`) when a study outgrows one machine;
- through an on-disk :class:`Cache` keyed by the SHA-256 of the job's inputs (shot, method,
  options, scene) and of the *code version* (``studykit.__version__`` plus a hash of the
  source files of the modules that compute the result), so that re-running a notebook
  recomputes only what changed, and editing the planner invalidates old plans;
- with a tqdm progress bar, and failures reported per job (:class:`BatchError` names every
  failed job and its cause) without losing the jobs that succeeded — those are cached and
  returned on the error's ``result``.

Determinism: a job's result depends only on its inputs (the workers are fresh processes, the
planner is deterministic), so serial, process-pool and Dask runs give bit-identical results;
``tests/batch`` checks that. Results are returned in job order, never completion order.

The cache stores pickles; like any pickle it must only be read from a folder you trust (your
own cache directory).

>>> from studykit import batch                                    # doctest: +SKIP
>>> result = batch.plan_all(shots, ["ours", "ang"], scene="example-a")  # doctest: +SKIP
>>> result.values()["P01-shot1/ours"].end_time                    # doctest: +SKIP
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import dataclasses
import functools
import hashlib
import importlib
import importlib.util
import json
import math
import multiprocessing
import os
import pickle
import threading
import time
import traceback
import warnings
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ._atomic import atomic_open
from .errors import BatchError, StudykitWarning

__all__ = [
    "Job",
    "JobResult",
    "BatchResult",
    "Cache",
    "SerialExecutor",
    "run",
    "input_hash",
    "canonical",
    "code_version",
    "default_cache_dir",
    "dask_executor",
    "make_executor",
    "plan_job",
    "plan_jobs",
    "plan_all",
    "PLANNER_CODE",
    "RENDER_CODE",
    "OVERLAYS",
    "summary_jobs",
    "render_job",
    "load_scene_ref",
    "scene_inputs",
    "trajectory_inputs",
]

#: Modules whose source code determines a plan (their hash enters every plan's cache key).
PLANNER_CODE = ("studykit.planner", "studykit.shot", "studykit.model", "studykit.geometry")

# Bump when the layout of cache entries changes, so old entries are never misread.
_CACHE_FORMAT = 1


# --------------------------------------------------------------------------- hashing


def canonical(obj: Any, where: str = "inputs") -> Any:
    """A JSON-ready, order-independent form of ``obj`` used for hashing.

    Handles ``None``, bools, ints, floats (exact: JSON writes ``repr``; NaN/inf as strings),
    strings, mappings (keys sorted), sequences, NumPy arrays and scalars (dtype, shape and
    values), dataclasses (class name and every field, recursively — so a ``Shot`` hashes by
    its exact radians, not by rounded degrees), ``Path``, and objects with ``to_dict()``.
    Anything else raises :class:`BatchError` naming ``where``: a value that cannot be hashed
    must never silently share a cache entry with another.
    """
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        return x if math.isfinite(x) else {"__float__": repr(x)}
    if isinstance(obj, np.ndarray):
        return {
            "__ndarray__": str(obj.dtype),
            "shape": list(obj.shape),
            "data": [canonical(v, where) for v in obj.ravel().tolist()],
        }
    if isinstance(obj, Path):
        return {"__path__": str(obj)}
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        fields = {f.name: canonical(getattr(obj, f.name), f"{where}.{f.name}") for f in dataclasses.fields(obj)}
        return {"__dataclass__": f"{type(obj).__module__}.{type(obj).__qualname__}", "fields": fields}
    if isinstance(obj, Mapping):
        items = {}
        for k, v in obj.items():
            if not isinstance(k, (str, int, float, bool)) and k is not None:
                raise BatchError(f"{where}: mapping key {k!r} of type {type(k).__name__} cannot be hashed; use str keys")
            items[str(k)] = canonical(v, f"{where}[{k!r}]")
        return {"__map__": dict(sorted(items.items()))}
    if isinstance(obj, (list, tuple)):
        return [canonical(v, f"{where}[{i}]") for i, v in enumerate(obj)]
    to_dict = getattr(obj, "to_dict", None)
    if callable(to_dict):
        return {"__object__": f"{type(obj).__module__}.{type(obj).__qualname__}", "dict": canonical(to_dict(), where)}
    raise BatchError(
        f"{where}: a value of type {type(obj).__module__}.{type(obj).__qualname__} cannot be hashed for the "
        "batch cache; pass plain numbers, strings, arrays, dataclasses or objects with to_dict()"
    )


def input_hash(obj: Any) -> str:
    """SHA-256 hex digest of :func:`canonical` ``(obj)``."""
    text = json.dumps(canonical(obj), sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


@functools.lru_cache(maxsize=None)
def _source_hash(module: str) -> str:
    spec = importlib.util.find_spec(module)
    if spec is None or spec.origin is None:
        raise BatchError(f"code_version: module {module!r} is not importable, so its code version is unknown")
    origin = Path(spec.origin)
    if spec.submodule_search_locations:  # a package: every .py file below it, in a stable order
        root = origin.parent
        files = sorted(p for p in root.rglob("*.py") if "__pycache__" not in p.parts)
    else:
        root = origin.parent
        files = [origin]
    digest = hashlib.sha256()
    for path in files:
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(b"\0")
        digest.update(path.read_bytes())
        digest.update(b"\0")
    return digest.hexdigest()


def code_version(modules: Iterable[str]) -> dict[str, str]:
    """``{"studykit": __version__, module: sha256-of-its-sources, ...}`` for ``modules``.

    A package's hash covers every ``.py`` file below it, so editing any planner file changes
    the version of every plan. Computed once per process.
    """
    from . import __version__

    out = {"studykit": __version__}
    for name in sorted(set(modules)):
        out[name] = _source_hash(name)
    return out


# --------------------------------------------------------------------------- cache


def default_cache_dir() -> Path:
    """``$STUDYKIT_CACHE_DIR``, else ``$XDG_CACHE_HOME/studykit/batch`` (``~/.cache/...``)."""
    env = os.environ.get("STUDYKIT_CACHE_DIR")
    if env:
        return Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "studykit" / "batch"


class Cache:
    """Results on disk, one pickle per key under ``directory/<key[:2]>/<key>.pkl``.

    Writes are atomic (temporary file in the same folder, then ``os.replace``), so a crash or
    two concurrent writers never leave a half-written entry. Counters ``hits``, ``misses`` and
    ``writes`` say what a batch did.
    """

    def __init__(self, directory: str | os.PathLike) -> None:
        self.directory = Path(directory)
        self.hits = 0
        self.misses = 0
        self.writes = 0
        self._lock = threading.Lock()

    def __repr__(self) -> str:
        return f"Cache({str(self.directory)!r}, hits={self.hits}, misses={self.misses}, writes={self.writes})"

    def path(self, key: str) -> Path:
        if len(key) < 8 or not all(c in "0123456789abcdef" for c in key):
            raise BatchError(f"Cache: key {key!r} is not a hex digest")
        return self.directory / key[:2] / f"{key}.pkl"

    def get(self, key: str) -> tuple[bool, Any]:
        """``(True, value)`` on a hit, ``(False, None)`` on a miss.

        An unreadable entry (written by an incompatible version) counts as a miss, with a
        warning naming the file; it is overwritten by the next :meth:`put`.
        """
        path = self.path(key)
        try:
            with open(path, "rb") as fh:
                entry = pickle.load(fh)
        except FileNotFoundError:
            with self._lock:
                self.misses += 1
            return False, None
        except Exception as exc:  # a damaged entry must not stop the batch; recompute it
            warnings.warn(f"batch cache entry {path} is unreadable ({type(exc).__name__}: {exc}); recomputing it", StudykitWarning, stacklevel=2)
            with self._lock:
                self.misses += 1
            return False, None
        if not (isinstance(entry, dict) and entry.get("format") == _CACHE_FORMAT and entry.get("key") == key):
            warnings.warn(f"batch cache entry {path} has an unknown layout; recomputing it", StudykitWarning, stacklevel=2)
            with self._lock:
                self.misses += 1
            return False, None
        with self._lock:
            self.hits += 1
        return True, entry["value"]

    def put(self, key: str, value: Any, **info: Any) -> Path:
        """Store ``value`` under ``key`` atomically; ``info`` (job name, seconds) is kept beside it."""
        path = self.path(key)
        path.parent.mkdir(parents=True, exist_ok=True)
        entry = {"format": _CACHE_FORMAT, "key": key, "value": value, "info": info}
        with atomic_open(path, "wb") as fh:
            pickle.dump(entry, fh, protocol=pickle.HIGHEST_PROTOCOL)
        with self._lock:
            self.writes += 1
        return path

    def __contains__(self, key: str) -> bool:
        return self.path(key).exists()

    def __len__(self) -> int:
        return sum(1 for _ in self.directory.glob("*/*.pkl")) if self.directory.exists() else 0

    def clear(self) -> int:
        """Delete every entry; returns how many were deleted."""
        n = 0
        if self.directory.exists():
            for path in self.directory.glob("*/*.pkl"):
                path.unlink(missing_ok=True)
                n += 1
        return n


def _resolve_cache(cache: Cache | str | os.PathLike | bool | None) -> Cache | None:
    if cache is None or cache is True:
        return Cache(default_cache_dir())
    if cache is False:
        return None
    if isinstance(cache, Cache):
        return cache
    if isinstance(cache, (str, os.PathLike)):
        return Cache(cache)
    raise BatchError(f"cache must be a Cache, a folder path, True/None (default folder) or False (off), got {type(cache).__name__}")


# --------------------------------------------------------------------------- executors


class SerialExecutor(cf.Executor):
    """Runs each job in the calling process at ``submit`` time (debugging, tests, notebooks
    that must stay in one process)."""

    def __init__(self) -> None:
        self._shutdown = False

    def submit(self, fn, /, *args, **kwargs) -> cf.Future:
        if self._shutdown:
            raise RuntimeError("cannot schedule new futures after shutdown")
        future: cf.Future = cf.Future()
        future.set_running_or_notify_cancel()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as exc:
            future.set_exception(exc)
        return future

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._shutdown = True


def _default_executor(n_jobs: int, max_workers: int | None) -> cf.Executor:
    workers = max_workers or os.cpu_count() or 1
    workers = max(1, min(workers, n_jobs))
    if workers == 1:  # one process would only add its start-up time to the work
        return SerialExecutor()
    # spawn, not fork: the parent may hold open3d/torch/CasADi threads, and forking a
    # multi-threaded process can deadlock the child.
    return cf.ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))


class _DaskExecutor(cf.Executor):
    """A Dask client's executor that closes its client (and the cluster it started) on
    ``shutdown``."""

    def __init__(self, client, cluster=None) -> None:
        self._client, self._cluster = client, cluster
        self._executor = client.get_executor()

    def submit(self, fn, /, *args, **kwargs) -> cf.Future:
        return self._executor.submit(fn, *args, **kwargs)

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._executor.shutdown(wait=wait)
        self._client.close()
        if self._cluster is not None:
            self._cluster.close()


def _dask(address: str | None, cluster_kwargs: dict[str, Any]) -> _DaskExecutor:
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError as exc:  # dask is a declared dependency; say how to get it anyway
        raise BatchError("the Dask executor needs dask[distributed]: pip install 'dask[distributed]'") from exc
    if address is None:
        cluster_kwargs.setdefault("dashboard_address", None)
        cluster = LocalCluster(**cluster_kwargs)
        return _DaskExecutor(Client(cluster), cluster)
    if cluster_kwargs:
        raise BatchError(f"dask executor: cluster options {sorted(cluster_kwargs)} only apply without an address")
    return _DaskExecutor(Client(address))


def make_executor(workers: int | None = None, dask: str | None = None) -> cf.Executor:
    """A long-lived executor for a session of several batches (a notebook): its workers keep
    their built planner problems and loaded scenes between batches. Call ``shutdown()`` at
    the end (or use it as a context manager).

    ``dask``: a scheduler address, or ``"local"`` for a new ``LocalCluster`` of ``workers``
    single-threaded processes; otherwise a spawn-based process pool of ``workers`` (default:
    CPU count) processes, or :class:`SerialExecutor` when ``workers == 1``.
    """
    if workers is not None and workers < 1:
        raise BatchError(f"make_executor: workers must be >= 1 or None, got {workers}")
    if dask == "local":
        return _dask(None, {"n_workers": workers or os.cpu_count() or 1, "threads_per_worker": 1, "processes": True})
    if dask is not None:
        return _dask(dask, {})
    return _default_executor(workers or os.cpu_count() or 1, workers)


@contextlib.contextmanager
def dask_executor(address: str | None = None, **cluster_kwargs: Any) -> Iterator[cf.Executor]:
    """An executor on a Dask cluster: ``address`` of a running scheduler
    (``tcp://host:8786``), or a new ``LocalCluster(**cluster_kwargs)`` when it is ``None``.

    The client (and a cluster this function started) is closed on exit.
    """
    executor = _dask(address, dict(cluster_kwargs))
    try:
        yield executor
    finally:
        executor.shutdown()


# --------------------------------------------------------------------------- jobs and results


@dataclasses.dataclass(frozen=True)
class Job:
    """One unit of work: ``func(**kwargs)`` named ``name``.

    ``func`` must be importable by name (a module-level function) so process pools and Dask
    workers can run it. ``inputs`` is what identifies the result for the cache (default: the
    ``kwargs``); ``code`` lists the modules whose sources enter the key besides ``func``'s own.
    ``outputs`` names files the job writes: a cached result whose files are gone is
    recomputed.
    """

    name: str
    func: Callable[..., Any]
    kwargs: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    inputs: Any = None
    code: tuple[str, ...] = ()
    outputs: tuple[str, ...] = ()

    def key(self) -> str:
        """The cache key: SHA-256 of the function, its inputs and the code version."""
        func_name = f"{self.func.__module__}:{getattr(self.func, '__qualname__', repr(self.func))}"
        modules = set(self.code)
        if self.func.__module__ != "__main__":
            modules.add(self.func.__module__)
        inputs = self.kwargs if self.inputs is None else self.inputs
        return input_hash(
            {
                "func": func_name,
                "inputs": canonical(inputs, f"job {self.name!r} inputs"),
                "code": code_version(modules),
            }
        )


@dataclasses.dataclass(frozen=True)
class JobResult:
    """What became of one job: ``value`` when ``ok``, else ``error`` (type and message) and
    the worker's ``traceback``; ``cached`` when it came from the cache; ``seconds`` of work
    (wall clock) and ``cpu_seconds`` (CPU time of the thread that ran it)."""

    name: str
    key: str
    ok: bool
    value: Any = None
    error: str | None = None
    traceback: str | None = None
    cached: bool = False
    seconds: float = 0.0
    cpu_seconds: float = 0.0


class BatchResult:
    """The results of :func:`run`, in job order (a read-only mapping name → :class:`JobResult`)."""

    def __init__(self, results: Sequence[JobResult], wall_s: float) -> None:
        self.results = {r.name: r for r in results}
        self.wall_s = wall_s

    def __getitem__(self, name: str) -> JobResult:
        return self.results[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self.results)

    def __len__(self) -> int:
        return len(self.results)

    def __repr__(self) -> str:
        return (
            f"BatchResult({len(self)} jobs: {len(self.succeeded)} ok ({self.n_cached} from cache), "
            f"{len(self.failed)} failed, {self.wall_s:.1f} s)"
        )

    @property
    def succeeded(self) -> dict[str, JobResult]:
        return {k: r for k, r in self.results.items() if r.ok}

    @property
    def failed(self) -> dict[str, JobResult]:
        return {k: r for k, r in self.results.items() if not r.ok}

    @property
    def n_cached(self) -> int:
        return sum(r.cached for r in self.results.values())

    def values(self) -> dict[str, Any]:
        """``{name: value}`` of the jobs that succeeded, in job order."""
        return {k: r.value for k, r in self.results.items() if r.ok}

    def table(self):
        """A pandas DataFrame, one row per job: name, ok, cached, seconds, cpu_seconds, error."""
        import pandas as pd

        return pd.DataFrame(
            [{"job": r.name, "ok": r.ok, "cached": r.cached, "seconds": r.seconds, "cpu_seconds": r.cpu_seconds,
              "error": r.error} for r in self.results.values()]
        )

    def raise_for_errors(self) -> "BatchResult":
        """Raise :class:`BatchError` naming every failed job; returns ``self`` when none failed."""
        failed = self.failed
        if failed:
            lines = [f"  {name}: {r.error}" for name, r in failed.items()]
            err = BatchError(f"{len(failed)} of {len(self)} batch jobs failed:\n" + "\n".join(lines))
            err.result = self  # type: ignore[attr-defined]
            err.failures = failed  # type: ignore[attr-defined]
            raise err
        return self


@dataclasses.dataclass(frozen=True)
class _Outcome:
    ok: bool
    value: Any
    error: str | None
    traceback: str | None
    seconds: float
    cpu_seconds: float = 0.0


def _call(func: Callable[..., Any], kwargs: Mapping[str, Any]) -> _Outcome:
    """Run one job in a worker. Errors come back as text so that an exception that cannot be
    pickled (a CasADi or open3d error) still reaches the caller with its message."""
    start, cpu = time.perf_counter(), time.thread_time()
    try:
        value = func(**kwargs)
    except Exception as exc:
        return _Outcome(False, None, f"{type(exc).__name__}: {exc}", traceback.format_exc(),
                        time.perf_counter() - start, time.thread_time() - cpu)
    return _Outcome(True, value, None, None, time.perf_counter() - start, time.thread_time() - cpu)


def _progress(total: int, desc: str, enabled: bool):
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, unit="job", disable=not enabled or total == 0, leave=True)


def run(
    jobs: Iterable[Job],
    executor: cf.Executor | str | None = None,
    *,
    cache: Cache | str | os.PathLike | bool | None = None,
    max_workers: int | None = None,
    progress: bool = True,
    desc: str = "batch",
    errors: str = "raise",
) -> BatchResult:
    """Run ``jobs``, reading and filling ``cache``; returns a :class:`BatchResult` in job order.

    ``executor``: any ``concurrent.futures.Executor`` (kept open: the caller owns it), the
    string ``"serial"``, or ``None`` for a new spawn-based process pool of ``max_workers``
    (default: CPU count; in-process when that or the number of jobs to run is 1) that is
    shut down afterwards. Jobs found in the cache are not
    submitted; jobs with equal keys run once. ``cache``: a :class:`Cache`, a folder,
    ``None``/``True`` for :func:`default_cache_dir`, ``False`` for no cache.
    ``errors="raise"`` raises :class:`BatchError` after *all* jobs finished if any failed
    (the successes are cached and on the error's ``result``); ``"collect"`` returns them in
    the result's ``failed``.
    """
    if errors not in ("raise", "collect"):
        raise BatchError(f"run: errors must be 'raise' or 'collect', got {errors!r}")
    jobs = list(jobs)
    for i, job in enumerate(jobs):
        if not isinstance(job, Job):
            raise BatchError(f"run: jobs[{i}] must be a studykit.batch.Job, got {type(job).__name__}")
    names = [j.name for j in jobs]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise BatchError(f"run: job names must be unique; repeated: {dupes}")
    store = _resolve_cache(cache)
    start = time.perf_counter()

    keys = {j.name: j.key() for j in jobs}
    done: dict[str, JobResult] = {}
    todo: dict[str, Job] = {}  # key -> first job with that key
    for job in jobs:
        key = keys[job.name]
        if key in todo:
            continue
        if store is not None:
            hit, value = store.get(key)
            if hit and not all(Path(p).is_file() for p in job.outputs):
                hit = False  # the result names files that were deleted since: make them again
            if hit:
                done[job.name] = JobResult(job.name, key, True, value, cached=True)
                continue
        todo[key] = job

    by_key: dict[str, JobResult] = {}
    if todo:
        own = executor is None
        if executor is None:
            pool: cf.Executor = _default_executor(len(todo), max_workers)
        elif executor == "serial":
            pool = SerialExecutor()
        elif isinstance(executor, cf.Executor):
            pool = executor
        else:
            raise BatchError(f"run: executor must be a concurrent.futures.Executor, 'serial' or None, got {executor!r}")
        futures: dict[cf.Future, tuple[str, Job]] = {}
        bar = _progress(len(todo), desc, progress)
        try:
            for key, job in todo.items():
                futures[pool.submit(_call, job.func, dict(job.kwargs))] = (key, job)
            for future in cf.as_completed(futures):
                key, job = futures[future]
                try:
                    outcome = future.result()
                except Exception as exc:  # the executor itself failed (worker died, pickling)
                    outcome = _Outcome(False, None, f"{type(exc).__name__}: {exc}", traceback.format_exc(), 0.0)
                if outcome.ok and store is not None:
                    store.put(key, outcome.value, job=job.name, seconds=outcome.seconds)
                by_key[key] = JobResult(
                    job.name, key, outcome.ok, outcome.value, outcome.error, outcome.traceback, False, outcome.seconds,
                    outcome.cpu_seconds,
                )
                bar.update(1)
                if not outcome.ok:
                    bar.set_postfix_str(f"{sum(not r.ok for r in by_key.values())} failed")
        except BaseException:
            for future in futures:
                future.cancel()
            if own:
                pool.shutdown(wait=False, cancel_futures=True)
                own = False
            raise
        finally:
            bar.close()
            if own:
                pool.shutdown(wait=True)

    ordered = []
    for job in jobs:
        if job.name in done:
            ordered.append(done[job.name])
        else:
            r = by_key[keys[job.name]]
            ordered.append(r if r.name == job.name else dataclasses.replace(r, name=job.name))
    result = BatchResult(ordered, time.perf_counter() - start)
    if errors == "raise":
        result.raise_for_errors()
    return result


# --------------------------------------------------------------------------- planning


def _scene_file(ref: str) -> tuple[str, Path]:
    """``("example", params file)`` for a named example scene, ``("file", path)`` for a mesh file."""
    from . import scene as scene_mod

    if ref in scene_mod.available_examples():
        return "example", scene_mod.scenes_dir() / f"{ref}.json"
    path = Path(ref)
    if path.is_file():
        return "file", path
    raise BatchError(
        f"scene {ref!r} is neither an example scene (available: {scene_mod.available_examples() or 'none'}) "
        "nor an existing scene file"
    )


@functools.lru_cache(maxsize=8)
def load_scene_ref(ref: str):
    """The scene ``ref`` names, built once per process (open3d scenes cannot be pickled, so
    every worker builds its own from the reference)."""
    from . import scene as scene_mod

    kind, path = _scene_file(ref)
    return scene_mod.example(ref) if kind == "example" else scene_mod.load_scene(path)


def scene_inputs(ref: str | None) -> Any:
    """What identifies a scene for the cache: its reference plus the bytes of its definition
    (example parameters or mesh file), so that editing a scene replans its shots."""
    if ref is None:
        return None
    kind, path = _scene_file(ref)
    return {"ref": str(ref), "kind": kind, "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}


def _plan(shot, method: str, options, scene: str | None):
    """Worker side of a plan job: load the scene once per process, then plan."""
    from . import planner

    kwargs: dict[str, Any] = {}
    if scene is not None:
        kwargs["ray_cast"] = load_scene_ref(scene).center_ray_cast
    return planner.plan(shot, method, options, **kwargs)


def plan_job(shot, method: str, options=None, scene: str | None = None, name: str | None = None) -> Job:
    """A :class:`Job` planning ``shot`` with ``method`` (``options``: ``PlannerOptions`` or
    ``None``; ``scene``: a reference :func:`studykit.scene.load_scene` resolves in the worker,
    whose ``center_ray_cast`` the LOOK-AT baseline uses). Named ``<shot_id>/<method>``."""
    from .shot import METHODS, Shot

    if not isinstance(shot, Shot):
        raise BatchError(f"plan_job: shot must be a studykit.Shot, got {type(shot).__name__}")
    if method not in METHODS:
        raise BatchError(f"plan_job: shot {shot.shot_id!r}: unknown method {method!r}; expected one of {list(METHODS)}")
    code = PLANNER_CODE + (("studykit.scene",) if scene is not None else ())
    return Job(
        name=name or f"{shot.shot_id}/{method}",
        func=_plan,
        kwargs={"shot": shot, "method": method, "options": options, "scene": scene},
        inputs={"shot": shot, "method": method, "options": options, "scene": scene_inputs(scene)},
        code=code,
    )


def plan_jobs(shots: Iterable, methods: Sequence[str], options=None, scene: str | None = None) -> list[Job]:
    """One :func:`plan_job` per (shot, method), shots outer, methods inner. ``scene`` may be a
    single reference or ``None`` to use each shot's own ``shot.scene``."""
    jobs = []
    for shot in shots:
        ref = scene if scene is not None else (shot.scene if shot.scene not in (None, "", "none") else None)
        for method in methods:
            jobs.append(plan_job(shot, method, options, ref))
    return jobs


def plan_all(
    shots: Iterable,
    methods: Sequence[str] = ("ours", "ours-cf", "ang", "lookat"),
    options=None,
    *,
    scene: str | None = None,
    executor: cf.Executor | str | None = None,
    cache: Cache | str | os.PathLike | bool | None = None,
    max_workers: int | None = None,
    progress: bool = True,
    errors: str = "raise",
) -> BatchResult:
    """Plan every shot with every method through :func:`run`; values are ``Trajectory`` objects
    keyed ``"<shot_id>/<method>"``. Shot ids must be unique."""
    shots = list(shots)
    ids = [s.shot_id for s in shots]
    dupes = sorted({i for i in ids if ids.count(i) > 1})
    if dupes:
        raise BatchError(f"plan_all: shot ids must be unique; repeated: {dupes}")
    jobs = plan_jobs(shots, methods, options, scene)
    return run(jobs, executor, cache=cache, max_workers=max_workers, progress=progress, desc="planning", errors=errors)


# --------------------------------------------------------------------------- metrics and rendering

#: Modules whose code determines a rendered clip.
RENDER_CODE = ("studykit.render", "studykit.scene", "studykit.shot", "studykit.geometry", "studykit.model")
#: Overlays a render job can draw, by name (closures cannot travel to other processes).
OVERLAYS = ("thirds", "box", "intent", "label")


def _summary(traj, fps: float) -> dict[str, Any]:
    from . import metrics

    return metrics.summary(traj, fps=fps)


def summary_jobs(trajectories: Mapping[str, Any], fps: float = 30.0) -> list[Job]:
    """One job per trajectory computing :func:`studykit.metrics.summary` (named by the keys)."""
    return [
        Job(name=name, func=_summary, kwargs={"traj": traj, "fps": float(fps)},
            inputs={"traj": trajectory_inputs(traj), "fps": float(fps)},
            code=("studykit.metrics",) + PLANNER_CODE)
        for name, traj in trajectories.items()
    ]


def trajectory_inputs(traj) -> dict[str, Any]:
    """What identifies a trajectory: its arrays, method and shot (not its solver timings)."""
    return {
        "t": traj.t, "states": traj.states, "inputs": traj.inputs, "theta": traj.theta,
        "theta_rate": traj.theta_rate, "progress_input": traj.progress_input, "method": traj.method,
        "shot": traj.shot,
    }


def _overlay_objects(names: Sequence[str]) -> list:
    from . import render

    unknown = [n for n in names if n not in OVERLAYS]
    if unknown:
        raise BatchError(f"render job: unknown overlays {unknown}; expected some of {list(OVERLAYS)}")
    build = {"thirds": render.thirds_grid, "box": render.target_box, "intent": render.intended_cross, "label": render.method_label}
    return [build[n]() for n in names]


def _render(traj, scene: str, path: str, resolution: tuple[int, int], fps: float, overlays: tuple[str, ...], shadows: bool) -> str:
    """Worker side of a render job: the clip at ``path`` (returns the path)."""
    from . import render

    render.render_video(
        load_scene_ref(scene), traj, path, fps=fps, resolution=tuple(resolution),
        overlays=_overlay_objects(overlays), shadows=shadows, progress=False,
    )
    return str(path)


def render_job(
    traj,
    scene: str,
    path: str | os.PathLike,
    *,
    resolution: tuple[int, int] = (640, 360),
    fps: float = 30.0,
    overlays: Sequence[str] = (),
    shadows: bool = True,
    name: str | None = None,
) -> Job:
    """A :class:`Job` rendering ``traj`` in ``scene`` (a reference as in :func:`plan_job`) to the
    MP4 ``path``, with named ``overlays`` (:data:`OVERLAYS`). Cached: a re-run with the same
    trajectory and settings skips the render while the file exists."""
    overlays = tuple(overlays)
    _overlay_objects(overlays)  # fail early, in the caller, on a misspelt overlay
    path = str(Path(path).resolve())
    return Job(
        name=name or Path(path).stem,
        func=_render,
        kwargs={"traj": traj, "scene": scene, "path": path, "resolution": tuple(resolution), "fps": float(fps),
                "overlays": overlays, "shadows": bool(shadows)},
        inputs={"traj": trajectory_inputs(traj), "scene": scene_inputs(scene), "path": path,
                "resolution": list(resolution), "fps": float(fps), "overlays": list(overlays), "shadows": bool(shadows)},
        code=RENDER_CODE,
        outputs=(path,),
    )
