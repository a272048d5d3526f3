"""The study's steps as functions, so the notebooks stay short and readable.

Each notebook of ``notebooks/`` is one step of a study; the work of a step that is more than
a call into one library lives here: loading the study's shots, running target identification
over all of them, turning a batch of plans into the tidy plans table the clip selection reads,
writing and re-reading plan files, and computing metrics for every plan through the batch
layer. Files go under the study output folder in the layout the notebooks share::

    <out>/identified/   session files with the identified targets (notebook 2)
    <out>/plans/<shot_id>/<method>.csv|.json   every plan (notebook 3)
    <out>/clips/        rendered clips (notebook 4)
    <out>/survey/       media, study definition (notebook 5), responses (notebook 6)
    <out>/cache/        the batch cache

Plan files are written without the solver's timings (``*_time_s`` and ``*_cpu_s`` stats
other than ``end_time_s``), which go into the timings table instead: a rerun then gives
identical plan files.
"""

from __future__ import annotations

import dataclasses
import os
import warnings
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import IdentifyError, StudykitWarning, WorkflowError

__all__ = [
    "WorkflowError",
    "load_study",
    "load_scenes",
    "identify_all",
    "save_sessions",
    "plans_table",
    "failed_plans",
    "plan_warnings",
    "representative_shot",
    "save_plans",
    "load_plans",
    "without_timings",
    "timings_table",
    "metrics_table",
    "scene_metrics_table",
    "method_summary",
    "render_clips",
    "render_survey_items",
]



# --------------------------------------------------------------------------- shots


def load_study(folder: str | os.PathLike, max_shots: int | None = None, pattern: str = "*.session.json"):
    """The session files in ``folder`` as one table (:func:`studykit.io.load_sessions`), one
    row per shot sorted by shot id; only the first ``max_shots`` when given (the small
    parameter set of the tests)."""
    from .. import io

    table = io.load_sessions(folder, pattern=pattern).sort_values("shot_id", kind="stable").reset_index(drop=True)
    if max_shots is not None:
        if max_shots < 1:
            raise WorkflowError(f"max_shots must be >= 1 or None, got {max_shots}")
        table = table.head(max_shots).reset_index(drop=True)
    return table


def load_scenes(names: Iterable[str]) -> dict[str, Any]:
    """``{name: Scene}`` for the example scenes or scene files ``names``."""
    from ..batch import load_scene_ref

    return {name: load_scene_ref(name) for name in dict.fromkeys(names)}


def _identify_one(shot, scene, options: Mapping[str, Any]):
    """``(shot with targets, per-keyframe report)`` of one shot (see :func:`identify_all`)."""
    from .. import identify

    result = identify.identify(shot, scene, **options)
    rep = result.report()
    rep.insert(0, "shot_id", shot.shot_id)
    truth = shot.metadata.get("truth_object_ids")
    if isinstance(truth, list) and len(truth) == len(rep):
        rep["true_object_id"] = truth
        rep["correct"] = rep["object_id"] == rep["true_object_id"]
    return result.shot, rep


def _identify_job(shot, scene: str, options: Mapping[str, Any]):
    """Worker side of :func:`identify_all` with an executor: the scene loaded once per process."""
    from ..batch import load_scene_ref

    return _identify_one(shot, load_scene_ref(scene), options)


