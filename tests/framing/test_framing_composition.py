"""Composition rules (docs/design.md §3 item 2, correction 2 of the paper's Eq. 2)."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from studykit import geometry
from studykit.errors import ShotError
from studykit.framing import composition, desired_screen

FOV, ASPECT = math.radians(50), 16 / 9
uv_st = st.tuples(st.floats(-1, 1), st.floats(-1, 1))


def test_thirds_snaps_to_centre_or_intersections():
    np.testing.assert_allclose(desired_screen([0.25, 0.3]), [1 / 3, 1 / 3])
    np.testing.assert_allclose(desired_screen([-0.4, -0.2]), [-1 / 3, -1 / 3])
    np.testing.assert_allclose(desired_screen([0.05, -0.08]), [0.0, 0.0])
    # several points at once keep their shape
    out = desired_screen(np.array([[0.25, 0.3], [0.05, 0.0]]))
    assert out.shape == (2, 2)


def test_thirds_lines_snaps_u_only_and_keeps_v():
    # the paper's Eq. 2 always snaps both coordinates; this rule keeps the user's height
    np.testing.assert_allclose(desired_screen([0.27, 0.61], "thirds-lines"), [1 / 3, 0.61])
    np.testing.assert_allclose(desired_screen([-0.1, -0.7], "thirds-lines"), [0.0, -0.7])
    paper = desired_screen([0.27, 0.61], "thirds")
    assert paper[1] != pytest.approx(0.61)


def test_golden_uses_the_phi_grid():
    g = composition.GOLDEN_OFFSET
    # the golden section of [-1, 1]: 2/phi - 1 (analytic, phi = (1 + sqrt 5) / 2)
    assert g == pytest.approx(2 / ((1 + math.sqrt(5)) / 2) - 1)
    np.testing.assert_allclose(desired_screen([0.3, -0.2], "golden"), [g, -g])


@given(uv_st)
def test_keep_does_not_snap(uv):
    np.testing.assert_allclose(desired_screen(uv, "keep"), uv)


@given(uv_st)
def test_snapped_point_is_the_nearest_candidate(uv):
    out = desired_screen(uv, "thirds")
    cand = composition.candidates("thirds")
    d = np.linalg.norm(cand - np.asarray(uv), axis=1)
    assert np.linalg.norm(out - np.asarray(uv)) == pytest.approx(d.min())


@given(uv_st)
def test_angular_snapping_is_nearest_in_view_direction(uv):
    out = desired_screen(uv, "thirds", fov_y=FOV, aspect=ASPECT)
    cand = composition.candidates("thirds")
    d = geometry.unproject(uv[0], uv[1], FOV, ASPECT)
    dist = np.linalg.norm(geometry.unproject(cand[:, 0], cand[:, 1], FOV, ASPECT) - d, axis=1)
    snapped = np.linalg.norm(geometry.unproject(out[0], out[1], FOV, ASPECT) - d)
    assert snapped == pytest.approx(dist.min())


def test_bad_rule_and_bad_points():
    with pytest.raises(ShotError, match="composition rule must be one of"):
        desired_screen([0, 0], "fifths")
    with pytest.raises(ShotError, match=r"shape \(\.\.\., 2\)"):
        desired_screen([0, 0, 0])
    with pytest.raises(ShotError, match="behind the camera"):
        composition.desired_direction(np.array([-1.0, 0.0, 0.0]), "thirds", FOV, ASPECT)


def test_a_new_rule_is_one_registration():
    """A rule registered from outside works in desired_screen and the planner's options; the
    registry names it in errors."""
    from studykit.planner import PlannerOptions

    rule = composition.register_rule(composition.PointRule("test-diagonal", [[-0.5, 0.5], [0.5, -0.5]]))
    try:
        assert np.allclose(composition.desired_screen(np.array([0.4, -0.1]), "test-diagonal"), [0.5, -0.5])
        assert PlannerOptions(rule="test-diagonal").rule == "test-diagonal"
        assert "test-diagonal" in composition.rule_names()
    finally:
        composition._RULES.pop(rule.name)
    with pytest.raises(Exception, match="test-diagonal|one of"):
        composition.get_rule("test-diagonal")
