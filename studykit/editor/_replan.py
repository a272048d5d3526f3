"""Re-planning in the background while the user edits: debounced, newest edit wins.

:class:`LatestWorker` runs one job function on a daemon thread. Each :meth:`~LatestWorker.submit`
replaces whatever is waiting; a job starts only after ``debounce_s`` without a newer
submission, so a burst of arrow-key nudges or a drag's last few messages cost one solve. A
solve that is already running cannot be interrupted through :func:`studykit.planner.plan`
(IPOPT has no cancel from another thread there), so a newer edit *supersedes* it instead: the
job checks :meth:`~LatestWorker.superseded` between the methods it solves and stops, and
the editor applies a result only if its version is still the current one — a stale plan is
never shown. Its trajectory is still kept as the next warm start, since it is close.

:func:`plan_capturing` plans one method and returns the planner's warnings mapped to the
keyframe they concern (:class:`KeyframeWarning`) instead of printing them.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import re
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from ..errors import PlanningError, StudykitError
from ..shot import Shot, Trajectory

__all__ = ["KeyframeWarning", "LatestWorker", "PlanResult", "plan_capturing", "keyframe_of_warning", "clearance_warnings"]

# warnings.catch_warnings swaps process-wide state; the editor's threads take turns with it.
_WARNINGS_LOCK = threading.Lock()
_KEYFRAME_RE = re.compile(r"\bkeyframes? (\d+)\b")
_TIME_RE = re.compile(r"\bt = (-?\d+(?:\.\d+)?) s\b")


@dataclasses.dataclass(frozen=True)
class KeyframeWarning:
    """A warning shown next to keyframe ``keyframe`` (None: about the whole shot), from
    ``source`` (a planning method, ``identify`` or ``editor``)."""

    keyframe: int | None
    source: str
    message: str
    category: str = "StudykitWarning"

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True)
class PlanResult:
    """One method's plan for shot ``version``: the ``trajectory`` or the ``error`` that
    prevented it, the ``warnings`` and the wall ``seconds`` the call took."""

    version: int
    method: str
    trajectory: Trajectory | None
    error: str | None
    warnings: tuple[KeyframeWarning, ...]
    seconds: float


def _keyframe_at_time(traj: Trajectory, shot: Shot, t_s: float) -> int:
    """The keyframe nearest in progress to time ``t_s`` of ``traj``: the progress share
    θ(t)/θ(T) against the keyframes' share of the chord length (the spline's knots)."""
    t_s = float(np.clip(t_s, traj.t[0], traj.t[-1]))
    theta = float(traj.sample([t_s]).theta[0])
    share = theta / max(float(traj.theta[-1]), 1e-9)
    chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(shot.positions, axis=0), axis=1))])
    knots = chord / max(chord[-1], 1e-9)
    return int(np.argmin(np.abs(knots - share)))


def keyframe_of_warning(message: str, shot: Shot | None, traj: Trajectory | None = None, warning=None) -> int | None:
    """The keyframe a planner warning is about: an explicit ``keyframe``/``keyframe_index``
    attribute of the warning, else "keyframe N" in its text, else the keyframe nearest the
    time "t = X s" it names on ``traj``; None when it names neither (a shot-level warning)."""
    n = len(shot.keyframes) if shot is not None else 0
    for attr in ("keyframe", "keyframe_index"):
        value = getattr(warning, attr, None)
        if isinstance(value, (int, np.integer)) and 0 <= int(value) < max(n, 1):
            return int(value)
    m = _KEYFRAME_RE.search(message)
    if m and int(m.group(1)) < max(n, 1):
        return int(m.group(1))
    m = _TIME_RE.search(message)
    if m and traj is not None and shot is not None:
        return _keyframe_at_time(traj, shot, float(m.group(1)))
    return None


def capture(fn: Callable, *args, **kwargs):
    """``(result or None, exception or None, [warnings.WarningMessage])`` of ``fn(*args,
    **kwargs)``. Every warning is recorded (``always``, so a message repeated after an undo
    shows again). Warnings that are not studykit's are re-issued afterwards: while the lock is
    held a warning from another thread may land here too, and it must not be lost."""
    from ..errors import studykit_warnings

    with _WARNINGS_LOCK, studykit_warnings() as ours:
        try:
            result, error = fn(*args, **kwargs), None
        except StudykitError as exc:
            result, error = None, exc
    return result, error, ours


def _plan_kwargs(scene, scene_aware: bool) -> dict[str, Any]:
    """``scene=`` when asked for and the planner takes it."""
    from ..planner import plan

    if scene_aware and scene is not None and "scene" in inspect.signature(plan).parameters:
        return {"scene": scene}
    return {}


def plan_capturing(version: int, shot: Shot, method: str, options, scene, warm: Trajectory | None,
                   scene_aware: bool = False) -> PlanResult:
    """Plan ``shot`` with ``method``, warm-started from ``warm`` when given (a cold solve
    if the warm one fails: a previous plan of a very different shot can mislead the solver).
    ``scene_aware`` passes the scene to the planner (clearance rows and occlusion cost, see
    :mod:`studykit.planner.scene_terms`)."""
    from ..planner import plan

    ray_cast = scene.center_ray_cast if scene is not None else None
    extra = _plan_kwargs(scene, scene_aware)
    t0 = time.perf_counter()
    traj, error, log = capture(plan, shot, method, options, ray_cast=ray_cast, warm_start=warm, **extra)
    if error is not None and warm is not None and isinstance(error, PlanningError):
        traj, error, log = capture(plan, shot, method, options, ray_cast=ray_cast, **extra)
    seconds = time.perf_counter() - t0
    found = tuple(
        KeyframeWarning(keyframe_of_warning(str(w.message), shot, traj, w.message), method, str(w.message),
                        w.category.__name__)
        for w in log
    )
    return PlanResult(version, method, traj, None if error is None else str(error), found, seconds)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[(start, stop)]`` of the True runs of a 1-D bool array."""
    edges = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)))


