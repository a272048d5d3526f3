"""Jobs, their results, and :func:`run`, which runs jobs through an executor and the cache."""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import os
import time
import traceback
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from ..errors import BatchError
from .cache import Cache, _resolve_cache
from .executors import SerialExecutor, _default_executor
from .hashing import canonical, code_version, input_hash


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
