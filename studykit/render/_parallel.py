"""The frames of a clip rendered by worker processes, handed back in order.

Each worker receives the scene once (pickled when the pool starts; it rebuilds its own
ray-casting structure and shading tables on its first frame) and then only small per-frame
requests (a pose and the render options). At most ``2 x workers`` frames are in flight, so
memory stays flat in the clip's length. Workers shade on one thread each (the clip's
parallelism is across frames); the kernels do not depend on the thread count, so the frames
are the same bit for bit with any number of workers.

Processes start with ``spawn`` (never ``fork``: open3d's and the shading kernels' thread
pools do not survive a fork), so a script that renders with workers must guard its top level
with ``if __name__ == "__main__":``. The pool is kept for the next clip of the same scene
(the survey renders many) and closed after ``_IDLE_CLOSE_S`` seconds without a clip, by
:func:`close_workers` or at exit (so an idle notebook does not hold the workers' memory).
"""

from __future__ import annotations

import atexit
import collections
import concurrent.futures as cf
import multiprocessing
import multiprocessing.connection
import os
import pickle
import signal
import threading
import weakref
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np

from ..errors import RenderError
from ..scene import Scene

__all__ = ["default_workers", "render_poses", "close_workers"]

# Below this many primary rays in a clip (about 5 frames of 720p, or a 10-s 320x180 clip at
# 10 fps) starting processes (about 2.5 s of CPU each: imports, the scene's ray-casting
# structure, the compiled kernels) costs more than it saves, and an automatic worker count
# renders in this process, unless a pool for the scene is already running (the survey renders
# many short clips of one scene in a row: the first starts the pool, the others reuse it).
_MIN_PARALLEL_RAYS = 5_000_000
# Seconds an unused pool waits for the next clip before its workers exit.
_IDLE_CLOSE_S = 30.0


def default_workers() -> int:
    """The cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


def _render_one(scene: Scene, pose, options: dict[str, Any]) -> np.ndarray:
    from ._camera import Camera, render_camera

    position, yaw, pitch = pose
    cam = Camera(position, yaw, pitch, options["fov_y"], options["resolution"])
    img, _ = render_camera(scene, cam, shadows=options["shadows"], antialias=options["antialias"],
                           look=options["look"], haze=options.get("haze", True))
    return img


# --- worker side -----------------------------------------------------------------------------

_WORKER_SCENE: list[Scene] = []


def _exit_with_parent() -> None:
    """Exit when the parent process dies (a killed parent would otherwise leave its workers
    waiting on their task queue for ever)."""
    parent = multiprocessing.parent_process()
    if parent is None:
        return

    def watch() -> None:
        multiprocessing.connection.wait([parent.sentinel])
        os._exit(1)

    threading.Thread(target=watch, name="studykit-render-parent-watch", daemon=True).start()


def _keep_freed_memory() -> None:
    """glibc only: serve buffers up to 32 MB from the heap and never give freed heap memory
    back, so that a frame's ~30 MB of fresh open3d and NumPy buffers reuse the previous
    frame's pages instead of mapping new zeroed ones (measured on a 720p frame: 5,400 page
    faults and 12-40 ms of system time per frame before, none after; the worker's resident
    memory grows by ~30 MB once). Only in the workers: the parent's allocator is the user's."""
    import ctypes

    try:
        libc = ctypes.CDLL("libc.so.6")
        mallopt = libc.mallopt
    except (OSError, AttributeError):  # not glibc
        return
    m_trim_threshold, m_mmap_threshold = -1, -3
    mallopt(m_mmap_threshold, 32 << 20)  # the largest value glibc accepts
    mallopt(m_trim_threshold, 1 << 30)


def _init_worker(scene_bytes: bytes) -> None:
    import numba

    from ._shade import set_cast_threads

    # Ctrl-C (or a notebook kernel's interrupt at shutdown) goes to the whole process group:
    # the parent handles it and closes the pool; an idle worker would only print a traceback
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _exit_with_parent()
    _keep_freed_memory()
    # one thread per worker for both the shading kernels and open3d's casts: the workers
    # already fill the cores, more threads would only contend for them
    numba.set_num_threads(1)
    set_cast_threads(1)
    _WORKER_SCENE[:] = [pickle.loads(scene_bytes)]


def _work(pose, options) -> np.ndarray:
    return _render_one(_WORKER_SCENE[0], pose, options)


# --- parent side -----------------------------------------------------------------------------


class _Pool:
    def __init__(self, scene: Scene, workers: int) -> None:
        ctx = multiprocessing.get_context("spawn")
        self.scene_ref = weakref.ref(scene)
        self.workers = workers
        self.executor = cf.ProcessPoolExecutor(workers, mp_context=ctx, initializer=_init_worker,
                                               initargs=(pickle.dumps(scene, protocol=pickle.HIGHEST_PROTOCOL),))

    def serves(self, scene: Scene, workers: int) -> bool:
        return self.scene_ref() is scene and self.workers == workers

    def close(self) -> None:
        self.executor.shutdown(wait=True, cancel_futures=True)


_POOL: list[_Pool] = []
_POOL_LOCK = threading.RLock()
_IDLE_TIMER: list[threading.Timer] = []


def _cancel_idle_timer() -> None:
    while _IDLE_TIMER:
        _IDLE_TIMER.pop().cancel()


def _pool(scene: Scene, workers: int) -> _Pool:
    with _POOL_LOCK:
        _cancel_idle_timer()
        if _POOL and _POOL[0].serves(scene, workers):
            return _POOL[0]
        close_workers()
        pool = _Pool(scene, workers)
        _POOL.append(pool)
        return pool


def _running(scene: Scene, workers: int) -> bool:
    """Is a pool of ``workers`` for ``scene`` already started (and so free to use)?"""
    with _POOL_LOCK:
        return bool(_POOL) and _POOL[0].serves(scene, workers)


def _release() -> None:
    """A clip is done: close the pool unless another clip wants it soon."""
    with _POOL_LOCK:
        _cancel_idle_timer()
        timer = threading.Timer(_IDLE_CLOSE_S, close_workers)
        timer.daemon = True
        _IDLE_TIMER.append(timer)
        timer.start()


def close_workers() -> None:
    """Stop the worker processes kept for the last clip's scene (if any)."""
    with _POOL_LOCK:
        _cancel_idle_timer()
        while _POOL:
            _POOL.pop().close()


