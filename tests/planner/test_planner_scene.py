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
from tests._meshes import box as _box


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


# --- the scene as per-stage linear data (corridors, sight planes): one build per shape ---------


def test_safe_corridors_keep_their_points_clear_of_the_scene(wall):
    """Every point that satisfies a segment's half-planes is ≥ clearance − cover − sample gap
    from the scene (exact open3d distances), within the corridor's reach; the segment itself,
    when clear, lies in its own corridor."""
    from studykit.scene import corridor as sc

    samples = sc.surface_sample(wall, [-60.0, 0.0, -60.0], [120.0, 0.0, 60.0], 1.0)
    a = np.array([[20.0, 20.0, -10.0], [30.0, 12.0, 25.0], [50.0, 35.0, 0.0]])
    b = a + np.array([[2.0, 0.0, 1.0], [3.0, 0.0, 0.0], [3.0, 1.0, 2.0]])
    c = 4.0
    planes = sc.safe_corridors(samples, a, b, c, n_planes=3, reach_m=15.0, cover_m=0.4)
    assert planes.shape == (3, 3, 4)
    rng = np.random.default_rng(3)
    for k in range(3):
        n, beta = planes[k, :, :3], planes[k, :, 3]
        for end in (a[k], b[k]):
            assert np.all(n @ end >= beta - 1e-9)
        p = (a[k] + b[k]) / 2 + rng.uniform(-12.0, 12.0, (4000, 3))
        inside = np.all(p @ n.T >= beta, axis=1)
        assert inside.sum() > 100
        d = sd.signed_distance(wall, p[inside])
        assert d.min() >= c - 0.4 - 1.0 / math.sqrt(3) - 1e-6


def test_corridor_rows_hold_at_the_stages_and_the_control_points_and_plans_are_clear(wall):
    """Solved with the scene's corridors: each stage's half-planes hold at its state; in the
    re-solve with the limits between the stages (midpoint_limits, the corridor row is a hull
    row) also at the three inner Bézier control points of its motion, so everywhere in the
    stage; and open3d finds the flown path clear at 30 fps."""
    from studykit import model
    from studykit.planner import ProblemInstance, scene_terms
    from studykit.planner.core import _plan_once
    from studykit.planner.stage import _BERNSTEIN_INVERSE

    opts = PlannerOptions(N=20)
    shot, exts, via = scene_terms.prepare(_shot(), "ang", opts, wall)
    assert via  # routed around the wall
    for midpoints in (False, True):
        inst = ProblemInstance(shot, "ang", opts.replace(midpoint_limits=midpoints), extensions=exts, via=via)
        traj = _plan_once(inst, None)
        q = inst.problem.split_params(inst.params)[1][:, : 4 * scene_terms.N_PLANES].reshape(opts.N + 1, -1, 4)
        dt = traj.end_time / opts.N
        for k in range(opts.N):
            pos = traj.states[k, model.STATE.position]
            assert np.all(q[k, :, :3] @ pos >= q[k, :, 3] - 1e-5), k
            if midpoints:
                vals = [traj.states[k]] + [model.step(traj.states[k], traj.inputs[k], f * dt) for f in (0.25, 0.5, 0.75)] + [traj.states[k + 1]]
                ctrl = (_BERNSTEIN_INVERSE @ np.stack(vals)[:, model.STATE.position])[1:4]  # the inner control points
                assert np.all(ctrl @ q[k, :, :3].T >= q[k, :, 3] - 1e-5), k
        assert ms.clearance(traj, wall, fps=30.0).min_m >= opts.clearance_m - 0.02


def test_one_build_serves_two_different_shots(wall):
    """The extension's key holds shapes only: a second shot (other keyframes, other
    corridors) reuses the first one's built problem."""
    from studykit.planner import ProblemInstance, scene_terms
    from studykit.planner.problem import build_count

    opts = PlannerOptions(N=20)
    first = _shot()
    second = first.with_keyframe(0, position=[0.0, 26.0, 10.0]).with_keyframe(1, position=[80.0, 18.0, -6.0])
    probs, params = [], []
    for shot in (first, second):
        s, exts, via = scene_terms.prepare(shot, "ang", opts, wall)
        inst = ProblemInstance(s, "ang", opts, extensions=exts, via=via)
        builds = build_count()
        probs.append(inst.problem)
        params.append(inst.params)
    assert probs[0] is probs[1] and build_count() == builds
    assert not np.allclose(params[0], params[1])


