"""Scene-aware planning benchmark (issue 12): ``python -m benchmarks planner_scene
[--example-shots 60] [--scene-shots 12] [--methods ours,ours-cf,ang,lookat] [--workers 1]``.

Shots: the example study's simulated shots with their true targets
(:func:`benchmarks.batch.load_example_shots`) and the scene benchmark shots of
``data/benchmarks-scene`` (:mod:`studykit.datasets.scene_shots`: straight references through
buildings, targets occluded from part of the straight path), each in its example scene.
Every method is planned scene-free and scene-aware (``plan(..., scene=...)``) with the default
options (N = 100) and measured independently at 30 fps with open3d's exact distances
(:mod:`studykit.metrics.scene`): minimum clearance, occluded share (reported over the shots
whose keyframe views are unoccluded), framing error at the keyframes, fully-in-frame share,
solve time, the fully-in-frame share the planner itself checks (``planned_visible_share``: the
targets that do not fit shrunk to what fits). The occluded share is also reported apart for
the frames between keyframes on one target and those of a target switch (see
:func:`_occlusion_split`); a shot refused with a ``ShotError`` (a keyframe too close to the
scene) is planned again with the error's remedy, ``push_out_keyframes``, and counted apart
(``success_rate_with_push_out``). Writes ``reports/bench/planner_scene.csv`` (one row per method and mode) and
``reports/bench/planner_scene_shots.csv`` (one row per shot, method and mode), rewritten
after every shot, so an interrupted run keeps what it measured.
"""

from __future__ import annotations

import argparse
import os
import time
import warnings

import numpy as np
import pandas as pd

from . import write_csv

__all__ = ["main", "measure_shot", "summarise"]

_METHODS = ("ours", "ours-cf", "ang", "lookat")


def _keyframe_framing(traj, fe) -> np.ndarray:
    """Framing error (deg) at the frames closest to each keyframe's progress."""
    from studykit.metrics import keyframe_knots

    smp = traj.resample(30.0)
    knots = keyframe_knots(traj)
    idx = [int(np.argmin(np.abs(smp.theta - k))) for k in knots]
    return fe.angle_deg[idx]


def _occlusion_split(traj, scene) -> dict:
    """Occluded share of the frames between keyframes that frame the same target and of those
    between keyframes that switch targets (NaN where a shot has none). In a switch the target
    the metric tests is the interpolation of two objects' cylinders — a cylinder between them,
    partly inside buildings or under the ground when they stand apart — so the two shares are
    reported apart: the first is a real object hidden, the second mostly is not."""
    from studykit.metrics import keyframe_knots
    from studykit.metrics import scene as ms

    occ = ms.occlusion(traj, scene)
    smp = traj.resample(30.0)
    knots = keyframe_knots(traj)
    seg = np.clip(np.searchsorted(knots, smp.theta, side="right") - 1, 0, len(knots) - 2)
    kfs = traj.shot.keyframes
    same = np.array([np.allclose(kfs[j].target.vector, kfs[j + 1].target.vector) for j in range(len(kfs) - 1)])[seg]
    share = lambda m: float(np.mean(occ.occluded[m])) if m.any() else np.nan  # noqa: E731
    return {"same_target_frames": int(same.sum()), "switch_frames": int((~same).sum()),
            "occluded_share_same_target": share(same), "occluded_share_switch": share(~same)}


def _visible_where_fits(traj) -> tuple[float, float]:
    """``(share of dense samples from which the whole target fits the image at some gimbal
    pitch, share of those with it fully in frame)`` — the issue's "fully in frame where it
    fits", read per sample from where the camera is (4 samples per stage; NaN when it fits
    nowhere). A keyframe placed so close to a tall target that it cannot fit makes its
    neighbourhood count as "does not fit" rather than as a crop."""
    from studykit.framing import reference
    from studykit.planner import checks

    shot = traj.shot
    seen = checks.dense_visibility(traj, reference.target_spline(shot, knots=traj.stats.get("keyframe_theta")), 4)
    pitch = (shot.limits.gimbal_pitch_min, shot.limits.gimbal_pitch_max)
    fits = np.array([checks.fit_scale(p, t, shot.fov_y, shot.aspect, 0.0, pitch)[0] >= 1.0
                     for p, t in zip(seen["positions"], seen["targets"])])
    return float(fits.mean()), (float(seen["inside"][fits].mean()) if fits.any() else float("nan"))


