"""The study steps that run through the batch layer give what their serial loops give."""

import pytest

from studykit import batch
from studykit.metrics.scene import scene_summary
from studykit.pipeline import demo, workflow
from studykit.planner import PlannerOptions


@pytest.fixture(scope="module")
def study():
    table = workflow.load_study(demo.locate("data/example-study"), 2)
    return table, workflow.load_scenes(table["scene"])


@pytest.mark.slow
def test_identify_all_on_an_executor_with_a_cache_equals_the_serial_loop(study, tmp_path):
    table, scenes = study
    serial, serial_report = workflow.identify_all(table, scenes, progress=False)
    for _ in range(2):  # computed, then from the cache
        got, report = workflow.identify_all(table, scenes, progress=False, executor=batch.SerialExecutor(),
                                            cache=tmp_path / "cache")
        assert list(got["shot"]) == list(serial["shot"])
        assert report.equals(serial_report)


@pytest.mark.slow
def test_scene_metrics_table_equals_scene_summary_per_plan(study, tmp_path):
    table, scenes = study
    identified, _ = workflow.identify_all(table, scenes, progress=False)
    result = batch.plan_all(list(identified["shot"]), ["ang"], PlannerOptions(N=30), executor=batch.SerialExecutor(),
                            cache=False, progress=False)
    plans = workflow.plans_table(result, identified)
    got = workflow.scene_metrics_table({"a": plans, "b": plans.iloc[::-1]}, 5.0, executor=batch.SerialExecutor(),
                                       cache=tmp_path / "cache", progress=False)
    expected = [{"shot_id": r.shot_id, "method": r.method, "planning": name,
                 **scene_summary(r.trajectory, scenes[r.scene], 5.0)}
                for name, frame in (("a", plans), ("b", plans.iloc[::-1])) for r in frame.itertuples()]
    assert got.to_dict("records") == expected
