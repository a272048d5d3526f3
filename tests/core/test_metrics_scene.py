"""Scene metrics against analytic geometry: a camera sliding sideways past a 10 m cube that
stands between it and a target cylinder (the scene tests' box scene, rebuilt here)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from studykit import Keyframe, Shot, Target, metrics, model
from studykit.metrics import scene as ms
from studykit.scene import Scene, SceneObject
from studykit.shot import Trajectory
from tests._meshes import box as _box


@pytest.fixture(scope="module")
def scene():
    """Ground at y = 0, a cube x 10..20, y 0..10, z -5..5 (the occluder), a target tower
    x 38..42, y 0..10, z -2..2."""
    cv, ct = _box(10.0, 20.0, 0.0, 10.0, -5.0, 5.0)
    tv, tt = _box(38.0, 42.0, 0.0, 10.0, -2.0, 2.0)
    gv = np.array([[-100.0, 0.0, -100.0], [100.0, 0.0, -100.0], [100.0, 0.0, 100.0], [-100.0, 0.0, 100.0]])
    gt = np.array([[0, 2, 1], [0, 3, 2]])
    v = np.concatenate([gv, cv, tv])
    t = np.concatenate([gt, ct + 4, tt + 12])
    obj = np.array([0, 0] + [1] * 12 + [2] * 12)
    objects = [SceneObject(0, "ground", "ground", (0.4, 0.5, 0.3)), SceneObject(1, "cube", "building", (0.8, 0.7, 0.6)),
               SceneObject(2, "tower", "tower", (0.6, 0.6, 0.6))]
    return Scene(v, t, obj, objects, name="occluder")


def _slide(z_end: float = 40.0, duration: float = 4.0, n: int = 20) -> Trajectory:
    """Constant velocity from (0, 5, 0) to (0, 5, z_end), camera looking at the target."""
    target = Target(center=[40.0, 5.0, 0.0], radius=2.0 * math.sqrt(2.0), height=10.0, name="tower", object_id=2)
    kfs = tuple(Keyframe(position=[0.0, 5.0, z], yaw=math.atan2(-z, 40.0), pitch=0.0, target=target) for z in (0.0, z_end))
    shot = Shot(keyframes=kfs, shot_id="slide")
    t = np.linspace(0.0, duration, n + 1)
    v = z_end / duration
    states = np.stack([model.hover_state([0.0, 5.0, v * ti], quad_yaw=math.atan2(-v * ti, 40.0)) for ti in t])
    states[:, model.STATE.velocity] = (0.0, 0.0, v)
    return Trajectory(t=t, states=states, inputs=np.zeros((n, model.N_INPUT)), theta=v * t, theta_rate=np.full(n + 1, v),
                      progress_input=np.zeros(n), method="test", shot=shot)


def test_hidden_fraction_follows_the_occluder(scene):
    # a sample (z_t on the cylinder) is hidden while the ray crosses x = 20 at |z| < 5, i.e.
    # z_cam < 10 - z_t (similar triangles, target at x = 40): all hidden below z = 10 - 2.83,
    # none above 10 + 2.83 (tangent rays only graze the cube's far edge)
    cams = np.array([[0.0, 5.0, z] for z in (0.0, 5.0, 14.0, 25.0)])
    tg = np.tile([40.0, 5.0, 0.0, 2.0 * math.sqrt(2.0), 10.0], (4, 1))
    frac = ms.hidden_fraction(scene, cams, tg)
    assert frac[0] > 0.95 and frac[1] > 0.95
    assert frac[2] == 0.0 and frac[3] == 0.0


def test_occluded_share_of_a_slide(scene):
    traj = _slide()
    occ = ms.occlusion(traj, scene, fps=30.0)  # 121 frames
    # occluded (> 20 % hidden) while z_cam < about 10 m of the 40 m: between 7.2 and 12.8 m
    assert 7.17 / 40 <= occ.share <= 12.83 / 40
    row = metrics.summary(traj, fps=30.0, scene=scene)
    assert row["occluded_share"] == pytest.approx(occ.share)
    assert row["keyframes_unoccluded"] is False  # the first keyframe looks straight at the cube
    assert row["visible_unoccluded_share"] <= 1.0 - occ.share + 1e-12


def test_clearance_is_the_exact_distance(scene):
    traj = _slide()
    cl = ms.clearance(traj, scene, fps=30.0)
    # the camera runs along x = 0 at y = 5: the ground is 5 m below, the cube's face 10 m
    # ahead; the smallest distance is the ground's 5 m, reached everywhere (first frame)
    assert cl.min_m == pytest.approx(5.0, abs=1e-4)
    assert cl.object_name == "ground"
    np.testing.assert_allclose(cl.distance_m, 5.0, atol=1e-4)
    with pytest.raises(ValueError, match="scene must be a studykit.scene.Scene"):
        ms.clearance(traj, "riverside")