def measure_shot(args) -> list[dict]:
    """All methods, scene-free and scene-aware, on one shot: rows of measurements."""
    shot, scene_name, methods = args
    from studykit import metrics
    from studykit import scene as scene_mod
    from studykit.errors import ShotError, StudykitError, StudykitWarning
    from studykit.metrics import scene as ms
    from studykit.planner import PlannerOptions, plan

    scene = scene_mod.example(scene_name)
    options = PlannerOptions()
    kf_hidden = ms.keyframe_occlusion(shot, scene)
    rows = []
    for method in methods:
        for mode in ("free", "scene"):
            row = {"shot_id": shot.shot_id, "scene": scene_name, "kind": shot.metadata.get("kind", "example-study"),
                   "method": method, "mode": mode, "keyframes_unoccluded": bool(np.all(kf_hidden <= ms.OCCLUDED_THRESHOLD))}
            start, cpu = time.perf_counter(), time.process_time()
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", StudykitWarning)
                    traj = plan(shot, method, options, scene=scene if mode == "scene" else None)
            except StudykitError as exc:
                row.update(success=False, error=f"{type(exc).__name__}: {exc}"[:300], plan_wall_s=time.perf_counter() - start,
                           planned_after_push_out=False)
                if isinstance(exc, ShotError) and mode == "scene":
                    # a keyframe too close to the scene: the error's own remedy, as a user would
                    # take it (pushed out with a warning) — recorded apart, not as a success
                    try:
                        with warnings.catch_warnings():
                            warnings.simplefilter("ignore", StudykitWarning)
                            plan(shot, method, options.replace(push_out_keyframes=True), scene=scene)
                    except StudykitError:
                        pass
                    else:
                        row["planned_after_push_out"] = True
                rows.append(row)
                continue
            row.update(success=True, error="", planned_after_push_out=True, plan_wall_s=time.perf_counter() - start, plan_cpu_s=time.process_time() - cpu,
                       planned_visible_share=traj.stats.get("planned_visible_share", np.nan), end_time_s=traj.end_time,
                       solve_time_s=traj.stats["solve_time_s"], solve_cpu_s=traj.stats["solve_cpu_s"],
                       build_time_s=traj.stats.get("build_time_s", 0.0), iterations=traj.stats.get("iterations"),
                       via_segments=len(traj.stats.get("scene_via_points") or {}), scene_remedy=traj.stats.get("scene_remedy"),
                       scene_resolves=traj.stats.get("scene_resolves", 0), dense_remedy=bool(traj.stats.get("dense_remedy")))
            # what plan() spent outside the solver and the build: keyframe checks, the route,
            # the scene's corridors and sight planes, the exact checks after the solves
            row["prep_s"] = row["plan_wall_s"] - row["solve_time_s"] - row["build_time_s"]
            if os.environ.get("STUDYKIT_BENCH_TRAJ_DIR"):
                import pickle

                folder = os.path.join(os.environ["STUDYKIT_BENCH_TRAJ_DIR"], shot.shot_id)
                os.makedirs(folder, exist_ok=True)
                with open(os.path.join(folder, f"{method}-{mode}.pkl"), "wb") as fh:
                    pickle.dump(traj, fh)
            fe = metrics.framing_error(traj, 30.0)
            vis = metrics.visibility(traj, 30.0)
            kf = _keyframe_framing(traj, fe)
            sc = ms.scene_summary(traj, scene, 30.0, fully_visible=vis.fully_visible)
            row.update(framing_kf_median_deg=float(np.median(kf)), framing_kf_max_deg=float(np.max(kf)),
                       framing_median_deg=fe.median_deg, visible_share=vis.share, **{k: v for k, v in sc.items() if k != "keyframes_unoccluded"},
                       **_occlusion_split(traj, scene))
            if method == "ours":  # the framing target of the issue is ours' (0.5 s per plan)
                row["fits_share"], row["visible_where_fits_share"] = _visible_where_fits(traj)
            rows.append(row)
    return rows


