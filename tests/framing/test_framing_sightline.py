"""sight_via against analytic geometry: a 10 m high wall (x 10..20, |z| < 15) between a
reference path along x = 0 and a target tower at x = 40. From the keyframes at z = ±40 the
tower is in view (their lines of sight cross x = 10..20 at |z| > 20); from the middle of the
path the wall hides it, and from 15 m higher it does not (the ray to the lowest sample the test
uses, 1.5 m up the tower, crosses x = 20 above the wall's top)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from studykit import Keyframe, Shot, Target
from studykit.framing import reference
from studykit.framing.sightline import sight_via
from studykit.scene import Scene, SceneObject
from studykit.scene import distance as sd
from studykit.scene.sight import hidden_fraction
from tests._meshes import box as _box


@pytest.fixture(scope="module")
def scene():
    wv, wt = _box(10.0, 20.0, 0.0, 10.0, -15.0, 15.0)
    tv, tt = _box(38.0, 42.0, 0.0, 10.0, -2.0, 2.0)
    gv = np.array([[-200.0, 0.0, -200.0], [200.0, 0.0, -200.0], [200.0, 0.0, 200.0], [-200.0, 0.0, 200.0]])
    gt = np.array([[0, 2, 1], [0, 3, 2]])
    obj = np.array([0, 0] + [1] * 12 + [2] * 12)
    objects = [SceneObject(0, "ground", "ground", (0.4, 0.5, 0.3)), SceneObject(1, "wall", "building", (0.8, 0.7, 0.6)),
               SceneObject(2, "tower", "tower", (0.6, 0.6, 0.6))]
    return Scene(np.concatenate([gv, wv, tv]), np.concatenate([gt, wt + 4, tt + 12]), obj, objects, name="wall")


def _shot() -> Shot:
    target = Target(center=[40.0, 5.0, 0.0], radius=2.0 * math.sqrt(2.0), height=10.0, name="tower", object_id=2)
    kfs = tuple(Keyframe(position=[0.0, 5.0, z], yaw=math.atan2(-z, 40.0), pitch=0.0, target=target) for z in (-40.0, 40.0))
    return Shot(keyframes=kfs, shot_id="wall")


def _hidden_along(shot, scene, via, n=41):
    r = reference.route(shot, via or None)
    theta = np.linspace(0.0, r.length, n)
    cams = reference.path_spline(shot, r)(theta)
    tgt = reference.target_spline(shot, knots=r.keyframe_knots)(theta)
    return hidden_fraction(scene, cams, tgt), cams


def test_the_reference_is_moved_out_of_the_walls_shadow(scene):
    shot = _shot()
    before, _ = _hidden_along(shot, scene, {})
    assert before.max() > 0.9  # the straight path is in the shadow in the middle
    via = sight_via(shot, scene, {}, free_m=5.0)
    assert set(via) == {0} and len(via[0]) > 0
    # the via-points keep the clearance they were asked for, and none is below the ground
    assert np.all(sd.signed_distance(scene, via[0]) >= 5.0) and np.all(via[0][:, 1] > 0.5)
    after, cams = _hidden_along(shot, scene, via)
    assert after.max() <= 0.2 < before.max()
    # the keyframes stay where they were, and the path still passes through them
    np.testing.assert_allclose(cams[[0, -1]], shot.positions, atol=1e-9)


def test_nothing_moves_where_the_keyframes_do_not_ask(scene):
    shot = _shot()
    assert sight_via(shot, scene, {}, free_m=5.0, keyframe_weight=[0.0, 0.0]) == {}
    # existing via-points of a segment are kept when nothing is to be moved
    kept = {0: np.array([[-10.0, 30.0, 0.0]])}
    out = sight_via(shot, scene, kept, free_m=5.0, keyframe_weight=[0.0, 0.0])
    np.testing.assert_array_equal(out[0], kept[0])


def test_a_shadow_no_shift_can_leave_is_left_to_the_optimiser(scene):
    # free_m larger than any shifted point can keep from the ground: no shift qualifies
    assert sight_via(_shot(), scene, {}, free_m=500.0) == {}


def test_a_target_switch_is_not_flown_round(scene):
    # between keyframes on different targets the planner frames an interpolated cylinder that
    # stands between the two objects: no detour is made for it
    shot = _shot()
    other = Target(center=[40.0, 5.0, 30.0], radius=2.0, height=10.0, name="other")
    switched = shot.replace(keyframes=(shot.keyframes[0], shot.keyframes[1].replace(target=other)))
    assert sight_via(switched, scene, {}, free_m=5.0) == {}