def identify_all(table, scenes: Mapping[str, Any], *, progress: bool = True, executor=None, cache=None, **options):
    """Run target identification (:func:`studykit.identify.identify`, with ``options``) on
    every shot of ``table`` with its keyframes' target boxes.

    Returns ``(identified, report)``: a copy of ``table`` whose ``shot`` column holds the
    shots with targets (and ``has_targets`` updated), and the per-keyframe report of every
    shot (:meth:`Identification.report` plus ``shot_id``; with the true object id where the
    shot's metadata has one, and whether the assignment was right). A shot that cannot be
    identified raises :class:`~studykit.errors.IdentifyError` naming its keyframe.

    With an ``executor`` (or a ``cache``) the shots go through the batch layer, one job per
    shot: spread over the executor's workers, which load each scene (named by ``table``'s
    ``scene`` column) once, and kept in the cache; the results are the same.
    """
    import pandas as pd
    from tqdm.auto import tqdm

    rows = list(table.itertuples())
    if executor is None and cache is None:
        done = [_identify_one(row.shot, scenes[row.scene], options)
                for row in tqdm(rows, desc="identifying targets", unit="shot", disable=not progress)]
    else:
        from .. import batch

        jobs = [batch.Job(name=row.shot_id, func=_identify_job,
                          kwargs={"shot": row.shot, "scene": row.scene, "options": dict(options)},
                          inputs={"shot": row.shot, "scene": batch.scene_inputs(row.scene), "options": dict(options)},
                          code=("studykit.identify", "studykit.scene", "studykit.shot", "studykit.geometry"))
                for row in rows]
        result = batch.run(jobs, executor, cache=cache, progress=progress, desc="identifying targets", errors="collect")
        failed = [r for r in result.results.values() if not r.ok]
        if failed:  # the first shot's error, as the serial loop raises it
            raise IdentifyError(f"identify_all: shot {failed[0].name}: {failed[0].error}")
        values = result.values()
        done = [values[job.name] for job in jobs]
    out = table.copy()
    out["shot"] = [shot for shot, _ in done]
    out["has_targets"] = [shot.has_targets for shot, _ in done]
    return out, pd.concat([rep for _, rep in done], ignore_index=True)


def save_sessions(table, folder: str | os.PathLike, *, tool: str = "studykit.pipeline.workflow") -> list[Path]:
    """Write the shots of ``table`` as session files into ``folder``, one per participant
    and scene (``<participant>_<scene>.session.json``); returns the paths."""
    from .. import io

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for (participant, scene), group in table.groupby(["participant", "scene"], sort=True):
        expertise = group["expertise"].iloc[0]
        session = io.Session(participant=participant, expertise=expertise, scene=scene,
                             shots=tuple(group["shot"]), tool=tool)
        path = folder / f"{participant}_{scene}.session.json"
        io.save_session(session, path)
        paths.append(path)
    return paths


# --------------------------------------------------------------------------- plans


def plans_table(result, table):
    """The tidy plans table of a planning batch (:func:`studykit.batch.plan_all`): one row
    per successful plan with ``shot_id, participant, expertise, scene, method, trajectory``
    (the columns :func:`studykit.study.select_clips` reads), in shot then method order."""
    import pandas as pd

    info = table.set_index("shot_id")
    rows = []
    for name, job in result.succeeded.items():
        shot_id, _, method = name.rpartition("/")
        if shot_id not in info.index:
            raise WorkflowError(f"plans_table: plan {name!r} belongs to no shot of the table")
        r = info.loc[shot_id]
        rows.append({"shot_id": shot_id, "participant": r["participant"], "expertise": r["expertise"],
                     "scene": r["scene"], "method": method, "trajectory": job.value})
    return pd.DataFrame(rows, columns=["shot_id", "participant", "expertise", "scene", "method", "trajectory"])


def failed_plans(result):
    """The plans of a planning batch that failed: ``shot_id, method, reason`` with the full
    error message (the solver's status, the violated check), one row per failed plan."""
    import pandas as pd

    rows = []
    for name, r in result.results.items():
        if not r.ok:
            shot_id, _, method = name.rpartition("/")
            rows.append({"shot_id": shot_id, "method": method, "reason": str(r.error or "unknown error")})
    return pd.DataFrame(rows, columns=["shot_id", "method", "reason"])


def plan_warnings(result):
    """The planner's warnings of a planning batch (``stats["warnings"]`` of each plan, see
    :func:`studykit.batch.plan_all`): ``shot_id, method, warning``, one row per plan and
    message — a keyframe too close to a tall target, a target cropped between stages."""
    import pandas as pd

    rows = []
    for name, job in result.succeeded.items():
        shot_id, _, method = name.rpartition("/")
        for text in (getattr(job.value, "stats", None) or {}).get("warnings") or ():
            rows.append({"shot_id": shot_id, "method": method, "warning": text})
    return pd.DataFrame(rows, columns=["shot_id", "method", "warning"])


