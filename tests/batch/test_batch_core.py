"""The batch layer with pure stand-in jobs: hashing, the on-disk cache, executors, failures."""

from __future__ import annotations

import dataclasses
import math
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import batchjobs
from studykit import batch
from studykit.errors import BatchError, StudykitWarning
from studykit.shot import Keyframe, Shot


def _jobs(xs, log, seed=7):
    return [
        batch.Job(
            name=f"x={x}",
            func=batchjobs.square_sum,
            kwargs={"x": x, "seed": seed, "log": str(log)},
            inputs={"x": x, "seed": seed},  # the log path is not an input of the result
        )
        for x in xs
    ]


def _shot(yaw=0.3):
    return Shot(
        keyframes=(
            Keyframe(position=[0.0, 20.0, 0.0], yaw=yaw, pitch=-0.2),
            Keyframe(position=[30.0, 25.0, 10.0], yaw=0.5, pitch=-0.3),
        ),
        shot_id="s1",
    )


# ------------------------------------------------------------------ hashing

json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=5),
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=5), children, max_size=4),
    max_leaves=20,
)


@settings(max_examples=60, deadline=None)
@given(st.dictionaries(st.text(max_size=6), json_values, max_size=6), st.randoms())
def test_hash_ignores_key_order(d, rnd):
    items = list(d.items())
    rnd.shuffle(items)
    assert batch.input_hash(d) == batch.input_hash(dict(items))


@settings(max_examples=60, deadline=None)
@given(st.floats(allow_nan=False, allow_infinity=False))
def test_hash_tells_adjacent_floats_apart(x):
    y = math.nextafter(x, math.inf)
    assert batch.input_hash({"x": x}) != batch.input_hash({"x": y})


def test_hash_of_shot_uses_exact_radians():
    a, b = _shot(0.3), _shot(math.nextafter(0.3, 1.0))
    # to_dict() goes through degrees; the dataclass encoding must still see the 1-ulp change
    assert batch.input_hash(a) != batch.input_hash(b)
    assert batch.input_hash(a) == batch.input_hash(_shot(0.3))


def test_hash_distinguishes_array_shape_and_dtype():
    assert batch.input_hash(np.zeros((2, 3))) != batch.input_hash(np.zeros((3, 2)))
    assert batch.input_hash(np.zeros(3, dtype=np.float32)) != batch.input_hash(np.zeros(3))
    assert batch.input_hash(float("nan")) == batch.input_hash(float("nan"))


def test_unhashable_input_names_where():
    with pytest.raises(BatchError, match=r"inputs\['f'\].*cannot be hashed"):
        batch.input_hash({"f": object()})