def test_sight_samples_sit_where_the_line_of_sight_passes_closest_to_the_scene():
    """The occlusion term's samples on a line of sight over a low wall: the closest one is
    above the wall, and the tangent plane reproduces the exact distance there; geometry of
    the target's own cylinder gets an inactive plane."""
    from studykit.planner import scene_terms as st

    world = _scene(("low wall", (36.0, 44.0, 0.0, 14.0, -20.0, 20.0)), ("tower", (77.0, 83.0, 0.0, 30.0, -3.0, 3.0)), name="low")
    cams = np.array([[0.0, 20.0, 0.0]])
    tgt = np.array([[80.0, 15.0, 0.0, 4.5, 30.0]])
    ends, reach = st._sight_lines(cams, tgt[:, 0:3], tgt[:, 3], tgt[:, 4], 2.0, st.N_LINES, np)
    ends = np.stack(ends, axis=1)
    frac, planes = st._sight_samples(world, cams, ends, reach, tgt, st.SIGHT_SAMPLES)
    pts = cams[:, None, None, :] + (reach[:, None, None, None] * frac[..., None]) * (ends[:, :, None, :] - cams[:, None, None, :])
    lin = np.sum(planes[..., :3] * pts, axis=-1) - planes[..., 3]
    exact = sd.signed_distance(world, pts.reshape(-1, 3)).reshape(lin.shape)
    active = planes[..., 3] > -1e2
    np.testing.assert_allclose(lin[active], exact[active], atol=0.05)
    centre = pts[0, 0][np.argmin(exact[0, 0])]
    assert 34.0 <= centre[0] <= 46.0  # the closest sample of the centre line is over the wall
    # samples whose nearest geometry is the tower (the target's own cylinder) make no cost
    near = sd.nearest(world, pts.reshape(-1, 3)).point.reshape(pts.shape)
    own = st._own(np.broadcast_to(tgt[:, None, None, :], pts.shape[:-1] + (5,)), near)
    assert np.all(~active[own])


def test_a_keyframe_between_the_clearance_and_the_pad_stays_feasible(wall):
    """A keyframe 4.5 m from the wall (clear of the 4 m clearance, inside the corridor's 1 m
    pad) keeps its stage feasible: the plane passes through it, and the plan is clear."""
    from studykit.scene import corridor as sc

    samples = sc.surface_sample(wall, [-60.0, 0.0, -60.0], [120.0, 0.0, 60.0], 1.0)
    a = np.array([[31.5, 20.0, 0.0]])  # 4.5 m in front of the wall's face at x = 36
    planes = sc.safe_corridors(samples, a, a, 5.0, n_planes=3, cover_m=0.4, min_clearance_m=4.0)
    assert np.all(planes[0, :, :3] @ a[0] >= planes[0, :, 3] - 1e-9)
    strict = sc.safe_corridors(samples, a, a, 5.0, n_planes=3, cover_m=0.4)
    assert np.any(strict[0, :, :3] @ a[0] < strict[0, :, 3] - 0.4)  # without it, the keyframe is cut off
    shot = _shot().with_keyframe(1, position=[31.5, 20.0, 0.0])
    traj = plan(shot, "ang", PlannerOptions(N=20), scene=wall)
    assert ms.clearance(traj, wall, fps=30.0).min_m >= 4.0 - 0.02


def test_a_pushed_out_keyframe_leaves_the_route_search_its_pad(wall):
    """A keyframe 2 m in front of the wall, pushed out only to clearance + 0.5 m, sits on the
    route search's own pad (clearance + pad_m): the search finds the reference next to it
    blocked in every round. Pushed out beyond that pad too, the route around the wall is found
    and stays clear, with the moved keyframe a knot of it."""
    shot = _shot().with_keyframe(0, position=[34.0, 20.0, 0.0])  # 2 m from the face at x = 36
    grid = sd.distance_grid(wall, [-25.0, 0.0, -60.0], [105.0, 60.0, 60.0], 2.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StudykitWarning)
        on_pad = fr.push_out(shot, wall, 4.0)
        with pytest.warns(StudykitWarning, match=r"keyframe 0 was 2\.00 m from 'wall' .* to 5\.00 m from the scene"):
            moved = fr.push_out(shot, wall, 4.0, pad_m=0.5)
    with pytest.raises(PlanningError, match=r"segment 0.*'wall'"):
        fr.collision_free_via(on_pad, wall, grid, clearance_m=4.0, pad_m=0.5)
    assert sd.signed_distance(wall, moved.positions[:1])[0] >= 4.0 + 0.5
    via = fr.collision_free_via(moved, wall, grid, clearance_m=4.0, pad_m=0.5)
    assert set(via) == {0}
    pts, _, _ = fr.path_clearance(moved, grid, via)
    assert sd.signed_distance(wall, pts).min() >= 4.0
    np.testing.assert_allclose(pts[0], moved.positions[0])
    np.testing.assert_allclose(moved.positions[1], shot.positions[1])