def _pct_full(ok: pd.DataFrame) -> float:
    """% of the plans that recorded ``planned_visible_share`` (the methods that fit targets)
    with the target fully in frame at every dense sample; NaN when none recorded it."""
    v = ok["planned_visible_share"].dropna() if "planned_visible_share" in ok else pd.Series(dtype=float)
    return 100 * float((v >= 1.0).mean()) if len(v) else np.nan


def summarise(detail: pd.DataFrame, clearance_m: float = 4.0) -> pd.DataFrame:
    """One row per method and mode (see the module docstring)."""
    detail = detail.copy()
    detail["set"] = np.where(detail["kind"] == "example-study", "example-study", "scene-shots")
    both = detail.assign(set="all")
    out = []
    for (shot_set, method, mode), g in pd.concat([both, detail]).groupby(["set", "method", "mode"], sort=False):
        ok = g[g["success"]]
        unocc = ok[ok["keyframes_unoccluded"]]
        kf_errors = ok["framing_kf_median_deg"].to_numpy() if len(ok) else np.array([np.nan])
        out.append({
            "set": shot_set, "method": method, "mode": mode, "shots": len(g), "success_rate": float(g["success"].mean()),
            # planned as given, or after pushing a too-close keyframe out as the ShotError says
            "success_rate_with_push_out": float(g["planned_after_push_out"].astype(bool).mean()) if "planned_after_push_out" in g else np.nan,
            "shots_below_clearance": int((ok["min_clearance_m"] < clearance_m - 0.02).sum()) if len(ok) else 0,
            "min_clearance_m": float(ok["min_clearance_m"].min()) if len(ok) else np.nan,
            "occluded_pct_unoccluded_keyframes": 100 * float(unocc["occluded_share"].mean()) if len(unocc) else np.nan,
            "shots_unoccluded_keyframes": len(unocc),
            # the same, apart: frames between keyframes on one target / switching targets
            "occluded_pct_unoccluded_keyframes_same_target": 100 * float(unocc["occluded_share_same_target"].mean()) if len(unocc) else np.nan,
            "occluded_pct_unoccluded_keyframes_switch": 100 * float(unocc["occluded_share_switch"].mean()) if len(unocc) else np.nan,
            "occluded_pct_all": 100 * float(ok["occluded_share"].mean()) if len(ok) else np.nan,
            "framing_kf_median_deg": float(np.nanmedian(kf_errors)),
            "framing_kf_p95_deg": float(np.nanpercentile(kf_errors, 95)),
            "visible_pct": 100 * float(ok["visible_share"].mean()) if len(ok) else np.nan,
            # plans fully in frame at every dense sample where the (fitted) target fits
            "fully_in_frame_where_fits_pct": _pct_full(ok),
            # per sample: fully in frame where the whole target fits from the camera's position
            "visible_where_fits_pct": 100 * float(ok["visible_where_fits_share"].mean()) if "visible_where_fits_share" in ok and ok["visible_where_fits_share"].notna().any() else np.nan,
            "plans_fully_visible_where_fits_pct": 100 * float((ok["visible_where_fits_share"].dropna() >= 1.0).mean()) if "visible_where_fits_share" in ok and ok["visible_where_fits_share"].notna().any() else np.nan,
            "visible_unoccluded_pct": 100 * float(ok["visible_unoccluded_share"].mean()) if len(ok) else np.nan,
            "solve_median_s": float(ok["solve_time_s"].median()) if len(ok) else np.nan,
            "solve_cpu_median_s": float(ok["solve_cpu_s"].median()) if len(ok) else np.nan,
            "build_median_s": float(ok["build_time_s"].median()) if len(ok) else np.nan,
            "plan_wall_median_s": float(ok["plan_wall_s"].median()) if len(ok) else np.nan,
            "prep_median_s": float(ok["prep_s"].median()) if len(ok) else np.nan,
            "builds": int((ok["build_time_s"] > 0).sum()) if len(ok) else 0,
            "resolves_mean": float(ok["scene_resolves"].mean()) if len(ok) and "scene_resolves" in ok else np.nan,
            "iterations_median": float(ok["iterations"].median()) if len(ok) else np.nan,
        })
    table = pd.DataFrame(out)
    # the scene-aware / scene-free solve-time ratio on the shots both planned, per method
    ratios = []
    for _, r in table.iterrows():
        g = detail[(detail["method"] == r["method"]) & detail["success"] & ((detail["set"] == r["set"]) | (r["set"] == "all"))]
        both = g.pivot_table(index="shot_id", columns="mode", values="solve_time_s")
        ratios.append(float((both["scene"] / both["free"]).median()) if {"scene", "free"} <= set(both.columns) and len(both.dropna()) else np.nan)
    table["scene_free_solve_ratio_median"] = ratios
    cpu = []
    for _, r in table.iterrows():
        g = detail[(detail["method"] == r["method"]) & detail["success"] & ((detail["set"] == r["set"]) | (r["set"] == "all"))]
        both = g.pivot_table(index="shot_id", columns="mode", values="solve_cpu_s")
        cpu.append(float((both["scene"] / both["free"]).median()) if {"scene", "free"} <= set(both.columns) and len(both.dropna()) else np.nan)
    table["scene_free_cpu_ratio_median"] = cpu
    # the shot's duration, scene-aware / scene-free (a detour round an obstacle or a shadow
    # lengthens it): the median and how many shots took 30 % longer or more
    med, longer = [], []
    for _, r in table.iterrows():
        g = detail[(detail["method"] == r["method"]) & detail["success"] & ((detail["set"] == r["set"]) | (r["set"] == "all"))]
        both = g.pivot_table(index="shot_id", columns="mode", values="end_time_s") if "end_time_s" in g else pd.DataFrame()
        ratio = (both["scene"] / both["free"]).dropna() if {"scene", "free"} <= set(both.columns) else pd.Series(dtype=float)
        med.append(float(ratio.median()) if len(ratio) else np.nan)
        longer.append(int((ratio >= 1.3).sum()))
    table["end_time_ratio_median"] = med
    table["shots_end_time_30pct_longer"] = longer
    return table


