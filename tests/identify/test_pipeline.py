import math
import warnings

import numpy as np
import pytest

from studykit.errors import IdentifyError, StudykitWarning
from studykit.identify import (
    cast_boxes,
    cluster_hits,
    cylinder_iou,
    dbscan_parameters,
    ground_mask,
    identify,
    identify_rules,
    identify_targets,
    object_kinds,
    projected_box,
    ray_cylinder_distance,
)
from studykit.shot import Target

FOV = math.radians(50)
RES = (160, 90)


def shrink(box, f=0.8):
    u0, v0, u1, v1 = box
    cu, cv, hu, hv = (u0 + u1) / 2, (v0 + v1) / 2, (u1 - u0) / 2 * f, (v1 - v0) / 2 * f
    return (cu - hu, cv - hv, cu + hu, cv + hv)


def building_box(scene, k, kf):
    lo, hi = scene.boxes[k - 1]
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    return projected_box(corners, kf, FOV, RES[0] / RES[1])


def test_rays_through_a_box_hit_only_the_boxed_object(two_buildings, aim):
    kf = aim([-60.0, 30.0, 0.0], [0.0, 10.0, 0.0])
    box = shrink(building_box(two_buildings, 2, kf), 0.8)
    hits = cast_boxes(two_buildings, [kf], [box], FOV, RES, spacing=0.3)
    assert len(hits) > 100
    ground = ground_mask(hits, object_kinds(two_buildings))
    assert set(np.unique(hits.object_id[~ground])) == {2}
    # every hit projects back into the box
    from studykit.geometry import project_world

    u, v, depth = project_world(hits.points, kf.position, kf.yaw, kf.pitch, FOV, RES[0] / RES[1])
    assert np.all(depth > 0)
    assert np.all((u >= box[0] - 1e-6) & (u <= box[2] + 1e-6) & (v >= box[1] - 1e-6) & (v <= box[3] + 1e-6))
    cloud = hits.cloud()
    assert len(cloud.points) == len(hits)
    assert np.all(hits.keyframe == 0)


def test_dbscan_separates_two_buildings(two_buildings, aim):
    kf = aim([-60.0, 30.0, 0.0], [0.0, 10.0, 0.0])
    box = (-0.9, -0.9, 0.9, 0.9)
    hits = cast_boxes(two_buildings, [kf], [box], FOV, RES, spacing=0.5)
    keep = ~ground_mask(hits, object_kinds(two_buildings))
    eps, min_points = dbscan_parameters(hits)
    # the gap between the buildings (10 m) is far wider than eps
    assert eps < 5.0
    labels = cluster_hits(hits.points[keep], eps, min_points)
    obj = hits.object_id[keep]
    clusters = [lab for lab in np.unique(labels) if lab >= 0]
    assert len(clusters) == 2
    for lab in clusters:
        assert len(np.unique(obj[labels == lab])) == 1
    assert {int(obj[labels == lab][0]) for lab in clusters} == {1, 2}


def test_ground_rule_without_object_table(box_scene, aim):
    scene = box_scene([((-5, 0, -5), (5, 8, 5))], with_objects=False)
    kf = aim([-50.0, 30.0, 0.0], [0.0, 4.0, 0.0])
    hits = cast_boxes(scene, [kf], [(-0.9, -0.9, 0.9, 0.9)], FOV, RES, spacing=0.5)
    g = ground_mask(hits, object_kinds(scene))
    # geometric rule: exactly the hits on the ground plane (object 0), roof (y = 8) kept
    np.testing.assert_array_equal(g, hits.object_id == 0)
    assert np.any((hits.object_id == 1) & (hits.points[:, 1] > 7.9))


def test_pipeline_assigns_each_keyframe_its_boxed_building(two_buildings, aim, shot_of):
    # Aerial views (40 m above the roofs): the roofs are sampled well enough for the fit to
    # see the whole footprint; a near-horizontal view sees one face only (IoU ~0.4).
    k1 = aim([-60.0, 60.0, -25.0], [0.0, 10.0, -10.0])
    k2 = aim([-55.0, 65.0, 30.0], [0.0, 10.0, 10.0])
    k3 = aim([60.0, 60.0, 5.0], [0.0, 10.0, 10.0])
    kfs = [k1, k2, k3]
    truth = [1, 2, 2]
    boxes = [building_box(two_buildings, t, kf) for t, kf in zip(truth, kfs)]
    result = identify(shot_of(kfs), two_buildings, boxes, spacing=0.4)
    for i, t in enumerate(truth):
        target = result.shot.keyframes[i].target
        assert target.object_id == t
        assert cylinder_iou(target, two_buildings.true_cylinder(t)) > 0.9
        assert result.shot.keyframes[i].target_box == pytest.approx(boxes[i])
    table = result.report()
    assert list(table["object_id"]) == truth
    assert (table["own_points"] > 0).all()
    # the functional form gives the same targets
    shot = identify_targets(shot_of(kfs), two_buildings, boxes, spacing=0.4)
    assert [kf.target for kf in shot.keyframes] == [kf.target for kf in result.shot.keyframes]


