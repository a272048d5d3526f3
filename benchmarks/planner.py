"""Planner benchmark: every method on every benchmark shot (``data/benchmarks``).

Prints one row per method — solve success rate, median and p90 solve wall time (and the
median CPU time, which the other engineers' load on a shared machine disturbs less), iterations,
framing error (median / p95 / max over all frames of all shots, degrees), visibility (% of
frames fully visible, and the worst shot), jerk cost (median ratio to ANG on the same shot),
worst limit violation (solver-scaled at the stages, and dense between stages) — plus a row
for interactive re-planning (one keyframe moved 2 m, warm-started from the previous
solution), and writes them to ``reports/bench/planner.csv``.

Then the same on the example study's shots (``data/example-study``, targets = the true
cylinders of the objects each keyframe frames, LOOK-AT's rays from the shot's scene): success
rate per method, median solve time and its ratio to ANG, and the warm re-plan against a cold
solve of the same moved shot, to ``reports/bench/planner_study.csv``. Both tables carry the
process CPU time of the run and the load average, because the machine is shared.

    python -m benchmarks planner [--n-shots K] [--study-shots K] [--N 100] [--solver ipopt|fatrop]

On a shared machine the study can run in parts, in parallel, then be summarised::

    python -m benchmarks planner --study-first 0 --study-shots 30 &
    python -m benchmarks planner --study-first 30 --study-shots 30 &
    python -m benchmarks planner --study-parts 0 30
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

__all__ = ["main", "run"]


def _moved(shot, rng):
    """The shot with one inner keyframe (or the last) moved 2 m horizontally."""
    k = len(shot.keyframes) // 2 if len(shot.keyframes) > 2 else 1
    a = rng.uniform(0, 2 * np.pi)
    kf = shot.keyframes[k]
    return shot.with_keyframe(k, position=kf.position + 2.0 * np.array([np.cos(a), 0.0, np.sin(a)]))


def run(n_shots: int | None = None, N: int = 100, solver: str = "ipopt", ours_init: str = "guess", seed: int = 7):
    """Plan every shot with every method; returns (per-shot rows, per-method summary) as
    pandas DataFrames."""
    import pandas as pd
    from tqdm import tqdm

    from studykit import metrics
    from studykit.datasets.planner_shots import load, scene_of
    from studykit.planner import PlannerOptions, methods, plan

    shots = load()
    if n_shots is not None:
        shots = shots[:n_shots]
    options = PlannerOptions(N=N, solver=solver, ours_init=ours_init)
    rng = np.random.default_rng(seed)
    rows = []
    replans = []
    # ANG first: the other rows are compared with it
    order = ["ang"] + [m for m in methods() if m != "ang"]
    progress = tqdm(total=len(shots) * (len(order) + 1), desc="planner bench", leave=False)
    for shot in shots:
        ray = scene_of(shot).ray_cast
        for method in order:
            t0 = time.perf_counter()
            try:
                traj = plan(shot, method, options, ray_cast=ray)
                wall = time.perf_counter() - t0
            except Exception as exc:  # a failure is a result here: count it and keep going
                rows.append({"shot_id": shot.shot_id, "method": method, "success": False, "error": str(exc)[:200]})
                progress.update()
                continue
            fe = metrics.framing_error(traj)
            vis = metrics.visibility(traj)
            feas = metrics.feasibility(traj)
            jc = metrics.jerk_cost(traj)
            rows.append(
                {
                    "shot_id": shot.shot_id,
                    "kind": shot.metadata.get("kind"),
                    "close_approach": bool(shot.metadata.get("ang_reference_crops")),
                    "method": method,
                    "success": True,
                    "solve_s": traj.stats["solve_time_s"],
                    "solve_cpu_s": traj.stats["solve_cpu_s"],
                    "plan_wall_s": wall,
                    "build_s": traj.stats["build_time_s"],
                    "iterations": traj.stats["iterations"],
                    "solver": traj.stats["solver"],
                    "frames_deg": fe.angle_deg,
                    "visible": vis.fully_visible,
                    "visible_share": vis.share,
                    "jerk": jc["jerk_linear"] + jc["jerk_angular"],
                    "violation_stage": traj.stats["max_violation"],
                    "violation_dense": feas["worst_violation"],
                    "dense_remedy": traj.stats.get("dense_remedy") is not None,
                    "end_time_s": traj.end_time,
                }
            )
            if method == "ours":
                moved = _moved(shot, rng)
                try:
                    t1 = time.perf_counter()
                    re = plan(moved, "ours", options, ray_cast=ray, warm_start=traj)
                    re_wall = time.perf_counter() - t1
                    # the warm solve stops at a looser tolerance: compare with a cold solve
                    cold = plan(moved, "ours", options, ray_cast=ray)
                    replans.append(
                        {
                            "shot_id": shot.shot_id,
                            "success": True,
                            "solve_s": re.stats["solve_time_s"],
                            "solve_cpu_s": re.stats["solve_cpu_s"],
                            "plan_wall_s": re_wall,
                            "iterations": re.stats["iterations"],
                            "objective_gap": re.stats["objective"] / cold.stats["objective"] - 1.0,
                            "violation_stage": re.stats["max_violation"],
                            "violation_dense": re.stats["dense_violation"],
                            "cold_solve_s": cold.stats["solve_time_s"],
                            "cold_solve_cpu_s": cold.stats["solve_cpu_s"],
                            "cold_iterations": cold.stats["iterations"],
                        }
                    )
                except Exception as exc:
                    replans.append({"shot_id": shot.shot_id, "success": False, "error": str(exc)[:200]})
            progress.update()
        progress.update()
    progress.close()
    per_shot = pd.DataFrame(rows)
    return per_shot, _summarise(per_shot, pd.DataFrame(replans), order)


def _study_shots(n_shots: int | None, first: int = 0):
    """``[(shot with true targets, scene)]`` of the example study, by shot id (``n_shots``
    from the ``first``)."""
    from studykit.datasets.example_study import with_true_targets
    from studykit.pipeline import workflow

    table = workflow.load_study(_repository() / "data" / "example-study")
    table = table.iloc[first : None if n_shots is None else first + n_shots]
    scenes = workflow.load_scenes(sorted(set(table["scene"])))
    return [(with_true_targets(row["shot"], scenes[row["scene"]]), scenes[row["scene"]]) for _, row in table.iterrows()]


def _repository():
    from pathlib import Path

    return Path(__file__).resolve().parents[1]


def run_study(n_shots: int | None = None, N: int = 100, solver: str = "ipopt", seed: int = 7, first: int = 0):
    """Every method on the example study's shots, and a warm re-plan of OURS after moving one
    keyframe 2 m against a cold solve of the moved shot; returns (per-plan rows, re-plan rows,
    summary) as pandas DataFrames."""
    import warnings

    import pandas as pd
    from tqdm import tqdm

    from studykit.errors import StudykitWarning
    from studykit.planner import PlannerOptions, methods, plan

    pairs = _study_shots(n_shots, first)
    options = PlannerOptions(N=N, solver=solver)
    rng = np.random.default_rng([seed, first])
    rows, replans = [], []
    order = ["ang"] + [m for m in methods() if m != "ang"]
    progress = tqdm(total=len(pairs) * (len(order) + 2), desc="planner study bench", leave=False)
    for shot, scene in pairs:
        for method in order:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", StudykitWarning)
                try:
                    traj = plan(shot, method, options, ray_cast=scene.center_ray_cast)
                except Exception as exc:  # a failure is a result here: count it and keep going
                    rows.append({"shot_id": shot.shot_id, "method": method, "success": False, "error": str(exc)[:300]})
                    progress.update()
                    continue
            rows.append({
                "shot_id": shot.shot_id, "method": method, "success": True, "solve_s": traj.stats["solve_time_s"],
                "solve_cpu_s": traj.stats["solve_cpu_s"], "iterations": traj.stats["iterations"],
                "dense_remedy": traj.stats.get("dense_remedy") is not None, "end_time_s": traj.end_time,
            })
            progress.update()
            if method == "ours":
                replans.append(_replan(shot, traj, options, scene.center_ray_cast, rng))
                progress.update(2)
    progress.close()
    per_plan, replans = pd.DataFrame(rows), pd.DataFrame(replans)
    return per_plan, replans, _summarise_study(per_plan, replans, order)


def _replan(shot, traj, options, ray, rng) -> dict:
    """A warm re-plan of ``traj`` after moving one keyframe 2 m, and a cold solve of the moved
    shot (the re-plan's objective gap and time ratio are measured against it)."""
    import warnings

    from studykit.errors import StudykitWarning
    from studykit.planner import plan

    moved = _moved(shot, rng)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", StudykitWarning)
            t1 = time.perf_counter()
            re = plan(moved, "ours", options, ray_cast=ray, warm_start=traj)
            re_wall = time.perf_counter() - t1
            cold = plan(moved, "ours", options, ray_cast=ray)
    except Exception as exc:
        return {"shot_id": shot.shot_id, "success": False, "error": str(exc)[:300]}
    return {
        "shot_id": shot.shot_id, "success": True, "solve_s": re.stats["solve_time_s"], "solve_cpu_s": re.stats["solve_cpu_s"],
        "plan_wall_s": re_wall, "iterations": re.stats["iterations"], "cold_solve_s": cold.stats["solve_time_s"],
        "cold_solve_cpu_s": cold.stats["solve_cpu_s"], "cold_iterations": cold.stats["iterations"],
        "objective_gap": re.stats["objective"] / cold.stats["objective"] - 1.0, "violation_stage": re.stats["max_violation"],
        "violation_dense": re.stats["dense_violation"],
    }


def _summarise_study(per_plan, replans, order):
    import pandas as pd

    ok = per_plan[per_plan["success"]]
    med = {m: float(ok[ok["method"] == m]["solve_s"].median()) for m in order}
    cpu = {m: float(ok[ok["method"] == m]["solve_cpu_s"].median()) for m in order}
    out = []
    for m in order:
        sub, good = per_plan[per_plan["method"] == m], ok[ok["method"] == m]
        out.append({
            "method": m, "shots": len(sub), "success_rate": float(sub["success"].mean()),
            "solve_median_s": med[m], "solve_p90_s": float(good["solve_s"].quantile(0.9)), "cpu_median_s": cpu[m],
            "iterations_median": float(good["iterations"].median()), "dense_remedies": int(good["dense_remedy"].sum()),
            "time_ratio_to_ang": med[m] / med["ang"], "cpu_ratio_to_ang": cpu[m] / cpu["ang"],
        })
    if len(replans):
        good = replans[replans["success"]]
        out.append({
            "method": "ours (re-plan, 2 m, warm)", "shots": len(replans), "success_rate": float(replans["success"].mean()),
            "solve_median_s": float(good["solve_s"].median()), "solve_p90_s": float(good["solve_s"].quantile(0.9)),
            "cpu_median_s": float(good["solve_cpu_s"].median()), "iterations_median": float(good["iterations"].median()),
            "replan_to_cold_median": float((good["solve_s"] / good["cold_solve_s"]).median()),
            "replan_to_cold_cpu_median": float((good["solve_cpu_s"] / good["cold_solve_cpu_s"]).median()),
            "objective_gap_max": float(good["objective_gap"].abs().max()), **_replan_quality(good),
        })
    return pd.DataFrame(out)


def _replan_quality(good) -> dict:
    """What a fast re-plan must not give up, over the successful re-plans ``good``: the worst
    solver-scaled violation at the stages and dense between them (< 0: inside the limits), the
    share of re-plans within 1e-5 of the cold objective (a better local optimum counts), and
    the cold solves' median iterations beside the warm ones."""
    nan = float("nan")
    if not len(good):
        return {"violation_stage_max": nan, "violation_dense_max": nan, "objective_within_1e-5": nan, "cold_iterations_median": nan}
    stage = good["violation_stage"] if "violation_stage" in good else None
    return {
        "violation_stage_max": float(stage.max()) if stage is not None else nan,
        "violation_dense_max": float(good["violation_dense"].max()),
        "objective_within_1e-5": float((good["objective_gap"] <= 1e-5).mean()),
        "cold_iterations_median": float(good["cold_iterations"].median()) if "cold_iterations" in good else nan,
    }


def _machine_columns(table, cpu_start: float):
    """CPU time of this process so far and the 1/5/15-minute load average (shared machine)."""
    table = table.copy()
    load = os.getloadavg()
    table["run_cpu_s"] = time.process_time() - cpu_start
    table["load_1m"], table["load_5m"], table["load_15m"] = load
    table["cpus"] = os.cpu_count()
    return table


def _summarise(per_shot, replans, order):
    import pandas as pd

    ok = per_shot[per_shot["success"]]
    ang = ok[ok["method"] == "ang"].set_index("shot_id")
    out = []
    med_time, med_cpu = {}, {}
    for method in order:
        sub = per_shot[per_shot["method"] == method]
        good = ok[ok["method"] == method]
        med_time[method] = float(good["solve_s"].median()) if len(good) else float("nan")
        med_cpu[method] = float(good["solve_cpu_s"].median()) if len(good) else float("nan")
        frames = np.concatenate(list(good["frames_deg"])) if len(good) else np.array([np.nan])
        visible = np.concatenate(list(good["visible"])) if len(good) else np.array([np.nan])
        jr = good.set_index("shot_id")["jerk"] / ang["jerk"].reindex(good["shot_id"]).values
        close = good[good["close_approach"]]
        worst = good.loc[good["visible_share"].idxmin()] if len(good) else None
        out.append(
            {
                "method": method,
                "success_rate": float(sub["success"].mean()),
                "solve_median_s": med_time[method],
                "solve_p90_s": float(good["solve_s"].quantile(0.9)) if len(good) else float("nan"),
                "cpu_median_s": med_cpu[method],
                "iterations_median": float(good["iterations"].median()) if len(good) else float("nan"),
                "framing_median_deg": float(np.median(frames)),
                "framing_p95_deg": float(np.percentile(frames, 95)),
                "framing_max_deg": float(np.max(frames)),
                "visible_frames_pct": 100.0 * float(np.mean(visible)),
                "close_approach_visible_pct": 100.0 * float(np.mean(np.concatenate(list(close["visible"])))) if len(close) else float("nan"),
                "worst_shot": worst["shot_id"] if worst is not None else "",
                "worst_shot_visible_pct": 100.0 * float(worst["visible_share"]) if worst is not None else float("nan"),
                "jerk_median": float(good["jerk"].median()) if len(good) else float("nan"),
                "jerk_ratio_to_ang_median": float(np.median(jr)) if len(jr) else float("nan"),
                "jerk_ratio_to_ang_max": float(np.max(jr)) if len(jr) else float("nan"),
                "violation_stage_max": float(good["violation_stage"].max()) if len(good) else float("nan"),
                "violation_dense_max": float(good["violation_dense"].max()) if len(good) else float("nan"),
                "dense_remedies": int(good["dense_remedy"].sum()) if len(good) else 0,
                "plan_wall_median_s": float(good["plan_wall_s"].median()) if len(good) else float("nan"),
                "build_s": float(good["build_s"].max()) if len(good) else float("nan"),
            }
        )
    table = pd.DataFrame(out)
    table["time_ratio_to_ang"] = table["solve_median_s"] / med_time.get("ang", float("nan"))
    table["cpu_ratio_to_ang"] = table["cpu_median_s"] / med_cpu.get("ang", float("nan"))
    if len(replans):
        good = replans[replans["success"]]
        row = {
            "method": "ours (re-plan, 2 m, warm)",
            "success_rate": float(replans["success"].mean()),
            "solve_median_s": float(good["solve_s"].median()) if len(good) else float("nan"),
            "solve_p90_s": float(good["solve_s"].quantile(0.9)) if len(good) else float("nan"),
            "cpu_median_s": float(good["solve_cpu_s"].median()) if len(good) else float("nan"),
            "iterations_median": float(good["iterations"].median()) if len(good) else float("nan"),
            "plan_wall_median_s": float(good["plan_wall_s"].median()) if len(good) else float("nan"),
            "objective_gap_max": float(good["objective_gap"].abs().max()) if len(good) else float("nan"),
            "replan_to_cold_median": float((good["solve_s"] / good["cold_solve_s"]).median()) if len(good) else float("nan"),
            "replan_to_cold_cpu_median": float((good["solve_cpu_s"] / good["cold_solve_cpu_s"]).median()) if len(good) else float("nan"),
            **_replan_quality(good),
        }
        table = pd.concat([table, pd.DataFrame([row])], ignore_index=True)
    return table


def main(argv: list[str] | None = None) -> int:
    from . import write_csv

    parser = argparse.ArgumentParser(prog="python -m benchmarks planner", description=__doc__)
    parser.add_argument("--n-shots", type=int, default=None, help="only the first K benchmark shots (0: skip them)")
    parser.add_argument("--study-shots", type=int, default=60, help="example-study shots (default all 60; 0: skip)")
    parser.add_argument("--study-first", type=int, default=None, help="run only --study-shots shots from this one (a part)")
    parser.add_argument("--study-parts", nargs="+", default=None, help="summarise the parts with these --study-first values")
    parser.add_argument("--N", type=int, default=100, help="horizon (default 100)")
    parser.add_argument("--solver", default="ipopt", choices=["ipopt", "fatrop"])
    parser.add_argument("--ours-init", default="guess", choices=["guess", "ang"])
    args, _ = parser.parse_known_args(argv)
    if args.n_shots != 0 and args.study_first is None and args.study_parts is None:
        _benchmark_set(args, write_csv)
    if args.study_shots:
        _study(args, write_csv)
    return 0


def _show():
    import pandas as pd

    return pd.option_context("display.width", 250, "display.max_columns", 40, "display.float_format", "{:.3g}".format)


def _benchmark_set(args, write_csv) -> None:
    start, cpu_start = time.perf_counter(), time.process_time()
    per_shot, table = run(args.n_shots, args.N, args.solver, args.ours_init)
    table = _machine_columns(table, cpu_start)
    with _show():
        print(table.to_string(index=False))
    failed = per_shot[~per_shot["success"]]
    for _, r in failed.iterrows():
        print(f"FAILED {r['shot_id']} {r['method']}: {r.get('error', '')}")
    path = write_csv(table, "planner")
    print(f"wrote {path} ({len(per_shot)} plans in {time.perf_counter() - start:.0f} s)")


def _study(args, write_csv) -> None:
    import pandas as pd

    from . import reports_dir

    start, cpu_start = time.perf_counter(), time.process_time()
    if args.study_parts:  # summarise the parts written by --study-first runs
        per_plan = pd.concat([pd.read_csv(reports_dir() / f"planner_study_plans_{p}.csv") for p in args.study_parts])
        replans = pd.concat([pd.read_csv(reports_dir() / f"planner_study_replans_{p}.csv") for p in args.study_parts])
        order = ["ang"] + [m for m in per_plan["method"].unique() if m != "ang"]
        study = _summarise_study(per_plan, replans, order)
        cpu = sum(float(pd.read_csv(reports_dir() / f"planner_study_{p}.csv")["run_cpu_s"].iloc[0]) for p in args.study_parts)
        study = _machine_columns(study, cpu_start)
        study["run_cpu_s"] = cpu
    elif args.study_first is not None:  # one part of the study, for parallel runs
        per_plan, replans, study = run_study(args.study_shots, args.N, args.solver, first=args.study_first)
        study = _machine_columns(study, cpu_start)
        tag = f"{args.study_first}"
        write_csv(per_plan, f"planner_study_plans_{tag}")
        write_csv(replans, f"planner_study_replans_{tag}")
        write_csv(study, f"planner_study_{tag}")
        print(f"wrote part {tag} ({len(per_plan)} plans in {time.perf_counter() - start:.0f} s)")
        return
    else:
        per_plan, replans, study = run_study(args.study_shots, args.N, args.solver)
        study = _machine_columns(study, cpu_start)
    with _show():
        print(study.to_string(index=False))
    for frame in (per_plan, replans):
        if "error" in frame:
            for _, r in frame[~frame["success"]].iterrows():
                print(f"FAILED {r['shot_id']} {r.get('method', 'ours re-plan')}: {r.get('error', '')}")
    path = write_csv(study, "planner_study")
    write_csv(per_plan, "planner_study_plans")
    print(f"wrote {path} ({len(per_plan)} plans in {time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    raise SystemExit(main())
