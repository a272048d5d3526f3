"""Benchmark of the batch layer: plan the example study's shots × methods serially, with the
local process pool and on a Dask ``LocalCluster``, and report the speed-up ratios.

``python -m benchmarks batch [--shots 60] [--methods ours ours-cf ang lookat] [--N 100]
[--workers 2]``. The shots are ``data/example-study``'s 60 simulated shots with their true
target cylinders (``studykit.example_study.with_true_targets``), so that the benchmark measures
planning alone. Every mode starts cold — no cache, fresh worker processes that build their
CasADi problems once — because that is what a study run pays; a last row times a re-run
against a warm cache. Each parallel mode's trajectories are compared with the serial ones
(``identical`` = bit-for-bit equal states; ``planner_code_unchanged`` says whether the
planner's sources were the same as at the start, which they are unless someone edits the
planner during the run). ``job_cpu_s_sum`` against ``job_wall_s_sum`` and the load average
show how much of the machine the benchmark had: on a machine shared with other work the
process pool cannot reach the ideal speed-up. Writes ``reports/bench/batch.csv``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np

__all__ = ["main", "load_example_shots"]


def load_example_shots(n_shots: int | None = None, folder=None) -> list:
    """The example study's shots (sorted by shot id) with true targets; the first ``n_shots``."""
    from studykit import io
    from studykit import scene as scene_mod
    from studykit.pipeline.demo import locate
    from studykit.datasets.example_study import with_true_targets

    table = io.load_sessions(locate(folder or "data/example-study", must_exist=True), pattern="*.session.json")
    table = table.sort_values("shot_id", kind="stable")
    if n_shots is not None:
        table = table.head(n_shots)
    scenes = {name: scene_mod.example(name) for name in table["scene"].unique()}
    return [with_true_targets(row.shot, scenes[row.scene]) for row in table.itertuples()]


def _identical(a: dict, b: dict) -> bool:
    if a.keys() != b.keys():
        return False
    return all(np.array_equal(a[k].states, b[k].states) and np.array_equal(a[k].t, b[k].t) for k in a)


def main(argv: list[str] | None = None) -> None:
    import pandas as pd

    from studykit import batch
    from studykit.planner import PlannerOptions
    from . import write_csv

    parser = argparse.ArgumentParser(prog="python -m benchmarks batch", description=__doc__.split("\n\n")[0])
    parser.add_argument("--shots", type=int, default=60)
    parser.add_argument("--methods", nargs="+", default=["ours", "ours-cf", "ang", "lookat"])
    parser.add_argument("--N", type=int, default=100)
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 2)
    parser.add_argument("--skip-dask", action="store_true")
    args, _ = parser.parse_known_args(argv)

    shots = load_example_shots(args.shots)
    options = PlannerOptions(N=args.N)
    jobs = batch.plan_jobs(shots, args.methods, options)
    print(f"{len(shots)} shots x {len(args.methods)} methods = {len(jobs)} plans, N = {args.N}, "
          f"{args.workers} workers, {os.cpu_count()} CPUs")

    rows = []
    reference = None
    code = batch.code_version(batch.PLANNER_CODE)

    def record(mode: str, result: batch.BatchResult, seconds: float, workers: int, load: float) -> None:
        nonlocal reference
        values = result.values()
        if reference is None:
            reference = values
        batch._source_hash.cache_clear()
        rows.append({
            "mode": mode,
            "workers": workers,
            "plans": len(result),
            "failed": len(result.failed),
            "wall_s": round(seconds, 2),
            "plans_per_s": round(len(result) / seconds, 3),
            "speedup_vs_serial": None,
            "identical_to_serial": _identical(reference, values),
            "job_wall_s_sum": round(sum(r.seconds for r in result.results.values()), 2),
            "job_cpu_s_sum": round(sum(r.cpu_seconds for r in result.results.values()), 2),
            "load_avg_1min": round(load, 2),
            "planner_code_unchanged": batch.code_version(batch.PLANNER_CODE) == code,
        })
        print(f"  {mode:<22} {seconds:8.1f} s  ({len(result.failed)} failed)", flush=True)

    def timed(mode: str, executor, workers: int, cache=False) -> None:
        t0 = time.perf_counter()
        result = batch.run(jobs, executor, cache=cache, max_workers=workers, desc=mode, errors="collect")
        record(mode, result, time.perf_counter() - t0, workers, os.getloadavg()[0])

    timed("serial", "serial", 1)
    timed("process pool", None, args.workers)
    if not args.skip_dask:
        with batch.dask_executor(n_workers=args.workers, threads_per_worker=1, processes=True) as ex:
            timed("dask LocalCluster", ex, args.workers)
    with tempfile.TemporaryDirectory() as tmp:
        cache = batch.Cache(tmp)
        batch.run(jobs, None, cache=cache, max_workers=args.workers, desc="fill cache", errors="collect")
        timed("cached re-run", "serial", 1, cache=cache)

    table = pd.DataFrame(rows)
    serial = float(table.loc[table["mode"] == "serial", "wall_s"].iloc[0])
    table["speedup_vs_serial"] = (serial / table["wall_s"]).round(2)
    print(table.to_string(index=False))
    path = write_csv(table, "batch")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