atexit.register(close_workers)


def render_poses(scene: Scene, poses: Sequence, options: dict[str, Any], workers: int | None = None) -> Iterator[np.ndarray]:
    """Frames (h, w, 3) uint8 of ``poses`` (``(position (3,), yaw, pitch)`` each), in order.

    ``options``: ``fov_y``, ``resolution``, ``shadows``, ``antialias``, ``look`` (and
    ``haze``). ``workers`` processes (``None``: :func:`default_workers`, but this process
    alone for a clip too short to gain from more unless a pool for the scene is running,
    and in a process that is itself a multiprocessing child).
    """
    n = len(poses)
    if workers is None:
        w, h = options["resolution"]
        workers = default_workers()
        if n * w * h < _MIN_PARALLEL_RAYS and not _running(scene, workers):
            workers = 1
        elif multiprocessing.parent_process() is not None:
            # a worker of a batch pool or Dask: its siblings fill the cores, and a pool kept
            # inside a pool worker would hold up that executor's shutdown
            workers = 1
    try:
        workers = int(workers)
    except (TypeError, ValueError):
        raise RenderError(f"workers must be a positive integer or None, got {workers!r}") from None
    if workers < 1:
        raise RenderError(f"workers must be a positive integer or None, got {workers}")
    workers = min(workers, max(n, 1))
    if workers == 1:
        for pose in poses:
            yield _render_one(scene, pose, options)
        return
    pool = _pool(scene, workers)
    pending: collections.deque = collections.deque()
    todo = iter(poses)
    limit = 2 * workers
    try:
        for pose in todo:
            pending.append(pool.executor.submit(_work, pose, options))
            if len(pending) >= limit:
                break
        while pending:
            try:
                img = pending.popleft().result()
            except cf.process.BrokenProcessPool as exc:
                close_workers()
                raise RenderError(f"a render worker process died ({exc}); try workers=1") from None
            for pose in todo:
                pending.append(pool.executor.submit(_work, pose, options))
                break
            yield img
    finally:
        for fut in pending:
            fut.cancel()
        _release()