def representative_shot(plans, methods: Sequence[str], *, reference: str = "ours", baseline: str = "ang") -> tuple[str, float, int]:
    """The shot the Fig. 6 comparison shows, by a stated rule: among the shots that every
    method of ``methods`` solved, the one whose ``baseline`` plan differs most from its
    ``reference`` plan (:func:`studykit.metrics.discrepancy`, paper §8.1) — where the methods
    visibly disagree. Ties go to the smaller shot id. Returns ``(shot_id, discrepancy,
    number of fully solved shots)``; raises :class:`WorkflowError` when no shot has every plan.
    """
    from ..metrics import discrepancy

    wanted = set(methods) | {reference, baseline}
    best = None
    complete = 0
    for shot_id, group in plans.groupby("shot_id", sort=True):
        by_method = dict(zip(group["method"], group["trajectory"]))
        if not wanted <= set(by_method):
            continue
        complete += 1
        d = discrepancy(by_method[reference], by_method[baseline])
        if best is None or d > best[1]:
            best = (shot_id, d)
    if best is None:
        raise WorkflowError(f"representative_shot: no shot has a plan for every method of {sorted(wanted)}")
    return best[0], float(best[1]), complete


def _is_wall_clock(key: str) -> bool:
    """Solver stats that measure the computer, not the trajectory (wall-clock and CPU
    seconds): they differ on every run."""
    return key != "end_time_s" and key.endswith(("_time_s", "_cpu_s", "_wall_s"))


def without_timings(traj):
    """``traj`` with the solver's wall-clock and CPU timings removed from its stats."""
    return traj.replace(stats={k: v for k, v in traj.stats.items() if not _is_wall_clock(k)})


def timings_table(plans):
    """Solver wall-clock and CPU times per plan (the numbers that differ between runs)."""
    import pandas as pd

    rows = []
    for r in plans.itertuples():
        row = {"shot_id": r.shot_id, "method": r.method}
        row.update({k: v for k, v in r.trajectory.stats.items() if _is_wall_clock(k)})
        row["iterations"] = r.trajectory.stats.get("iterations")
        rows.append(row)
    return pd.DataFrame(rows)


def save_plans(plans, folder: str | os.PathLike, options=None) -> list[Path]:
    """Write every plan as ``<folder>/<shot_id>/<method>.csv`` + ``.json``
    (:func:`studykit.io.save_trajectory`, without wall-clock timings); ``options``
    (``PlannerOptions``) are recorded in each sidecar. Returns the CSV paths."""
    from .. import io

    folder = Path(folder)
    opts = dataclasses.asdict(options) if options is not None else None
    paths = []
    for r in plans.itertuples():
        (folder / r.shot_id).mkdir(parents=True, exist_ok=True)
        csv_path, _ = io.save_trajectory(without_timings(r.trajectory), folder / r.shot_id / r.method, options=opts)
        paths.append(csv_path)
    return paths


def load_plans(folder: str | os.PathLike, table=None):
    """The plans table back from :func:`save_plans`' folder (participant, expertise and scene
    from ``table`` when given, else from each plan's shot)."""
    import pandas as pd

    from .. import io

    folder = Path(folder)
    files = sorted(folder.glob("*/*.csv"))
    if not files:
        raise WorkflowError(f"{folder}: no plan files (<shot_id>/<method>.csv); run the planning notebook first")
    info = table.set_index("shot_id") if table is not None else None
    rows = []
    for path in files:
        traj = io.load_trajectory(path)
        shot = traj.shot
        if shot is None:
            raise WorkflowError(f"{path}: the plan's sidecar holds no shot; it cannot be selected or rendered")
        row = {"shot_id": shot.shot_id, "participant": shot.participant, "expertise": None, "scene": shot.scene,
               "method": traj.method, "trajectory": traj}
        if info is not None and shot.shot_id in info.index:
            row["expertise"] = info.loc[shot.shot_id, "expertise"]
        rows.append(row)
    return pd.DataFrame(rows).sort_values(["shot_id", "method"], kind="stable").reset_index(drop=True)


def metrics_table(plans, fps: float = 30.0, *, executor=None, cache=None, max_workers: int | None = None,
                  progress: bool = True):
    """:func:`studykit.metrics.summary` of every plan (through the batch layer), without the
    wall-clock columns; one row per plan with shot_id, participant, expertise, method, ..."""
    import pandas as pd

    from .. import batch

    trajs = {f"{r.shot_id}/{r.method}": r.trajectory for r in plans.itertuples()}
    result = batch.run(batch.summary_jobs(trajs, fps), executor, cache=cache, max_workers=max_workers,
                       progress=progress, desc="metrics")
    rows = []
    for r, (name, value) in zip(plans.itertuples(), result.values().items()):
        row = {"participant": r.participant, "expertise": r.expertise}
        row.update({k: v for k, v in value.items() if not _is_wall_clock(k)})
        rows.append(row)
    frame = pd.DataFrame(rows)
    first = ["shot_id", "participant", "expertise", "method"]
    return frame[first + [c for c in frame.columns if c not in first]]