def test_box_rule_follows_the_box_when_the_target_is_off_centre(two_buildings, aim, shot_of):
    # The camera looks between the buildings; building 2 is boxed on the right third.
    kf = aim([-70.0, 30.0, -2.0], [0.0, 10.0, -4.0])
    other = aim([-60.0, 30.0, 20.0], [0.0, 10.0, 10.0])
    box = building_box(two_buildings, 2, kf)
    assert (box[0] + box[2]) / 2 > 0.1
    res = identify(shot_of([kf, other]), two_buildings, [box, building_box(two_buildings, 2, other)], assign="box", spacing=0.4)
    assert res.shot.keyframes[0].target.object_id == 2


def test_sky_box_raises_naming_the_keyframe(two_buildings, aim, shot_of):
    k1 = aim([-60.0, 30.0, -25.0], [0.0, 10.0, -10.0])
    k2 = aim([-60.0, 5.0, 0.0], [0.0, 30.0, 0.0])  # looks up: the top of the image is sky
    boxes = [building_box(two_buildings, 1, k1), (-0.5, 0.9, 0.5, 1.0)]
    with pytest.raises(IdentifyError, match="keyframe 1: none of the rays.*hits the scene"):
        identify(shot_of([k1, k2]), two_buildings, boxes)


def test_bad_boxes_raise_naming_the_keyframe(two_buildings, aim, shot_of):
    k1 = aim([-60.0, 30.0, -25.0], [0.0, 10.0, -10.0])
    k2 = aim([-60.0, 30.0, 25.0], [0.0, 10.0, 10.0])
    with pytest.raises(IdentifyError, match="keyframe 1: target box.*zero area"):
        identify(shot_of([k1, k2]), two_buildings, [(-0.2, -0.2, 0.2, 0.2), (0.1, 0.1, 0.1, 0.3)])
    with pytest.raises(IdentifyError, match="keyframe 0: target box.*outside the image"):
        identify(shot_of([k1, k2]), two_buildings, [(1.5, -0.2, 1.8, 0.2), (0.1, 0.1, 0.2, 0.3)])
    with pytest.raises(IdentifyError, match="keyframe 0 has no target_box"):
        identify(shot_of([k1, k2]), two_buildings)
    with pytest.raises(IdentifyError, match="2 boxes for 3"):
        identify(shot_of([k1, k2, k1.replace(position=[-61.0, 30.0, -25.0])]), two_buildings, [(-1, -1, 1, 1)] * 2)


def test_ground_only_box_and_no_cluster_near_the_ray(two_buildings, aim, shot_of):
    k1 = aim([-60.0, 30.0, -25.0], [0.0, 10.0, -10.0])
    # keyframe 1 looks at empty ground far from both buildings and boxes the ground
    k2 = aim([100.0, 40.0, 100.0], [150.0, 0.0, 150.0])
    boxes = [building_box(two_buildings, 1, k1), (-0.3, -0.3, 0.3, 0.3)]
    with pytest.warns(StudykitWarning, match="keyframe 1: all .* hits of its box are ground"):
        with pytest.raises(IdentifyError, match="keyframe 1: no target cluster in its box"):
            identify(shot_of([k1, k2]), two_buildings, boxes, spacing=0.4)
    with pytest.warns(StudykitWarning, match="keyframe 1: all .* hits of its box are ground"):
        with pytest.raises(IdentifyError, match="keyframe 1: no target cluster near its centre ray"):
            identify(shot_of([k1, k2]), two_buildings, boxes, spacing=0.4, assign="paper")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = identify(shot_of([k1, k2]), two_buildings, boxes, spacing=0.4, on_missing="warn")
    assert any("keyframe 1: no target cluster" in str(w.message) for w in caught)
    assert res.shot.keyframes[1].target is None
    assert res.shot.keyframes[0].target.object_id == 1
    assert res.report().loc[1, "cluster"] == -1