def test_a_keyframe_inside_the_route_search_margin_is_named_or_pushed_beyond_it(wall):
    """A keyframe 4.2 m from the wall is allowed (clearance 4 m) but sits inside the route
    search's margin (4 + 0.5 m) while its segment must be routed round the wall: the error says
    which keyframe to move and how far; with push_out_keyframes it is moved beyond the margin
    (a warning) and the plan keeps the clearance by open3d's exact distances at 30 fps."""
    shot = _shot().with_keyframe(0, position=[31.8, 20.0, 0.0])  # 4.2 m in front of the face at x = 36
    with pytest.raises(PlanningError, match=r"keyframe 0 \(4\.20 m from 'wall'\).*at least 4\.5 m away.*push_out_keyframes=True"):
        plan(shot, "ang", PlannerOptions(N=20), scene=wall)
    with pytest.warns(StudykitWarning, match=r"keyframe 0 was 4\.20 m from 'wall'"):
        traj = plan(shot, "ang", PlannerOptions(N=20, push_out_keyframes=True), scene=wall)
    moved = traj.shot.positions[0]
    assert sd.signed_distance(wall, moved[None])[0] >= 4.5
    np.testing.assert_allclose(traj.shot.positions[1], shot.positions[1])
    assert ms.clearance(traj, wall, fps=30.0).min_m >= 4.0 - 0.02


@pytest.mark.slow
def test_a_keyframe_pushed_out_of_an_example_building_plans_for_every_method():
    """The case of SIM-P15-S1 (keyframe 0 1.23 m from 'building_2_2_21' in 'riverside'), made
    small: a keyframe 1.5 m from that building's face, the next one above its far side, so the
    route search has to leave the pushed keyframe and cross the roof. Every method plans, and
    open3d's exact distances at 30 fps keep the clearance."""
    from studykit import scene as scene_mod

    scene = scene_mod.example("riverside")
    building = scene.object_by_name("building_2_2_21")
    lo, hi = scene.bounding_box(building.id)
    mid = (lo + hi) / 2
    target = scene.bounding_cylinder(building.id)

    def keyframe(p):
        d = target.center - p
        return Keyframe(position=p, yaw=math.atan2(d[2], d[0]), pitch=math.atan2(d[1], math.hypot(d[0], d[2])), target=target)

    near = np.array([hi[0] + 1.5, 0.6 * hi[1], mid[2]])  # in front of the building's +x face
    above = np.array([lo[0] - 5.0, hi[1] + 12.0, mid[2]])  # over its far side
    shot = Shot(keyframes=(keyframe(near), keyframe(above)), shot_id="near-building")
    d0 = sd.nearest(scene, near)
    assert 1.0 < d0.distance[0] < 2.0 and d0.object_names(scene)[0] == "building_2_2_21"
    options = PlannerOptions(N=20, push_out_keyframes=True)
    with pytest.raises(ShotError, match=r"keyframe 0 .* is 1\.50 m from scene object 'building_2_2_21'"):
        plan(shot, "ang", PlannerOptions(N=20), scene=scene)
    for method in ("ours", "ours-cf", "ang", "lookat"):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            traj = plan(shot, method, options, scene=scene)
        assert any("keyframe 0 was 1.50 m from 'building_2_2_21'" in str(w.message) for w in caught), method
        assert traj.stats["scene_via_points"], method  # the route search ran from the pushed keyframe
        cl = ms.clearance(traj, scene, fps=30.0)
        assert cl.min_m >= options.clearance_m - 0.02, (method, cl.min_m, cl.object_name)
        start = traj.resample(30.0).position[0]
        assert sd.signed_distance(scene, start[None])[0] >= options.clearance_m  # the moved keyframe, not the old one