def _scene_summary_job(traj, scene: str, fps: float) -> dict[str, Any]:
    """Worker side of :func:`scene_metrics_table`: the scene loaded once per process."""
    from ..batch import load_scene_ref
    from ..metrics.scene import scene_summary

    return scene_summary(traj, load_scene_ref(scene), fps)


def scene_metrics_table(plannings: Mapping[str, Any], fps: float = 30.0, *, executor=None, cache=None,
                        max_workers: int | None = None, progress: bool = True):
    """:func:`studykit.metrics.scene.scene_summary` (clearance, occlusion) of every plan of
    every plans table in ``plannings`` (``{planning name: plans table}``, e.g. scene-free and
    scene-aware), through the batch layer: the plans spread over the executor's workers, each
    loading a scene once, and the cache keeps the numbers of a plan measured before. One row
    per plan with ``shot_id, method, planning`` and the summary's columns, in the order of
    ``plannings`` then of each table's rows."""
    import pandas as pd

    from .. import batch

    jobs, keys = [], []
    for planning, frame in plannings.items():
        for r in frame.itertuples():
            name = f"{planning}/{r.shot_id}/{r.method}"
            jobs.append(batch.Job(
                name=name, func=_scene_summary_job,
                kwargs={"traj": r.trajectory, "scene": r.scene, "fps": float(fps)},
                inputs={"traj": batch.trajectory_inputs(r.trajectory), "scene": batch.scene_inputs(r.scene),
                        "fps": float(fps)},
                code=("studykit.metrics", "studykit.scene", "studykit.framing") + batch.PLANNER_CODE,
            ))
            keys.append({"shot_id": r.shot_id, "method": r.method, "planning": planning})
    if not jobs:
        return pd.DataFrame(columns=["shot_id", "method", "planning"])
    result = batch.run(jobs, executor, cache=cache, max_workers=max_workers, progress=progress, desc="scene metrics")
    values = result.values()
    return pd.DataFrame([{**key, **values[job.name]} for key, job in zip(keys, jobs)])


def method_summary(metrics):
    """Per method over all shots: plans, median and p95 framing error, median intent error,
    share of plans with the target fully visible in every frame, median jerk costs and the
    worst limit violation."""
    import pandas as pd

    rows = []
    for method, g in metrics.groupby("method", sort=False):
        row = {"method": method, "plans": len(g)}
        if "framing_median_deg" in g:
            row.update(
                framing_median_deg=float(np.nanmedian(g["framing_median_deg"])),
                framing_p95_deg=float(np.nanpercentile(g["framing_p95_deg"], 95)),
                framing_max_deg=float(np.nanmax(g["framing_max_deg"])),
                always_visible_share=float(np.mean(g["visible_share"] >= 1.0)),
                visible_frames_share=float(np.mean(g["visible_share"])),
            )
        if "intent_median_deg" in g:
            row["intent_median_deg"] = float(np.nanmedian(g["intent_median_deg"]))
        row.update(jerk_linear_median=float(np.median(g["jerk_linear"])),
                   jerk_angular_median=float(np.median(g["jerk_angular"])),
                   worst_violation=float(np.max(g["worst_violation"])))
        rows.append(row)
    return pd.DataFrame(rows)


# --------------------------------------------------------------------------- rendering


def render_clips(plans, folder: str | os.PathLike, *, resolution=(1280, 720), fps: float = 30.0,
                 overlays: Sequence[str] = ("label",), suffix: str = "", antialias: int | str = "adaptive",
                 executor=None, cache=None, max_workers: int | None = None, progress: bool = True):
    """Render every plan of ``plans`` to ``<folder>/<shot_id>/<method><suffix>.mp4`` through
    the batch layer (one clip per worker process; each clip renders in its worker). Study
    quality by default: 1280x720, adaptive edge anti-aliasing. Returns the table of plans with
    a ``clip`` column."""
    from .. import batch

    folder = Path(folder)
    jobs = []
    for r in plans.itertuples():
        path = folder / r.shot_id / f"{r.method}{suffix}.mp4"
        path.parent.mkdir(parents=True, exist_ok=True)
        jobs.append(batch.render_job(r.trajectory, r.scene, path, resolution=resolution, fps=fps,
                                     overlays=overlays, antialias=antialias, name=f"{r.shot_id}/{r.method}{suffix}"))
    result = batch.run(jobs, executor, cache=cache, max_workers=max_workers, progress=progress, desc="rendering clips")
    out = plans.drop(columns=["trajectory"]).copy()
    out["clip"] = [Path(v) for v in result.values().values()]
    return out