def test_ray_cylinder_distance_analytic():
    t = Target(center=[10.0, 5.0, 0.0], radius=2.0, height=10.0)
    # a horizontal ray at height 5 passing 3 m beside the axis: distance 3 - 2 = 1 at t = 10
    d, s = ray_cylinder_distance([0, 5, 3], [1, 0, 0], t)
    assert d == pytest.approx(1.0) and s == pytest.approx(10.0)
    # through the axis: 0
    assert ray_cylinder_distance([0, 5, 0], [1, 0, 0], t)[0] == 0.0
    # above the top (y = 10) by 4 m, straight over the axis: 4 m to the top end of the axis
    d, _ = ray_cylinder_distance([0, 14, 0], [1, 0, 0], t)
    assert d == pytest.approx(2.0)  # 4 m to the axis end minus the 2 m radius
    # pointing away: the nearest point is the camera itself
    d, s = ray_cylinder_distance([0, 5, 0], [-1, 0, 0], t)
    assert s == 0.0 and d == pytest.approx(8.0)


def test_group_by_object_regroups_dbscan_clusters():
    from studykit.identify import group_by_object

    # DBSCAN: cluster 0 holds objects 5 and 7 (touching), cluster 1 is a second piece of 5,
    # cluster 2 has no object id; -1 is noise. min_points 2 drops the single hit of 9.
    labels = np.array([0, 0, 0, 0, 1, 1, 2, 2, 2, -1, 0])
    oid = np.array([5, 5, 7, 7, 5, 5, -1, -1, -1, 5, 9])
    out = group_by_object(labels, oid, 2)
    assert out[9] == -1 and out[10] == -1
    assert len({out[0], out[1], out[4], out[5]}) == 1  # all of object 5 together
    assert out[2] == out[3] != out[0]
    assert out[6] == out[7] == out[8] not in (out[0], out[2])
    assert sorted(set(out[out >= 0])) == [0, 1, 2]


def test_pure_dbscan_mode_also_separates_the_buildings(two_buildings, aim, shot_of):
    k1 = aim([-60.0, 60.0, -25.0], [0.0, 10.0, -10.0])
    k2 = aim([-55.0, 65.0, 30.0], [0.0, 10.0, 10.0])
    boxes = [building_box(two_buildings, 1, k1), building_box(two_buildings, 2, k2)]
    for rule in ("box", "paper"):
        res = identify(shot_of([k1, k2]), two_buildings, boxes, object_ids=False, assign=rule, spacing=0.4)
        assert [kf.target.object_id for kf in res.shot.keyframes] == [1, 2]


def test_paper_rule_takes_what_is_behind_the_image_centre(box_scene, aim, shot_of):
    # Keyframe 0 frames a small box (object 1) on the left third, with a big building
    # (object 2) behind the image centre; keyframe 1 frames the big building, so both are
    # candidates. The paper's centre-ray rule gives keyframe 0 the big building, the box vote
    # gives it what fills its box.
    scene = box_scene([((-3, 0, -12), (3, 6, -6)), ((20, 0, -6), (40, 30, 6))])
    kf = aim([-60.0, 40.0, 0.0], [30.0, 15.0, 0.0])
    other = aim([-40.0, 60.0, 40.0], [30.0, 15.0, 0.0])
    box = building_box(scene, 1, kf)
    assert (box[0] + box[2]) / 2 < -0.1 and box[2] < 0
    boxes = [box, building_box(scene, 2, other)]
    shot = shot_of([kf, other])
    by_box = identify(shot, scene, boxes, spacing=0.3)
    assert [k.target.object_id for k in by_box.shot.keyframes] == [1, 2]
    by_centre = identify(shot, scene, boxes, assign="paper", spacing=0.3)
    assert [k.target.object_id for k in by_centre.shot.keyframes] == [2, 2]
    # both rules from one set of rays and clusters: each the same as its own identify call
    both = identify_rules(shot, scene, boxes, spacing=0.3)
    assert set(both) == {"box", "paper"}
    for rule, alone in (("box", by_box), ("paper", by_centre)):
        assert both[rule].shot == alone.shot
        assert both[rule].report().equals(alone.report())
        assert np.array_equal(both[rule].assigned, alone.assigned)
    with pytest.raises(IdentifyError, match="assign must be one of"):
        identify_rules(shot, scene, boxes, assign_rules=("nearest",), spacing=0.3)