def clearance_warnings(scene, shot: Shot, clearance_m: float, traj: Trajectory | None = None,
                       samples_per_stage: int = 4) -> list[KeyframeWarning]:
    """"Too close to a building": keyframes (``traj`` None) or the planned path (sampled
    ``samples_per_stage`` times per stage) closer than ``clearance_m`` to the scene's geometry,
    by exact signed distance (:func:`studykit.scene.distance.nearest`). One warning per
    keyframe, or per stretch of the path, naming the object and the distance; a stretch is
    shown at the keyframe nearest in progress to its closest point."""
    from ..scene import distance as sd

    out = []
    if traj is None:
        near = sd.nearest(scene, shot.positions)
        names = near.object_names(scene)
        for i in np.flatnonzero(near.distance < clearance_m):
            where = "lies inside" if near.distance[i] < 0 else f"is {near.distance[i]:.1f} m from"
            out.append(KeyframeWarning(int(i), "editor", f"keyframe {int(i)} {where} {names[i]!r}, closer than the "
                                       f"clearance {clearance_m:g} m (too close to a building: the drone cannot fly there)"))
        return out
    t = np.linspace(traj.t[0], traj.t[-1], traj.n_stages * samples_per_stage + 1)
    smp = traj.sample(t)
    near = sd.nearest(scene, smp.position)
    for a, b in _runs(near.distance < clearance_m):
        j = a + int(np.argmin(near.distance[a:b]))
        name = scene.object(int(near.object_id[j])).name
        k = _keyframe_at_time(traj, shot, float(t[j]))
        out.append(KeyframeWarning(k, traj.method, f"the {traj.method} path passes {near.distance[j]:.1f} m from {name!r} at "
                                   f"t = {t[j]:.1f} s ({t[a]:.1f}-{t[b - 1]:.1f} s closer than the clearance {clearance_m:g} m)"))
    return out


class LatestWorker:
    """A daemon thread that runs ``job(payload, worker)`` on the newest submitted payload,
    ``debounce_s`` after the last submission. ``job`` may call :meth:`superseded` to stop
    early; exceptions it raises are passed to ``on_error(payload, exc)``."""

    def __init__(self, job: Callable, debounce_s: float = 0.03, name: str = "studykit-editor",
                 on_error: Callable | None = None) -> None:
        if not (isinstance(debounce_s, (int, float)) and math.isfinite(debounce_s) and debounce_s >= 0):
            raise ValueError(f"LatestWorker: debounce_s must be a number >= 0 (s), got {debounce_s!r}")
        self._job = job
        self._debounce = float(debounce_s)
        self._on_error = on_error
        self._cond = threading.Condition()
        self._pending: Any = None
        self._has_pending = False
        self._submitted_at = 0.0
        self._busy = False
        self._closed = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def submit(self, payload: Any) -> None:
        with self._cond:
            self._pending, self._has_pending = payload, True
            self._submitted_at = time.perf_counter()
            self._cond.notify_all()

    def superseded(self) -> bool:
        """True when a newer payload waits: the running job's result will not be wanted."""
        with self._cond:
            return self._has_pending or self._closed

    def idle(self) -> bool:
        with self._cond:
            return not self._has_pending and not self._busy

    def wait_idle(self, timeout: float) -> bool:
        """Block until nothing is pending or running; False on timeout."""
        deadline = time.perf_counter() + timeout
        with self._cond:
            while self._has_pending or self._busy:
                left = deadline - time.perf_counter()
                if left <= 0:
                    return False
                self._cond.wait(left)
            return True

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    def join(self, timeout: float | None = None) -> None:
        if self._thread is not threading.current_thread():
            self._thread.join(timeout)

    def _take(self):
        with self._cond:
            while True:
                if self._closed:
                    return False, None
                if not self._has_pending:
                    self._cond.wait()
                    continue
                left = self._submitted_at + self._debounce - time.perf_counter()
                if left > 0:
                    self._cond.wait(left)
                    continue
                payload = self._pending
                self._pending, self._has_pending, self._busy = None, False, True
                return True, payload

    def _run(self) -> None:
        while True:
            ok, payload = self._take()
            if not ok:
                return
            try:
                self._job(payload, self)
            except Exception as exc:  # a failing job must not kill the worker: report it
                if self._on_error is not None:
                    self._on_error(payload, exc)
            finally:
                with self._cond:
                    self._busy = False
                    self._cond.notify_all()