def _render_items_job(selection, plans, scene: str, out_folder: str, options: dict) -> list[dict]:
    from .. import study
    from ..batch import load_scene_ref

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StudykitWarning)
        table = study.render_items(selection, plans, load_scene_ref(scene), out_folder, progress=False, **options)
    return table.to_dict("records")


def render_survey_items(selection, plans, media_folder: str | os.PathLike, *, executor=None,
                        max_workers: int | None = None, progress: bool = True, **options):
    """:func:`studykit.study.render_items` for every selected comparison, one batch job per
    selected shot (so shots render in parallel, and a shot selected for both baselines renders
    its ``ours`` clips once). ``options`` go to ``render_items`` (``fps``, ``resolution``,
    ...). Not cached by the batch layer: ``render_items`` itself keeps the files of an earlier
    run of the same comparison. Returns its table of files, in selection order."""
    import pandas as pd

    from .. import batch

    media = str(Path(media_folder).resolve())
    Path(media).mkdir(parents=True, exist_ok=True)
    scene_of = dict(zip(plans["shot_id"], plans["scene"]))
    missing = sorted(set(selection["shot_id"]) - set(scene_of))
    if missing:
        raise WorkflowError(f"render_survey_items: selected shots {missing} have no plans")
    jobs = []
    for shot_id, rows in selection.groupby("shot_id", sort=False):
        mine = plans[plans["shot_id"] == shot_id][["shot_id", "participant", "method", "trajectory"]].reset_index(drop=True)
        rows = rows.reset_index(drop=True)
        jobs.append(batch.Job(
            name=shot_id,
            func=_render_items_job,
            kwargs={"selection": rows, "plans": mine, "scene": scene_of[shot_id], "out_folder": media, "options": dict(options)},
            inputs={"selection": rows.to_dict("records"),
                    "plans": [{"method": m, "traj": batch.trajectory_inputs(t)} for m, t in zip(mine["method"], mine["trajectory"])],
                    "scene": batch.scene_inputs(scene_of[shot_id]), "out_folder": media, "options": options},
            code=batch.RENDER_CODE + ("studykit.study",),
        ))
    cpu_before = _cpu_seconds()
    result = batch.run(jobs, executor, cache=False, max_workers=max_workers, progress=progress,
                       desc=f"rendering survey items ({len(jobs)} shots)")
    cpu_here = _cpu_seconds() - cpu_before
    files = pd.DataFrame([rec for records in result.values().values() for rec in records])
    order = {item: i for i, item in enumerate(_item_ids(selection))}
    files = files.sort_values("item", key=lambda s: s.map(order), kind="stable").reset_index(drop=True)
    jobs_table = result.table()
    # what the rendering cost, for scaling it to another resolution (the report's note): the
    # CPU of this process and of its frame workers when the jobs ran here, else the workers' own
    in_process = isinstance(executor, batch.SerialExecutor) or (executor is None and max_workers == 1)
    cpu = cpu_here if in_process else float(jobs_table["cpu_seconds"].fillna(0).sum())
    files.attrs["render"] = {"cpu_s": float(cpu), "wall_s": float(result.wall_s), "jobs": len(jobs)}
    return files


def _cpu_seconds() -> float:
    """CPU seconds of this process, its finished children and its live child processes (the
    renderer's frame workers)."""
    import psutil

    me = psutil.Process()
    t = me.cpu_times()
    total = t.user + t.system + t.children_user + t.children_system
    for child in me.children(recursive=True):
        try:
            c = child.cpu_times()
        except psutil.Error:  # ended meanwhile: counted in children_* once reaped
            continue
        total += c.user + c.system
    return float(total)


def _item_ids(selection) -> list[str]:
    from ..study.definition import item_id_for

    return [item_id_for(b, r) for b, r in zip(selection["baseline"], selection["rank"])]