def test_code_version_follows_source_edits(tmp_path, monkeypatch):
    pkg = tmp_path / "fakeplanner"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("X = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    batch.forget_code_versions()
    before = batch.code_version(["fakeplanner"])
    (pkg / "solve.py").write_text("Y = 2\n")
    batch.forget_code_versions()
    after = batch.code_version(["fakeplanner"])
    batch.forget_code_versions()
    assert before["fakeplanner"] != after["fakeplanner"]
    assert before["studykit"] == after["studykit"]


def test_code_version_of_missing_module():
    with pytest.raises(BatchError, match="not importable"):
        batch.code_version(["studykit.no_such_module_here"])


# ------------------------------------------------------------------ cache


def test_cache_round_trip_is_atomic(tmp_path):
    cache = batch.Cache(tmp_path / "c")
    key = batch.input_hash({"a": 1})
    assert cache.get(key) == (False, None)
    value = {"arr": np.arange(5.0), "t": (1, "x")}
    cache.put(key, value, job="j")
    hit, got = cache.get(key)
    assert hit and np.array_equal(got["arr"], value["arr"]) and got["t"] == (1, "x")
    assert (cache.hits, cache.misses, cache.writes) == (1, 1, 1)
    assert not list((tmp_path / "c").rglob("*.tmp")), "temporary files must be renamed away"
    assert len(cache) == 1 and cache.clear() == 1 and len(cache) == 0


def test_damaged_cache_entry_is_a_miss_with_warning(tmp_path):
    cache = batch.Cache(tmp_path)
    key = batch.input_hash("k")
    cache.path(key).parent.mkdir(parents=True)
    cache.path(key).write_bytes(b"not a pickle")
    with pytest.warns(StudykitWarning, match="unreadable"):
        assert cache.get(key) == (False, None)


def test_cache_rejects_non_hex_key(tmp_path):
    with pytest.raises(BatchError, match="hex digest"):
        batch.Cache(tmp_path).path("../../etc/passwd")


# ------------------------------------------------------------------ running


def test_cache_hit_skips_the_work(tmp_path):
    log = tmp_path / "calls.log"
    cache = batch.Cache(tmp_path / "cache")
    first = batch.run(_jobs([1.0, 2.0, 3.0], log), "serial", cache=cache, progress=False)
    assert batchjobs.calls(log) == 3 and first.n_cached == 0
    second = batch.run(_jobs([1.0, 2.0, 3.0], log), "serial", cache=cache, progress=False)
    assert batchjobs.calls(log) == 3, "a cached job must not run again"
    assert second.n_cached == 3 and cache.hits == 3
    for name in first:
        assert np.array_equal(first[name].value["values"], second[name].value["values"])
    # one changed input recomputes only that job
    batch.run(_jobs([1.0, 2.0, 4.0], log), "serial", cache=cache, progress=False)
    assert batchjobs.calls(log) == 4


def test_equal_jobs_run_once(tmp_path):
    log = tmp_path / "calls.log"
    a, b = _jobs([5.0, 5.0], log)
    b = dataclasses.replace(b, name="again")
    out = batch.run([a, b], "serial", cache=False, progress=False)
    assert batchjobs.calls(log) == 1
    assert list(out) == ["x=5.0", "again"] and out["again"].value["sum"] == out["x=5.0"].value["sum"]


def test_results_keep_job_order_and_match_serial_in_process_pool(tmp_path):
    xs = [3.0, 1.0, 2.0, 0.5]
    serial = batch.run(_jobs(xs, tmp_path / "a.log"), "serial", cache=False, progress=False)
    pooled = batch.run(_jobs(xs, tmp_path / "b.log"), None, cache=False, max_workers=2, progress=False)
    assert list(pooled) == [f"x={x}" for x in xs]
    for name in serial:
        assert np.array_equal(serial[name].value["values"], pooled[name].value["values"])
    assert batchjobs.calls(tmp_path / "b.log") == len(xs)


def test_failure_names_the_job_and_keeps_the_others(tmp_path):
    log = tmp_path / "calls.log"
    cache = batch.Cache(tmp_path / "cache")
    jobs = [
        batch.Job(f"job-{x}", batchjobs.fail_on, {"x": x, "bad": 2.0, "log": str(log)}, inputs={"x": x, "bad": 2.0})
        for x in (1.0, 2.0, 3.0)
    ]
    with pytest.raises(BatchError, match=r"1 of 3 batch jobs failed:\n  job-2.0: ValueError: stand-in job refuses x=2.0") as info:
        batch.run(jobs, "serial", cache=cache, progress=False)
    partial = info.value.result
    assert partial.values() == {"job-1.0": 2.0, "job-3.0": 6.0}
    assert "Traceback" in partial["job-2.0"].traceback
    # the successes were cached: a re-run only retries the failed job
    collected = batch.run(jobs, "serial", cache=cache, progress=False, errors="collect")
    assert batchjobs.calls(log) == 4
    assert list(collected.failed) == ["job-2.0"] and collected.n_cached == 2
    assert list(collected.table()["ok"]) == [True, False, True]


def test_bad_arguments(tmp_path):
    jobs = _jobs([1.0], tmp_path / "l")
    with pytest.raises(BatchError, match="unique"):
        batch.run(jobs + jobs, "serial", cache=False, progress=False)
    with pytest.raises(BatchError, match="errors must be"):
        batch.run(jobs, "serial", cache=False, errors="ignore")
    with pytest.raises(BatchError, match="executor must be"):
        batch.run(jobs, "threads", cache=False, progress=False)
    with pytest.raises(BatchError, match=r"jobs\[0\]"):
        batch.run([lambda: 1], "serial", cache=False)
    with pytest.raises(BatchError, match="cache must be"):
        batch.run(jobs, "serial", cache=3)


def test_dask_executor_in_process(tmp_path):
    pytest.importorskip("dask.distributed")
    xs = [1.0, 2.0]
    serial = batch.run(_jobs(xs, tmp_path / "a.log"), "serial", cache=False, progress=False)
    with batch.dask_executor(n_workers=1, threads_per_worker=1, processes=False) as ex:
        dasked = batch.run(_jobs(xs, tmp_path / "b.log"), ex, cache=False, progress=False)
    for name in serial:
        assert np.array_equal(serial[name].value["values"], dasked[name].value["values"])


def test_default_cache_dir_env(monkeypatch, tmp_path):
    monkeypatch.setenv("STUDYKIT_CACHE_DIR", str(tmp_path / "x"))
    assert batch.default_cache_dir() == tmp_path / "x"
    monkeypatch.delenv("STUDYKIT_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert batch.default_cache_dir() == tmp_path / "studykit" / "batch"


def test_cached_result_whose_file_is_gone_is_recomputed(tmp_path):
    log, out = tmp_path / "calls.log", tmp_path / "clip.txt"
    job = batch.Job("clip", batchjobs.write_file, {"path": str(out), "text": "frames", "log": str(log)},
                    inputs={"path": str(out), "text": "frames"}, outputs=(str(out),))
    cache = batch.Cache(tmp_path / "cache")
    batch.run([job], "serial", cache=cache, progress=False)
    batch.run([job], "serial", cache=cache, progress=False)
    assert batchjobs.calls(log) == 1, "the file exists: the cached result stands"
    out.unlink()
    again = batch.run([job], "serial", cache=cache, progress=False)
    assert batchjobs.calls(log) == 2 and not again["clip"].cached and out.read_text() == "frames"


def test_make_executor_kinds():
    assert isinstance(batch.make_executor(1), batch.SerialExecutor)
    pool = batch.make_executor(2)
    try:
        assert isinstance(pool, ProcessPoolExecutor)
    finally:
        pool.shutdown()
    with pytest.raises(BatchError, match="workers must be >= 1"):
        batch.make_executor(0)
