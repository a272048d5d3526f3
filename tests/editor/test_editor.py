"""The editor's Python API: edits re-plan, stale plans are never applied, undo/redo, warnings
next to their keyframe, preview, identification, save and export."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from studykit import io
from studykit.editor import ShotEditor, example_shot
from studykit.editor import _replan
from studykit.errors import EditorError
from studykit.io.session import SESSION_TOLERANCE
from studykit.shot import GeoOrigin


@pytest.fixture(scope="module")
def shot(scene):
    return example_shot(scene, "water_tower", n_keyframes=3)


def test_a_move_re_plans_both_methods_for_the_moved_shot(make_editor, shot):
    ed = make_editor(shot)
    first = ed.wait()
    assert set(first) == {"ours", "ang"} and all(t is not None for t in first.values())
    new0 = shot.keyframes[0].position + np.array([12.0, 3.0, -8.0])
    ed.move(0, north_m=new0[0], east_m=new0[2], up_m=new0[1])
    plans = ed.wait()
    for m, traj in plans.items():
        assert traj.shot == ed.shot, m  # planned for the edited shot ...
        # ... and starting where keyframe 0 now is (the planner fixes the first state there)
        np.testing.assert_allclose(traj.position[0], new0, atol=1e-6)
        assert traj.stats["warm_started"], m
    assert ed.version == 1 and ed.shot.keyframes[0].position.tolist() == new0.tolist()


def test_a_newer_edit_supersedes_a_running_solve_and_its_result_is_dropped(make_editor, shot, monkeypatch):
    ed = make_editor(shot)
    ed.wait()
    inside, release = threading.Event(), threading.Event()
    real = _replan.plan_capturing

    def slow(version, s, method, *args):
        if version == 1:  # hold the first edit's solve until the second edit is in
            inside.set()
            release.wait(30)
        return real(version, s, method, *args)

    monkeypatch.setattr("studykit.editor._background.plan_capturing", slow)
    ed.nudge(1, d_north_m=5.0)
    assert inside.wait(30)
    ed.nudge(1, d_east_m=5.0)
    release.set()
    plans = ed.wait()
    assert ed.discarded >= 1  # version 1's ours plan came back after version 2 existed
    assert all(t.shot == ed.shot for t in plans.values())
    assert {r["version"] for r in ed.timings} <= {0, 2}  # nothing of version 1 was applied
    # and version 1's baseline was never even solved: the job stopped at the method boundary
    assert not any(r["version"] == 1 for r in ed.timings)


def test_undo_redo_restore_shots_and_their_plans(make_editor, shot):
    ed = make_editor(shot)
    p0 = ed.wait()["ours"]
    ed.nudge(2, d_up_m=10.0)
    p1 = ed.wait()["ours"]
    assert not np.allclose(p1.position, p0.position)
    assert ed.undo() and ed.shot == shot
    assert ed.plans["ours"] is p0  # from the undo cache, at once
    assert ed.redo() and ed.shot.keyframes[2].position[1] == pytest.approx(shot.keyframes[2].position[1] + 10.0)
    assert ed.plans["ours"] is p1
    assert not ed.redo()
    ed.undo()
    ed.nudge(0, d_east_m=2.0)  # an edit after an undo drops the redo branch
    assert not ed.can_redo


def test_add_delete_reorder_from_nothing(make_editor, scene):
    ed = make_editor(None)
    assert ed.shot is None and ed.selected is None
    with pytest.raises(EditorError, match="no keyframe is selected"):
        ed.delete()
    ed.add_keyframe(-200.0, -100.0)
    assert ed.shot is None and ed.keyframes[0].position[1] == pytest.approx(scene.ground_height(-200.0, -100.0) + 40.0)
    ed.add_keyframe(-150.0, -40.0, 60.0, yaw_deg=30.0)
    assert ed.shot is not None and ed.selected == 1
    plans = ed.wait()
    # no targets yet: ours is not planned and says why; the baseline is
    assert plans["ours"] is None and "no target" in ed.plan_errors["ours"] and plans["ang"] is not None
    assert {w.keyframe for w in ed.warnings if w.source == "editor"} == {0, 1}
    ed.add_keyframe(-120.0, 20.0, index=1)
    assert [round(kf.position[0]) for kf in ed.keyframes] == [-200, -120, -150]
    ed.reorder(1, 2)
    assert [round(kf.position[0]) for kf in ed.keyframes] == [-200, -150, -120] and ed.selected == 2
    ed.delete(0)
    assert [round(kf.position[0]) for kf in ed.keyframes] == [-150, -120]


def test_bad_arguments_raise_value_errors_and_change_nothing(make_editor, shot):
    ed = make_editor(shot)
    with pytest.raises(ValueError, match="move: north_m must be a finite number"):
        ed.move(0, north_m=float("nan"))
    with pytest.raises(ValueError, match="index 7 is out of range"):
        ed.move(7, north_m=1.0)
    with pytest.raises(ValueError, match="below the vehicle's min_altitude"):
        ed.set_altitude(0, -50.0)
    with pytest.raises(ValueError, match="duplicates keyframe 0"):
        p = shot.keyframes[0].position
        ed.move(1, north_m=p[0], east_m=p[2], up_m=p[1])
    assert ed.version == 0 and ed.shot == shot and not ed.can_undo


def test_planner_warnings_are_shown_next_to_their_keyframe(make_editor, scene, shot):
    ed = make_editor(shot)
    ed.wait()
    assert not [w for w in ed.warnings if w.source == "ours"]
    tower = shot.keyframes[1].target
    # 12 m from a 40 m tall tower: it cannot be framed whole from keyframe 1
    ed.move(1, north_m=tower.center[0] - 12.0 - tower.radius, east_m=tower.center[2], up_m=tower.center[1])
    ed.wait()
    near = ed.warnings_of(1)
    assert any(w.source == "ours" and "cannot be framed whole" in w.message for w in near), ed.warnings
    assert not any("cannot be framed whole" in w.message for k in (0, 2) for w in ed.warnings_of(k))


def test_keyframes_and_paths_too_close_to_a_building_are_warned_about(make_editor, scene, shot):
    from studykit.scene import distance

    ed = make_editor(shot)
    tower = shot.keyframes[1].target
    # 1.5 m out from the tower's surface, on the side facing the keyframe
    p = tower.center + np.array([-tower.radius - 3.0, 0.0, 0.0])
    q = distance.nearest(scene, p).point[0]
    p = q + (p - q) / np.linalg.norm(p - q) * 1.5
    assert distance.nearest(scene, p).distance[0] == pytest.approx(1.5, abs=0.05)
    ed.move(1, north_m=p[0], east_m=p[2], up_m=p[1])
    ed.wait()
    ed.wait_traces()
    deadline = time.monotonic() + 30
    while not any("closer than the clearance" in w.message for w in ed.warnings_of(1)) and time.monotonic() < deadline:
        time.sleep(0.05)  # the keyframe check runs beside the traces
    near = [w for w in ed.warnings_of(1) if w.source == "editor" and "closer than the clearance" in w.message]
    assert near and "water_tower" in near[0].message, ed.warnings
    assert not any("closer than the clearance" in w.message for w in ed.warnings_of(0) + ed.warnings_of(2)
                   if w.source == "editor")


@pytest.mark.parametrize(("message", "expected"), [
    ("shot 's': keyframe 2: target 'x' (40.0 m tall) cannot be framed whole", 2),
    ("shot 's', method 'ours': the target leaves the image between stages, first at t = 0.00 s (3% ...)", 0),
    ("shot 's': something about the whole shot", None),
])
def test_warning_to_keyframe_mapping(shot, message, expected):
    from studykit.planner import PlannerOptions, plan

    traj = plan(shot, "ang", PlannerOptions(N=20))
    assert _replan.keyframe_of_warning(message, shot, traj) == expected
    # a time at the end of the shot belongs to the last keyframe
    end = f"first at t = {traj.end_time:.2f} s"
    assert _replan.keyframe_of_warning(end, shot, traj) == len(shot.keyframes) - 1


def test_preview_of_keyframes_and_of_the_trajectory(make_editor, shot):
    ed = make_editor(shot, preview_resolution=(160, 90))
    ed.wait()
    ed.select(0)
    a = ed.preview_image()
    assert a.shape == (90, 160, 3) and a.dtype == np.uint8
    ed.select(2)
    assert np.abs(ed.preview_image().astype(int) - a).mean() > 5
    traj = ed.plans["ours"]
    ed.scrub(traj.end_time / 2)
    pose = ed.preview_pose
    smp = traj.sample([traj.end_time / 2])
    np.testing.assert_allclose(pose.position, smp.position[0])
    # set a keyframe from the preview camera, then add one there
    ed.set_from_preview(1)
    kf = ed.keyframes[1]
    np.testing.assert_allclose(kf.position, smp.position[0])
    assert kf.yaw == pytest.approx(float(smp.camera_yaw[0])) and kf.pitch == pytest.approx(float(smp.camera_pitch[0]))
    ed.wait()
    ed.scrub(ed.plans["ours"].end_time * 0.9)
    k = ed.add_from_preview()
    assert k == 2 and len(ed.keyframes) == 4  # between keyframe 1 and the last one


def test_box_on_the_preview_identifies_that_keyframes_target(make_editor, scene, shot):
    from studykit.render import projected_target_box

    ed = make_editor(shot)
    ed.set_target(1, None)
    assert ed.keyframes[1].target is None
    kf = ed.keyframes[1]
    tower = shot.keyframes[1].target
    box = projected_target_box(tower, kf.position, kf.yaw, kf.pitch, shot.fov_y, shot.aspect)
    found = ed.identify_target(1, box)
    assert found.object_id == scene.object_by_name("water_tower").id
    # the fitted cylinder is the tower's, to the ray grid's resolution (a few metres at 150 m)
    assert np.linalg.norm(found.center[[0, 2]] - tower.center[[0, 2]]) < 3.0
    assert ed.keyframes[1].target_box == pytest.approx(box)
    assert ed.keyframes[0].target == tower  # the other keyframes keep theirs
    with pytest.raises(ValueError, match="keyframe 1 box"):
        ed.identify_target(1, (0.5, 0.5, 0.1, 0.9))


# slow only by the first import of jsonschema's format checkers inside save_session (7 s on
# the loaded 2-core machine); the browser test saves and reloads too
@pytest.mark.slow
def test_save_reloads_into_the_same_shot(make_editor, scene, shot, tmp_path):
    ed = make_editor(shot)
    ed.nudge(1, d_north_m=-7.0)
    path = ed.save(tmp_path / "designed.session.json", participant="P1")
    loaded = io.load_session(path)
    got, want = loaded.shots[0], ed.shot
    assert (got.participant, got.scene, loaded.tool) == ("P1", scene.name, "studykit.editor")
    # the same shot to the digits a session file keeps (metres to 1 µm, degrees to 1e-7°)
    np.testing.assert_allclose(got.positions, want.positions, rtol=0, atol=SESSION_TOLERANCE["m"])
    for a, b in zip(got.keyframes, want.keyframes):
        assert a.yaw_deg == pytest.approx(b.yaw_deg, abs=SESSION_TOLERANCE["deg"])
        assert a.pitch_deg == pytest.approx(b.pitch_deg, abs=SESSION_TOLERANCE["deg"])
        np.testing.assert_allclose(a.target.center, b.target.center, rtol=0, atol=SESSION_TOLERANCE["m"])


def test_export_writes_the_plan_in_every_mission_format(make_editor, shot, tmp_path):
    origin = GeoOrigin(47.3769, 8.5417, 410.0)
    ed = make_editor(shot, origin=origin)
    ed.nudge(1, d_north_m=-7.0)
    report = ed.export(tmp_path / "designed.csv")
    assert report.format == "litchi" and report.n_waypoints >= 2
    back = io.load_shot(tmp_path / "designed.csv", origin=origin)
    # the first waypoint is the plan's start, which is keyframe 0 (Litchi rounds to cm)
    np.testing.assert_allclose(back.keyframes[0].position, ed.shot.keyframes[0].position, atol=0.05)
    for suffix in (".plan", ".kmz", ".kml"):
        assert ed.export(tmp_path / f"designed{suffix}").path.stat().st_size > 0
    with pytest.raises(ValueError, match="method must be one of"):
        ed.export(tmp_path / "x.csv", method="lookat")


def test_constructor_rejects_bad_arguments(scene, shot):
    with pytest.raises(ValueError, match="baseline must be one of"):
        ShotEditor(shot, scene, baseline="spline")
    with pytest.raises(ValueError, match="scene must be a studykit Scene"):
        ShotEditor(shot, 42)
    with pytest.raises(ValueError, match="shot must be a studykit Shot or None"):
        ShotEditor("shot.json", scene)


def test_worker_runs_only_the_newest_payload_after_the_debounce():
    seen = []
    w = _replan.LatestWorker(lambda p, worker: seen.append(p), debounce_s=0.2)
    try:
        for k in range(5):
            w.submit(k)
            time.sleep(0.01)
        assert w.wait_idle(10)
        assert seen == [4]
    finally:
        w.close()
        w.join(5)


def test_a_failing_plan_job_ends_the_wait_with_its_error(make_editor, shot, monkeypatch):
    ed = make_editor(shot)
    ed.wait()

    def broken(*args):
        raise RuntimeError("solver exploded")

    monkeypatch.setattr("studykit.editor._background.plan_capturing", broken)
    ed.nudge(0, d_up_m=1.0)
    plans = ed.wait(30)
    assert plans == {"ours": None, "ang": None}
    assert "RuntimeError: solver exploded" in ed.plan_errors["ours"]
    assert any("solver exploded" in w.message and w.keyframe is None for w in ed.warnings)
