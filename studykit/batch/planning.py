"""Plan jobs: many shots x methods through :func:`run`."""

from __future__ import annotations

import concurrent.futures as cf
import os
from collections.abc import Iterable, Sequence
from typing import Any

from ..errors import BatchError
from .cache import Cache
from .hashing import PLANNER_CODE
from .run import BatchResult, Job, run


def load_scene_ref(ref: str):
    """The scene ``ref`` names (:func:`studykit.scene.resolve`), built once per process: open3d
    scenes cannot be pickled, so every worker builds its own from the reference."""
    from .. import scene as scene_mod

    return scene_mod.resolve(ref)


def scene_inputs(ref: str | None) -> Any:
    """What identifies a scene for the cache (:func:`studykit.scene.ref_inputs`): its reference
    plus the bytes of its definition, so that editing a scene replans its shots."""
    from .. import scene as scene_mod

    return scene_mod.ref_inputs(ref)


def _plan(shot, method: str, options, scene: str | None, scene_aware: bool = False):
    """Worker side of a plan job: load the scene once per process, then plan (in the scene:
    clearance, occlusion, routed reference, when ``scene_aware``). The planner's
    :class:`~studykit.errors.StudykitWarning` s travel with the plan, in
    ``stats["warnings"]`` (each message once, in order): a worker's stderr reaches neither the
    caller nor a notebook's cell in order, and 240 plans printed them as a wall of text."""
    from .. import planner
    from ..errors import studykit_warnings

    kwargs: dict[str, Any] = {}
    if scene is not None and scene_aware:
        kwargs["scene"] = load_scene_ref(scene)
    elif scene is not None:
        kwargs["ray_cast"] = load_scene_ref(scene).center_ray_cast
    with studykit_warnings() as caught:
        traj = planner.plan(shot, method, options, **kwargs)
    return traj.replace(stats={**traj.stats, "warnings": list(dict.fromkeys(str(w.message) for w in caught))})


def plan_job(shot, method: str, options=None, scene: str | None = None, name: str | None = None, scene_aware: bool = False) -> Job:
    """A :class:`Job` planning ``shot`` with ``method`` (``options``: ``PlannerOptions`` or
    ``None``; ``scene``: a reference :func:`studykit.scene.load_scene` resolves in the worker,
    whose ``center_ray_cast`` the LOOK-AT baseline uses; with ``scene_aware`` the plan keeps
    clear of it, see :mod:`studykit.planner.scene_terms`). Named ``<shot_id>/<method>``."""
    from ..planner import methods
    from ..shot import Shot

    if not isinstance(shot, Shot):
        raise BatchError(f"plan_job: shot must be a studykit.Shot, got {type(shot).__name__}")
    if method not in methods():
        raise BatchError(f"plan_job: shot {shot.shot_id!r}: unknown method {method!r}; expected one of {list(methods())}")
    code = PLANNER_CODE + (("studykit.scene",) if scene is not None else ())
    return Job(
        name=name or f"{shot.shot_id}/{method}",
        func=_plan,
        kwargs={"shot": shot, "method": method, "options": options, "scene": scene, "scene_aware": bool(scene_aware)},
        inputs={"shot": shot, "method": method, "options": options, "scene": scene_inputs(scene), "scene_aware": bool(scene_aware)},
        code=code,
    )


def plan_jobs(shots: Iterable, methods: Sequence[str], options=None, scene: str | None = None, scene_aware: bool = False) -> list[Job]:
    """One :func:`plan_job` per (shot, method), shots outer, methods inner. ``scene`` may be a
    single reference or ``None`` to use each shot's own ``shot.scene``; ``scene_aware`` plans
    in that scene (shots without one are planned scene-free)."""
    jobs = []
    for shot in shots:
        ref = scene if scene is not None else (shot.scene if shot.scene not in (None, "", "none") else None)
        for method in methods:
            jobs.append(plan_job(shot, method, options, ref, scene_aware=scene_aware))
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
    scene_aware: bool = False,
) -> BatchResult:
    """Plan every shot with every method through :func:`run`; values are ``Trajectory`` objects
    keyed ``"<shot_id>/<method>"``. Shot ids must be unique. ``scene_aware``: plan in each
    shot's scene (clearance, routed reference, occlusion; :mod:`studykit.planner.scene_terms`)."""
    shots = list(shots)
    ids = [s.shot_id for s in shots]
    dupes = sorted({i for i in ids if ids.count(i) > 1})
    if dupes:
        raise BatchError(f"plan_all: shot ids must be unique; repeated: {dupes}")
    jobs = plan_jobs(shots, methods, options, scene, scene_aware=scene_aware)
    return run(jobs, executor, cache=cache, max_workers=max_workers, progress=progress, desc="planning", errors=errors)
