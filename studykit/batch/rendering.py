"""Metric and render jobs: summaries and clips of planned trajectories through :func:`run`."""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..errors import BatchError
from .hashing import PLANNER_CODE
from .planning import load_scene_ref, scene_inputs
from .run import Job

#: Modules whose code determines a rendered clip.
RENDER_CODE = ("studykit.render", "studykit.scene", "studykit.shot", "studykit.geometry", "studykit.model")
#: Overlays a render job can draw, by name (closures cannot travel to other processes).
OVERLAYS = ("thirds", "box", "intent", "label")


def _summary(traj, fps: float) -> dict[str, Any]:
    from .. import metrics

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
    from .. import render

    unknown = [n for n in names if n not in OVERLAYS]
    if unknown:
        raise BatchError(f"render job: unknown overlays {unknown}; expected some of {list(OVERLAYS)}")
    build = {"thirds": render.thirds_grid, "box": render.target_box, "intent": render.intended_cross, "label": render.method_label}
    return [build[n]() for n in names]


def _render(traj, scene: str, path: str, resolution: tuple[int, int], fps: float, overlays: tuple[str, ...], shadows: bool,
            antialias: int | str = 1) -> str:
    """Worker side of a render job: the clip at ``path`` (returns the path)."""
    from .. import render

    # In a worker process of the batch's executor the clips are already spread over the cores:
    # one frame process per clip there (a frame pool inside a pool worker oversubscribed the
    # cores and kept the worker from shutting down). In-process, the clip's frames use every
    # core. Frames are the same bit for bit either way.
    in_pool_worker = multiprocessing.parent_process() is not None
    render.render_video(
        load_scene_ref(scene), traj, path, fps=fps, resolution=tuple(resolution),
        overlays=_overlay_objects(overlays), shadows=shadows, antialias=antialias, progress=False,
        workers=1 if in_pool_worker else None,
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
    antialias: int | str = 1,
    name: str | None = None,
) -> Job:
    """A :class:`Job` rendering ``traj`` in ``scene`` (a reference as in :func:`plan_job`) to the
    MP4 ``path``, with named ``overlays`` (:data:`OVERLAYS`) and ``antialias`` (1..4 rays per
    pixel side, or ``"adaptive"`` edge supersampling). Cached by the trajectory, the scene's
    definition, the render settings and the renderer's code version: a re-run with the same
    inputs skips the render while the file exists."""
    overlays = tuple(overlays)
    _overlay_objects(overlays)  # fail early, in the caller, on a misspelt overlay
    path = str(Path(path).resolve())
    return Job(
        name=name or Path(path).stem,
        func=_render,
        kwargs={"traj": traj, "scene": scene, "path": path, "resolution": tuple(resolution), "fps": float(fps),
                "overlays": overlays, "shadows": bool(shadows), "antialias": antialias},
        inputs={"traj": trajectory_inputs(traj), "scene": scene_inputs(scene), "path": path,
                "resolution": list(resolution), "fps": float(fps), "overlays": list(overlays), "shadows": bool(shadows),
                "antialias": antialias},
        code=RENDER_CODE,
        outputs=(path,),
    )
