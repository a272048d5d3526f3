"""The batch layer with the real planner: identical plans serially, in a process pool and on a
Dask LocalCluster; a cache hit returns the stored plan without solving."""

from __future__ import annotations

import numpy as np
import pytest

from studykit import batch, planner
from studykit import scene as scene_mod
from studykit.datasets.example_study import design_shot, participants, with_true_targets  # noqa: E402

METHODS = ("ours", "ang", "lookat")


@pytest.fixture(scope="module")
def shots():
    scene = scene_mod.example("riverside")
    people = participants(2)
    return [with_true_targets(design_shot(scene, p, 1), scene) for p in people]


@pytest.fixture(scope="module")
def options():
    return planner.PlannerOptions(N=30)


@pytest.fixture(scope="module")
def serial(shots, options):
    return batch.plan_all(shots, METHODS, options, executor="serial", cache=False, progress=False).values()


def _same(a, b):
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].method == b[k].method
        np.testing.assert_array_equal(a[k].states, b[k].states, err_msg=k)
        np.testing.assert_array_equal(a[k].t, b[k].t, err_msg=k)


def test_serial_matches_direct_plan(shots, options, serial):
    scene = scene_mod.example("riverside")
    direct = planner.plan(shots[1], "lookat", options, ray_cast=scene.center_ray_cast)
    np.testing.assert_array_equal(serial[f"{shots[1].shot_id}/lookat"].states, direct.states)
    assert list(serial) == [f"{s.shot_id}/{m}" for s in shots for m in METHODS]


@pytest.mark.slow  # spawns two workers that import the planner (13 s); the Dask test checks the same in process
def test_process_pool_gives_identical_plans(shots, options, serial):
    pooled = batch.plan_all(shots, METHODS, options, executor=None, max_workers=2, cache=False, progress=False)
    _same(serial, pooled.values())


def test_dask_local_cluster_gives_identical_plans(shots, options, serial):
    pytest.importorskip("dask.distributed")
    with batch.dask_executor(n_workers=1, threads_per_worker=1, processes=False) as ex:
        dasked = batch.plan_all(shots, METHODS, options, executor=ex, cache=False, progress=False)
    _same(serial, dasked.values())


def test_cache_hit_skips_the_solve(shots, options, tmp_path, monkeypatch):
    cache = batch.Cache(tmp_path)
    first = batch.plan_all(shots[:1], ["ang"], options, executor="serial", cache=cache, progress=False)
    calls = []
    real = planner.plan
    monkeypatch.setattr(planner, "plan", lambda *a, **k: calls.append(a) or real(*a, **k))
    again = batch.plan_all(shots[:1], ["ang"], options, executor="serial", cache=cache, progress=False)
    assert calls == [] and again.n_cached == 1
    key = f"{shots[0].shot_id}/ang"
    np.testing.assert_array_equal(first[key].value.states, again[key].value.states)
    # a different option is a different input: solved again
    batch.plan_all(shots[:1], ["ang"], options.replace(w_jerk=0.2), executor="serial", cache=cache, progress=False)
    assert len(calls) == 1


def test_failed_plan_is_reported_by_name(shots, options):
    no_targets = shots[0].replace(
        keyframes=tuple(kf.replace(target=None) for kf in shots[0].keyframes), shot_id="no-targets"
    )
    result = batch.plan_all([no_targets, shots[1]], ["ours", "ang"], options, executor="serial",
                            cache=False, progress=False, errors="collect")
    assert list(result.failed) == ["no-targets/ours"]
    assert "needs a target on every keyframe" in result["no-targets/ours"].error
    assert {"no-targets/ang", f"{shots[1].shot_id}/ours", f"{shots[1].shot_id}/ang"} == set(result.succeeded)


def test_plan_job_rejects_bad_input(shots):
    from studykit.errors import BatchError, SceneError

    with pytest.raises(BatchError, match="unknown method 'best'"):
        batch.plan_job(shots[0], "best")
    with pytest.raises(BatchError, match="must be a studykit.Shot"):
        batch.plan_job({"keyframes": []}, "ours")
    with pytest.raises(SceneError, match="not an example scene .known: oldtown, riverside"):
        batch.plan_job(shots[0], "lookat", scene="no-such-city")
    with pytest.raises(BatchError, match="shot ids must be unique"):
        batch.plan_all([shots[0], shots[0]], ["ang"], cache=False)


def test_plan_jobs_scene_aware_reaches_the_job_and_its_cache_key(shots, options):
    free = batch.plan_jobs(shots[:1], ["ang"], options)
    aware = batch.plan_jobs(shots[:1], ["ang"], options, scene_aware=True)
    assert free[0].kwargs["scene"] == aware[0].kwargs["scene"] == shots[0].scene
    assert (free[0].kwargs["scene_aware"], aware[0].kwargs["scene_aware"]) == (False, True)
    # a scene-aware plan is another plan: it must not be served from a scene-free cache entry
    assert free[0].key != aware[0].key


def test_planner_warnings_travel_with_the_plan(recwarn):
    # a keyframe 20 m from a 40 m tower cannot frame it whole: the planner warns, and in a
    # batch the warning arrives in stats["warnings"] (each message once) and in the workflow's
    # table, not on a worker's stderr
    import math

    from studykit import Keyframe, Shot, Target
    from studykit.errors import StudykitWarning
    from studykit.pipeline import workflow

    tower = Target(center=[60.0, 20.0, 0.0], radius=5.0, height=40.0, name="tower")
    shot = Shot(keyframes=(
        Keyframe(position=[0.0, 25.0, -40.0], yaw=math.radians(40), pitch=math.radians(-5), target=tower),
        Keyframe(position=[45.0, 35.0, 10.0], yaw=math.radians(-60), pitch=math.radians(-15), target=tower),
    ), shot_id="tower")
    result = batch.plan_all([shot], ["ours", "ang"], planner.PlannerOptions(N=20), executor="serial", cache=False, progress=False)
    ours = result.values()["tower/ours"].stats["warnings"]
    assert any("keyframe 1" in w and "cannot be framed whole" in w for w in ours)
    assert len(ours) == len(set(ours))
    assert result.values()["tower/ang"].stats["warnings"] == []  # ang does not fit targets
    assert not [w for w in recwarn if issubclass(w.category, StudykitWarning)]
    table = workflow.plan_warnings(result)
    assert list(table.columns) == ["shot_id", "method", "warning"]
    assert set(table["method"]) == {"ours"} and len(table) == len(ours)