def main(argv: list[str] | None = None) -> pd.DataFrame:
    parser = argparse.ArgumentParser(prog="python -m benchmarks planner_scene")
    parser.add_argument("--example-shots", type=int, default=60)
    parser.add_argument("--scene-shots", type=int, default=12)
    parser.add_argument("--methods", default=",".join(_METHODS))
    parser.add_argument("--workers", type=int, default=1)
    args, _ = parser.parse_known_args(argv)
    from studykit.datasets import scene_shots

    from .batch import load_example_shots

    methods = tuple(m for m in args.methods.split(",") if m)
    scene_tasks = [(s, s.scene, methods) for s in scene_shots.load()[: args.scene_shots]]
    example_tasks = [(s, s.scene, methods) for s in load_example_shots(args.example_shots)] if args.example_shots > 0 else []
    # interleaved, so that an interrupted run has measured both sets
    tasks = [t for pair in zip(scene_tasks, example_tasks) for t in pair]
    tasks += scene_tasks[len(example_tasks):] + example_tasks[len(scene_tasks):]
    load0, wall0, cpu0 = os.getloadavg()[0], time.perf_counter(), time.process_time()
    rows: list[dict] = []

    def flush():
        detail = pd.DataFrame(rows)
        detail["load_1min_start"] = load0
        write_csv(detail, "planner_scene_shots")
        table = summarise(detail)
        table["wall_s"] = time.perf_counter() - wall0
        table["main_cpu_s"] = time.process_time() - cpu0
        table["load_1min_start"], table["load_1min_end"] = load0, os.getloadavg()[0]
        table["workers"] = args.workers
        write_csv(table, "planner_scene")
        return table

    table = None
    if args.workers > 1:
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(args.workers) as pool:
            futures = [pool.submit(measure_shot, t) for t in tasks]
            for f in as_completed(futures):
                rows += f.result()
                table = flush()
                print(f"{len(rows) // (2 * len(methods))}/{len(tasks)} shots", flush=True)
    else:
        for t in tasks:
            rows += measure_shot(t)
            table = flush()
            print(f"{t[0].shot_id}: done ({len(rows) // (2 * len(methods))}/{len(tasks)})", flush=True)
    with pd.option_context("display.width", 200, "display.max_columns", 30):
        print(table.to_string(index=False))
    return table


if __name__ == "__main__":
    main()
