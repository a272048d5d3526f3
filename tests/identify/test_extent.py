"""How far a target reaches (issue 14): a face seen head-on gives the paper's hit cylinder a
bad IoU; the whole object (ids) or the completion from more views (no ids) fixes it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from studykit.errors import IdentifyError
from studykit.identify import EXTENTS, complete_cylinder, cylinder_iou, identify, object_cylinder, projected_box

FOV = math.radians(50)
RES = (160, 90)


def _box_of(scene, k, kf):
    lo, hi = scene.boxes[k - 1]
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    return projected_box(corners, kf, FOV, RES[0] / RES[1])


@pytest.fixture(scope="module")
def with_vertices(box_scene):
    class WithVertices(box_scene):
        """The box scene with ``object_vertices`` (what studykit.scene.Scene offers)."""

        def object_vertices(self, k):
            return self.vertices[np.unique(self.triangles[self.triangle_object == k])]

    return WithVertices


@pytest.fixture(scope="module")
def head_on(aim, shot_of):
    """One keyframe 60 m in front of the x = −5 face of a 10 × 20 × 10 m building, level with
    its middle: the rays see that face only."""
    return shot_of([aim([-65.0, 10.0, -10.0], [0.0, 10.0, -10.0]), aim([-64.0, 11.0, -9.0], [0.0, 10.0, -10.0])])


def test_head_on_face_gives_the_paper_cylinder_a_bad_iou(two_buildings, head_on):
    boxes = [_box_of(two_buildings, 1, kf) for kf in head_on.keyframes]
    res = identify(head_on, two_buildings, boxes, spacing=0.4, extent="hits")
    truth = two_buildings.true_cylinder(1)
    # a face of width a: radius a/2 instead of a/√2, centre a/2 in front: IoU below 0.5
    assert cylinder_iou(res.shot.keyframes[0].target, truth) < 0.5
    assert res.candidates[res.assigned[0]].extent == "hits"


def test_object_ids_give_the_whole_object(with_vertices, head_on):
    scene = with_vertices([((-5, 0, -15), (5, 20, -5)), ((-5, 0, 5), (5, 20, 15))])
    boxes = [_box_of(scene, 1, kf) for kf in head_on.keyframes]
    res = identify(head_on, scene, boxes, spacing=0.4)  # extent="auto" → "object"
    c = res.candidates[res.assigned[0]]
    assert c.extent == "object" and c.target.object_id == 1
    assert cylinder_iou(c.target, scene.true_cylinder(1)) == pytest.approx(1.0, abs=1e-9)
    assert cylinder_iou(c.hits_target, scene.true_cylinder(1)) < 0.5


def test_without_ids_the_views_complete_the_object_not_its_neighbour(box_scene, head_on):
    scene = box_scene([((-5, 0, -15), (5, 20, -5)), ((-5, 0, 5), (5, 20, 15))], with_objects=False)
    boxes = [_box_of(scene, 1, kf) for kf in head_on.keyframes]
    res = identify(head_on, scene, boxes, spacing=0.4, object_ids=False)  # no object_vertices → "views"
    c = res.candidates[res.assigned[0]]
    assert c.extent == "views"
    truth = scene.true_cylinder(1)
    assert cylinder_iou(c.target, truth) > 0.85
    assert cylinder_iou(c.hits_target, truth) < 0.5
    # the neighbour 10 m away (across the "street") stays out
    assert c.target.radius < 1.2 * truth.radius


def test_complete_cylinder_reaches_down_to_the_ground(box_scene, aim):
    # only the top half of a face is seen (a wall in front hides the rest): the completion
    # from more views finds the foot, and the cylinder stands on the ground
    scene = box_scene([((-5, 0, -5), (5, 20, 5))], with_objects=False)
    kf = aim([-40.0, 15.0, 0.0], [0.0, 15.0, 0.0])
    face = np.array([[-5.0, y, z] for y in np.linspace(10, 20, 30) for z in np.linspace(-5, 5, 30)])
    box = projected_box(face, kf, FOV, RES[0] / RES[1])
    target, points = complete_cylinder(scene, face, [(kf, box, FOV, RES[0] / RES[1])], spacing=0.4)
    assert target.bottom[1] == pytest.approx(0.0, abs=0.5) and target.top[1] == pytest.approx(20.0, abs=0.5)
    assert cylinder_iou(target, scene.true_cylinder(1)) > 0.85


def test_bad_extent_and_object_extent_without_ids_raise(two_buildings, head_on):
    assert EXTENTS == ("auto", "hits", "object", "views")
    boxes = [_box_of(two_buildings, 1, kf) for kf in head_on.keyframes]
    with pytest.raises(IdentifyError, match="extent must be one of"):
        identify(head_on, two_buildings, boxes, extent="whole")
    with pytest.raises(IdentifyError, match="use extent='views'"):
        identify(head_on, two_buildings, boxes, spacing=0.4, extent="object")
    with pytest.raises(IdentifyError, match="use extent='views'"):
        object_cylinder(two_buildings, 1)


def test_paper_rule_keeps_working_with_whole_objects(with_vertices, head_on):
    scene = with_vertices([((-5, 0, -15), (5, 20, -5)), ((-5, 0, 5), (5, 20, 15))])
    boxes = [_box_of(scene, 1, kf) for kf in head_on.keyframes]
    res = identify(head_on, scene, boxes, spacing=0.4, assign="paper")
    assert res.shot.keyframes[0].target.object_id == 1
    assert cylinder_iou(res.shot.keyframes[0].target, scene.true_cylinder(1)) == pytest.approx(1.0, abs=1e-9)
