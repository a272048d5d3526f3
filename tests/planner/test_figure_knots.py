"""The Fig. 6 screen-position figure reads a plan's own keyframe knots: with via-points (a
route round a building or a shadow) the keyframes sit at other progress values than the
chord-length knots, and the chord knots put the target centre where it is not (the demo's
SIM-P04-S2 `ours` seemed to leave the frame while it stayed centred)."""

from __future__ import annotations

import math
import warnings

import numpy as np

from studykit import Keyframe, Shot, Target, metrics
from studykit.errors import StudykitWarning
from studykit.framing import reference
from studykit.pipeline.figures import _target_screen
from studykit.planner import PlannerOptions, plan
from studykit.scene import Scene, SceneObject
from tests._meshes import box


def test_screen_position_uses_the_plans_keyframe_knots():
    wv, wt = box(10.0, 20.0, 0.0, 10.0, -15.0, 15.0)
    tv, tt = box(38.0, 42.0, 0.0, 10.0, -2.0, 2.0)
    gv = np.array([[-200.0, 0.0, -200.0], [200.0, 0.0, -200.0], [200.0, 0.0, 200.0], [-200.0, 0.0, 200.0]])
    scene = Scene(np.concatenate([gv, wv, tv]), np.concatenate([[[0, 2, 1], [0, 3, 2]], wt + 4, tt + 12]),
                  np.array([0, 0] + [1] * 12 + [2] * 12),
                  [SceneObject(0, "ground", "ground", (0.4, 0.5, 0.3)), SceneObject(1, "wall", "building", (0.8, 0.7, 0.6)),
                   SceneObject(2, "tower", "tower", (0.6, 0.6, 0.6))], name="wall")
    target = Target(center=[40.0, 5.0, 0.0], radius=2.0 * math.sqrt(2.0), height=10.0, name="tower", object_id=2)
    shot = Shot(keyframes=tuple(Keyframe(position=[0.0, 5.0, z], yaw=math.atan2(-z, 40.0), pitch=0.0, target=target)
                                for z in (-40.0, 40.0)), shot_id="wall")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StudykitWarning)
        traj = plan(shot, "ours", PlannerOptions(N=20, clearance_m=2.0), scene=scene)
    knots = metrics.keyframe_knots(traj)
    assert traj.stats["scene_via_points"] and not np.allclose(knots, reference.chord_knots(shot.positions))
    t, u, v, theta = _target_screen(traj, 15.0)
    # the centre the figure draws is the metric's: the target spline on the plan's own knots
    smp = traj.resample(15.0)
    want = reference.target_spline(shot, knots=knots)(smp.theta)[:, 0:3]
    from studykit.geometry import project, world_to_view

    wu, wv_ = project(world_to_view(want, smp.position, smp.camera_yaw, smp.camera_pitch), shot.fov_y, shot.aspect)
    np.testing.assert_allclose(u, wu, atol=1e-12)
    np.testing.assert_allclose(v, wv_, atol=1e-12)
    assert np.nanmax(np.abs(u)) <= 1.0  # fully visible plan: its centre is on screen
