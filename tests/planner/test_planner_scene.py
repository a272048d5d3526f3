"""Scene-aware planning on small analytic scenes: the route around a wall, the named errors,
and a small-N plan through a building that becomes clear."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from studykit import Keyframe, Shot, Target
from studykit.errors import PlanningError, ShotError, StudykitWarning
from studykit.framing import route as fr
from studykit.metrics import scene as ms
from studykit.planner import PlannerOptions, plan
from studykit.scene import Scene, SceneObject
from studykit.scene import distance as sd


def _box(x0, x1, y0, y1, z0, z1):
    v = np.array([[x, y, z] for x in (x0, x1) for y in (y0, y1) for z in (z0, z1)], dtype=float)
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]  # wound outwards
    return v, np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])


def _scene(*boxes, name="walls") -> Scene:
    gv = np.array([[-300.0, 0.0, -300.0], [300.0, 0.0, -300.0], [300.0, 0.0, 300.0], [-300.0, 0.0, 300.0]])
    verts, tris, obj = [gv], [np.array([[0, 2, 1], [0, 3, 2]])], [0, 0]
    objects = [SceneObject(0, "ground", "ground", (0.4, 0.5, 0.3))]
    n = 4
    for i, (label, b) in enumerate(boxes, start=1):
        v, t = _box(*b)
        verts.append(v)
        tris.append(t + n)
        obj += [i] * len(t)
        n += len(v)
        objects.append(SceneObject(i, label, "building", (0.8, 0.7, 0.6)))
    return Scene(np.concatenate(verts), np.concatenate(tris), np.array(obj), objects, name=name)


@pytest.fixture(scope="module")
def wall():
    """A wall 8 m thick, 30 m high, 40 m wide across the straight line between the keyframes."""
    return _scene(("wall", (36.0, 44.0, 0.0, 30.0, -20.0, 20.0)))


def _shot(z_mid: float = 0.0) -> Shot:
    target = Target(center=[40.0, 15.0, 60.0], radius=4.0, height=30.0, name="far tower")
    kfs = (
        Keyframe(position=[0.0, 20.0, 0.0], yaw=math.atan2(60.0, 40.0), pitch=math.radians(-5), target=target),
        Keyframe(position=[80.0, 20.0, z_mid], yaw=math.atan2(60.0, -40.0), pitch=math.radians(-5), target=target),
    )
    return Shot(keyframes=kfs, shot_id="through-wall")


def test_route_goes_around_the_wall(wall):
    shot = _shot()
    grid = sd.distance_grid(wall, [-25.0, 0.0, -60.0], [105.0, 60.0, 60.0], 2.0)
    pts, d, _ = fr.path_clearance(shot, grid)
    assert d.min() < 0  # the straight reference runs through the wall
    via = fr.collision_free_via(shot, wall, grid, clearance_m=4.0, pad_m=0.5)
    assert set(via) == {0} and len(via[0]) >= 1
    pts, d, _ = fr.path_clearance(shot, grid, via)
    assert d.min() >= 4.5 - 1e-6
    # exactly, on the spline through keyframes and via-points: clear, and the keyframes stay knots
    assert sd.signed_distance(wall, pts).min() >= 4.0
    np.testing.assert_allclose(pts[0], shot.positions[0])
    np.testing.assert_allclose(pts[-1], shot.positions[-1])


def test_keyframe_too_close_names_keyframe_object_and_distance(wall):
    shot = _shot().with_keyframe(1, position=[46.0, 20.0, 0.0])  # 2 m from the wall's face
    with pytest.raises(ShotError, match=r"keyframe 1 .* is 2\.00 m from scene object 'wall'"):
        fr.check_keyframes(shot, wall, 4.0)
    inside = _shot().with_keyframe(1, position=[40.0, 20.0, 0.0])
    with pytest.raises(ShotError, match=r"keyframe 1 .* lies inside scene object 'wall'"):
        fr.check_keyframes(inside, wall, 4.0)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        moved = fr.push_out(shot, wall, 4.0)
    assert any(issubclass(w.category, StudykitWarning) and "was 2.00 m from 'wall'" in str(w.message) for w in caught)
    assert sd.signed_distance(wall, moved.positions[1])[0] >= 4.0
    np.testing.assert_allclose(moved.positions[0], shot.positions[0])


def test_no_route_names_the_segment_and_the_obstacle():
    closed = _scene(("long wall", (36.0, 44.0, 0.0, 200.0, -250.0, 250.0)), name="closed")
    shot = _shot()
    grid = sd.distance_grid(closed, [-25.0, 0.0, -60.0], [105.0, 60.0, 60.0], 2.0)
    with pytest.raises(PlanningError, match=r"between keyframes 0 and 1 \(segment 0\).*'long wall'"):
        fr.collision_free_via(shot, closed, grid, clearance_m=4.0, search_margin_m=40.0)


@pytest.mark.slow
def test_small_plan_through_a_building_becomes_clear(wall):
    shot = _shot()
    options = PlannerOptions(N=20, scene_resolution_m=2.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StudykitWarning)
        free = plan(shot, "ang", options)
        aware = plan(shot, "ang", options, scene=wall)
    assert ms.clearance(free, wall).min_m < 0  # flies through the wall
    cl = ms.clearance(aware, wall, fps=30.0)
    assert cl.min_m >= options.clearance_m - 0.05
    assert set(aware.stats["scene_via_points"]) == {0}  # routed around the wall in segment 0
    assert aware.stats["scene_min_clearance_m"] >= options.clearance_m - 0.05


def test_preflight_refuses_a_plan_closer_than_its_clearance(wall):
    from studykit import model
    from studykit.errors import FlightError
    from studykit.flight.checks import check_scene_clearance
    from studykit.shot import Trajectory

    # a straight flight at 5 m/s along x through the wall (x 36..44) at 20 m
    t = np.linspace(0.0, 16.0, 17)
    states = np.stack([model.hover_state([5.0 * ti, 20.0, 0.0]) for ti in t])
    states[:, model.STATE.velocity] = (5.0, 0.0, 0.0)
    traj = Trajectory(t=t, states=states, inputs=np.zeros((16, model.N_INPUT)), theta=5.0 * t, theta_rate=np.full(17, 5.0),
                      progress_input=np.zeros(16), method="ang", shot=_shot(), stats={"scene_clearance_m": 4.0})
    check_scene_clearance(traj)  # the plan names no scene: nothing to check against
    with pytest.raises(FlightError, match=r"passes -?\d+\.\d+ m from 'wall' in scene 'walls', closer than the 4 m"):
        check_scene_clearance(traj, scene=wall)


@pytest.mark.slow
def test_scene_benchmark_shots_are_what_their_generator_says():
    from studykit import scene as scene_mod
    from studykit.datasets import scene_shots

    shots = scene_shots.load()
    assert len(shots) >= 12
    kinds = [s.metadata["kind"] for s in shots]
    assert kinds.count("through") >= 6 and kinds.count("occluded") >= 6
    world = scene_mod.example("oldtown")
    for s in (s for s in shots if s.scene == "oldtown"):
        # every keyframe at least 6 m clear; a 'through' shot's straight line enters geometry
        assert sd.signed_distance(world, s.positions).min() >= 6.0
        line = s.positions[0] + np.linspace(0, 1, 41)[:, None] * (s.positions[1] - s.positions[0])
        if s.metadata["kind"] == "through":
            assert sd.signed_distance(world, line).min() < 0
