"""Fixtures shared by more than one area's tests."""

import math

import pytest

from studykit import Keyframe, Shot, Target


@pytest.fixture(scope="session")
def two_target_shot():
    """Three keyframes, two targets, off-rule framing (targets off the thirds points)."""
    a = Target(center=[60.0, 8.0, 10.0], radius=5.0, height=16.0, name="A")
    b = Target(center=[130.0, 10.0, -30.0], radius=6.0, height=20.0, name="B")
    kfs = (
        Keyframe(position=[0.0, 25.0, 0.0], yaw=math.radians(5), pitch=math.radians(-12), target=a),
        Keyframe(position=[60.0, 30.0, 60.0], yaw=math.radians(-95), pitch=math.radians(-20), target=a),
        Keyframe(position=[120.0, 30.0, 40.0], yaw=math.radians(-100), pitch=math.radians(-18), target=b),
    )
    return Shot(keyframes=kfs, shot_id="two-targets")
