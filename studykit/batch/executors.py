"""Executors a batch runs on: in-process, a local process pool, a Dask cluster."""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import multiprocessing
import os
from collections.abc import Iterator
from typing import Any

from ..errors import BatchError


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