def test_the_occlusion_term_asks_only_towards_keyframes_that_see_their_target():
    # linear in progress between the keyframes' flags (1: sees its target, 0: hidden)
    from studykit.planner.scene_terms import SceneExtension

    ext = SceneExtension(None, None, 4.0, 1.0, True, 2.0, keyframe_sight=[1.0, 0.0, 1.0])
    np.testing.assert_allclose(ext.stage_sight([0.0, 10.0, 20.0], [0.0, 5.0, 10.0, 15.0, 20.0]), [1.0, 0.5, 0.0, 0.5, 1.0])
    assert np.all(SceneExtension(None, None, 4.0, 1.0, True, 2.0).stage_sight([0.0, 1.0], [0.0, 0.5]) == 1.0)
    # the flag survives replace() (the re-solves linearise around the plan with it)
    np.testing.assert_array_equal(ext.replace(boost=np.ones(3)).keyframe_sight, [1.0, 0.0, 1.0])


def _shadow_shot(z_end: float) -> tuple[Scene, Shot]:
    """A 10 m high wall (x 10..20, |z| < 15) between a path along x = 0 and a tower at x = 40
    (the sightline tests' geometry): from z = ±40 the tower is in view, from the middle not."""
    scene = _scene(("wall", (10.0, 20.0, 0.0, 10.0, -15.0, 15.0)), ("tower", (38.0, 42.0, 0.0, 10.0, -2.0, 2.0)), name="shadow")
    target = Target(center=[40.0, 5.0, 0.0], radius=2.0 * math.sqrt(2.0), height=10.0, name="tower", object_id=2)
    kfs = tuple(Keyframe(position=[0.0, 5.0, z], yaw=math.atan2(-z, 40.0), pitch=0.0, target=target) for z in (-40.0, z_end))
    return scene, Shot(keyframes=kfs, shot_id="shadow")


def test_prepare_moves_the_reference_out_of_a_shadow_the_keyframes_do_not_stand_in():
    from studykit.planner import scene_terms

    scene, shot = _shadow_shot(40.0)
    opts = PlannerOptions(N=20, clearance_m=2.0)
    _, (ext,), via = scene_terms.prepare(shot, "ours", opts, scene)
    assert ext.occlusion and np.array_equal(ext.keyframe_sight, [1.0, 1.0])
    assert 0 in via and len(via[0]) > 0  # the shadow in the middle is flown round
    # ang has no occlusion term, so no via-points for the view either (its path is clear)
    _, (ext_ang,), via_ang = scene_terms.prepare(shot, "ang", opts, scene)
    assert not ext_ang.occlusion and via_ang == {}


def test_prepare_leaves_the_occlusion_term_out_when_no_keyframe_sees_its_target():
    from studykit.planner import scene_terms

    scene, shot = _shadow_shot(40.0)
    # both keyframes in the wall's shadow (z = -5 and 5, behind it): the user framed it hidden
    hidden = shot.replace(keyframes=tuple(k.replace(position=np.array([0.0, 5.0, z])) for k, z in zip(shot.keyframes, (-5.0, 5.0))))
    assert np.all(scene_terms.keyframe_hidden(hidden, scene) > 0.2)
    _, (ext,), via = scene_terms.prepare(hidden, "ours", PlannerOptions(N=20, clearance_m=2.0), scene)
    assert not ext.occlusion and ext.keyframe_sight is None and via == {}


def test_ours_flies_round_the_shadow_that_hides_the_target_from_the_straight_path():
    # scene-free, the path runs through the wall's shadow; scene-aware, ours keeps the tower
    # in view (the metric's own occlusion test at 30 fps) with its keyframes where they were
    scene, shot = _shadow_shot(40.0)
    opts = PlannerOptions(N=20, clearance_m=2.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StudykitWarning)
        free = plan(shot, "ours", opts)
        aware = plan(shot, "ours", opts, scene=scene)
    occ_free, occ_aware = ms.occlusion(free, scene), ms.occlusion(aware, scene)
    assert occ_free.occluded.mean() > 0.2
    assert occ_aware.occluded.mean() <= 0.05
    # it starts at the first keyframe; the end is soft in the contouring formulation (the
    # lag error's weight): within a metre of the last
    np.testing.assert_allclose(aware.states[0, 0:3], shot.positions[0], atol=1e-6)
    assert np.linalg.norm(aware.states[-1, 0:3] - shot.positions[-1]) < 1.0
    assert ms.clearance(aware, scene).min_m >= 2.0 - 0.02
