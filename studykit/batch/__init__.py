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

from .cache import Cache, default_cache_dir
from .executors import SerialExecutor, dask_executor, make_executor
from .hashing import PLANNER_CODE, canonical, code_version, forget_code_versions, input_hash
from .planning import load_scene_ref, plan_all, plan_job, plan_jobs, scene_inputs
from .rendering import (
    OVERLAYS,
    RENDER_CODE,
    render_job,
    summary_jobs,
    trajectory_inputs,
)
from .run import BatchResult, Job, JobResult, run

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
    "forget_code_versions",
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
