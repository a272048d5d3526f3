"""The pure edit functions under the editor: defaults of new keyframes, aim keeping, and
rejected edits that leave the draft as it was."""

from __future__ import annotations

import math

import numpy as np
import pytest

from studykit import geometry
from studykit.editor import Draft
from studykit.editor._draft import keep_aim, keyframe_at
from studykit.errors import EditorError
from studykit.model import VehicleLimits
from studykit.shot import Keyframe, Shot, Target

TARGET = Target(center=[0.0, 20.0, 0.0], radius=5.0, height=40.0, name="tower")


def _shot():
    kfs = [Keyframe([-150.0, 50.0, 0.0], 0.0, math.radians(-10), target=TARGET),
           Keyframe([0.0, 50.0, -150.0], math.pi / 2, math.radians(-10), target=TARGET)]
    return Shot(keyframes=tuple(kfs), scene="test")


def test_new_keyframe_takes_altitude_and_target_of_the_nearest_and_is_aimed_at_it():
    d = Draft.of(_shot())
    kf = keyframe_at(d, -10.0, -140.0, None, None, None, None)
    assert kf.position[1] == 50.0 and kf.target is TARGET  # nearest is keyframe 1
    # aimed: the target centre projects to the image centre
    u, v, depth = geometry.project_world(TARGET.center, kf.position, kf.yaw, kf.pitch, math.radians(50), 16 / 9)
    assert depth > 0 and abs(float(u)) < 1e-9 and abs(float(v)) < 1e-9


def test_first_keyframe_of_an_empty_draft_flies_above_the_ground():
    d = Draft.of(None, "test")
    kf = keyframe_at(d, 5.0, 6.0, None, None, None, None, ground_height=lambda n, e: 7.0)
    assert kf.position.tolist() == [5.0, 47.0, 6.0] and kf.target is None
    assert d.shot is None and Draft(d.keyframes + (kf,), d.template).shot is None


def test_keep_aim_keeps_the_target_where_it_was_on_screen():
    lim = VehicleLimits()
    kf = Keyframe([-150.0, 50.0, 0.0], math.radians(8), math.radians(-12), target=TARGET)
    before = geometry.project_world(TARGET.center, kf.position, kf.yaw, kf.pitch, math.radians(50), 16 / 9)
    moved = keep_aim(kf, kf.position + np.array([4.0, 2.0, 6.0]), lim)
    after = geometry.project_world(TARGET.center, moved.position, moved.yaw, moved.pitch, math.radians(50), 16 / 9)
    # first-order: a 7.5 m move at 150 m shifts the target by well under 1 % of the screen
    assert abs(float(after[0] - before[0])) < 0.01 and abs(float(after[1] - before[1])) < 0.01
    # without keeping the aim the same move shifts it by more than that
    plain = kf.replace(position=moved.position)
    shifted = geometry.project_world(TARGET.center, plain.position, plain.yaw, plain.pitch, math.radians(50), 16 / 9)
    assert abs(float(shifted[0] - before[0])) > 0.03


def test_rejected_edits_raise_a_value_error_and_name_the_keyframe():
    d = Draft.of(_shot())
    with pytest.raises(EditorError, match="keyframe 1 .*duplicates keyframe 0"):
        d.replace_keyframe(1, d.keyframes[1].replace(position=d.keyframes[0].position), "move")
    with pytest.raises(ValueError, match="keyframe 0 pitch 80.0° is outside the gimbal range"):
        d.replace_keyframe(0, d.keyframes[0].replace(pitch=math.radians(80)), "set_heading")
    with pytest.raises(EditorError, match="index 5 is out of range"):
        d.delete(5)
    assert len(d) == 2  # unchanged: drafts are immutable


def test_reorder_and_delete():
    d = Draft.of(_shot())
    d = d.insert(keyframe_at(d, 100.0, 0.0, 60.0, None, None, None), None)
    p = [kf.position.tolist() for kf in d.keyframes]
    r = d.reorder(2, 0)
    assert [kf.position.tolist() for kf in r.keyframes] == [p[2], p[0], p[1]]
    assert [kf.position.tolist() for kf in r.delete(-1).keyframes] == [p[2], p[0]]
