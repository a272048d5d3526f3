import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from studykit.errors import IdentifyError, StudykitWarning
from studykit.identify import (
    center_box,
    check_box,
    pixel_box_to_screen,
    projected_box,
    propose_box,
    refine,
    refine_shot_widgets,
    refine_widget,
    saliency_map,
    salient_box,
    screen_box_to_pixel,
)
from studykit.shot import Keyframe

KF = Keyframe(position=[0, 10, 0], yaw=0.0, pitch=0.0)


def blob_image(center_px, radius_px, shape=(90, 160)):
    """A bright disc on a dark uniform background."""
    h, w = shape
    y, x = np.mgrid[0:h, 0:w]
    img = np.full((h, w, 3), 40, np.uint8)
    img[(x - center_px[0]) ** 2 + (y - center_px[1]) ** 2 <= radius_px**2] = 230
    return img


@pytest.mark.parametrize("model", ["spectral", "fine"])
def test_saliency_peaks_on_the_blob(model):
    img = blob_image((118, 30), 8)
    s = saliency_map(img, model, center_bias=0.3)
    assert s.shape == (90, 160)
    assert s.sum() == pytest.approx(1.0)
    row, col = np.unravel_index(np.argmax(s), s.shape)
    assert math.hypot(col - 118, row - 30) < 8
    u0, v0, u1, v1 = salient_box(s, share=0.5)
    # the box holds the blob centre: pixel (118, 30) is u = 0.48, v = 0.32
    assert u0 < 0.48 < u1 and v0 < 0.32 < v1
    assert (u1 - u0) * (v1 - v0) < 1.0  # a quarter of the screen at most


def test_centre_bias_pulls_toward_the_centre_on_a_flat_image():
    img = np.full((90, 160, 3), 128, np.uint8)
    s = saliency_map(img, "spectral", center_bias=1.0)
    row, col = np.unravel_index(np.argmax(s), s.shape)
    assert abs(col - 79.5) <= 1 and abs(row - 44.5) <= 1


def test_salient_box_is_the_smallest_box_with_the_share():
    # Analytic: all mass uniform in a 20 x 10 px rectangle; share 1 -> exactly that rectangle
    # (grid 80 -> 2 px cells, whose edges include the rectangle's).
    s = np.zeros((90, 160))
    s[20:30, 40:60] = 1.0
    box = salient_box(s, share=1.0, grid=80)
    np.testing.assert_allclose(box, pixel_box_to_screen(40, 20, 20, 10, (160, 90)))
    # a second, weaker area is left out at share 0.6 but included at share 1
    s[70:80, 100:120] = 0.5
    small = salient_box(s, share=0.6, grid=80)
    assert small[2] <= pixel_box_to_screen(40, 20, 20, 10, (160, 90))[2] + 1e-9
    big = salient_box(s, share=1.0, grid=80)
    assert big[2] >= pixel_box_to_screen(100, 70, 20, 10, (160, 90))[2] - 1e-9


def test_salient_box_and_saliency_reject_bad_input():
    with pytest.raises(IdentifyError, match="share"):
        salient_box(np.ones((4, 4)), share=0.0)
    with pytest.raises(IdentifyError, match="all zero"):
        salient_box(np.zeros((4, 4)))
    with pytest.raises(IdentifyError, match="model"):
        saliency_map(np.zeros((4, 4, 3), np.uint8), "itti")
    with pytest.raises(IdentifyError, match="shape"):
        saliency_map(np.zeros((4, 4, 5)))
    with pytest.raises(IdentifyError, match="checkpoint"):
        saliency_map(np.zeros((8, 8, 3), np.uint8), "deepgaze")


def test_propose_box_on_blob():
    u0, v0, u1, v1 = propose_box(blob_image((40, 60), 8), share=0.4, center_bias=0.2)
    u, v = (40.5 / 160) * 2 - 1, 1 - (60.5 / 90) * 2
    assert u0 < u < u1 and v0 < v < v1


@settings(max_examples=40, deadline=None)
@given(st.floats(0, 150), st.floats(0, 80), st.floats(1, 50), st.floats(1, 50))
def test_pixel_screen_box_round_trip(x, y, w, h):
    box = pixel_box_to_screen(x, y, w, h, (160, 90))
    np.testing.assert_allclose(screen_box_to_pixel(box, (160, 90)), (x, y, w, h), atol=1e-9)
    assert box[0] < box[2] and box[1] < box[3]


def test_full_image_is_the_full_screen():
    assert pixel_box_to_screen(0, 0, 160, 90, (160, 90)) == (-1.0, -1.0, 1.0, 1.0)


def test_refine_sets_and_validates_the_box():
    kf = refine(KF, (-0.2, -0.1, 0.3, 0.4), name="keyframe 3")
    assert kf.target_box == (-0.2, -0.1, 0.3, 0.4)
    with pytest.raises(IdentifyError, match="keyframe 3.*zero area"):
        refine(KF, (0.1, 0.2, 0.1, 0.5), name="keyframe 3")
    with pytest.raises(IdentifyError, match="keyframe 3.*outside the image"):
        refine(KF, (1.2, 0.0, 1.5, 0.5), name="keyframe 3")
    with pytest.raises(IdentifyError, match="keyframe 3.*swapped"):
        refine(KF, (0.5, 0.0, 0.1, 0.5), name="keyframe 3")
    with pytest.warns(StudykitWarning, match="clipped"):
        kf = refine(KF, (0.5, -0.5, 1.4, 0.5), name="keyframe 3")
    assert kf.target_box == (0.5, -0.5, 1.0, 0.5)


def test_check_box_accepts_clean_box_silently():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert check_box((-1, -1, 1, 1)) == (-1.0, -1.0, 1.0, 1.0)
    assert center_box() == pytest.approx((-1 / 3, -1 / 3, 1 / 3, 1 / 3))


def test_projected_box_of_points():
    # a point 10 m ahead, 1 m right and 0.5 m up: u = 0.1 / tan(fov_x/2), v = 0.05 / tan(fov_y/2)
    fov_y, aspect = math.radians(50), 16 / 9
    pts = np.array([[10, 10, 0.0], [10, 10.5, 1.0], [-5, 10, 0]])  # last one is behind
    box = projected_box(pts, KF, fov_y, aspect)
    ty = math.tan(fov_y / 2)
    np.testing.assert_allclose(box, (0, 0, 0.1 / (aspect * ty), 0.05 / ty), atol=1e-12)
    assert projected_box(pts[2:], KF, fov_y, aspect) is None


def test_refine_widget_round_trips_the_box_without_a_kernel():
    img = blob_image((40, 60), 5)
    r = refine_widget(img, (-0.5, -0.5, 0.25, 0.5), name="keyframe 1")
    np.testing.assert_allclose(r.box, (-0.5, -0.5, 0.25, 0.5), atol=1 / 90 + 1e-12)  # half a pixel
    # the user drags the box: the widget's pixel box changes
    r.widget.bboxes = [{"x": 80, "y": 0, "width": 40, "height": 45, "label": "target"}]
    assert r.box == pytest.approx((0.0, 0.0, 0.5, 1.0))
    assert r.apply(KF).target_box == pytest.approx((0.0, 0.0, 0.5, 1.0))
    r.widget.bboxes = []
    with pytest.raises(IdentifyError, match="keyframe 1.*no box"):
        r.box


def test_shot_widgets_one_per_keyframe():
    imgs = [blob_image((40, 60), 8), blob_image((100, 30), 8)]
    boxes = [(-0.5, -0.5, 0.0, 0.0), (0.0, 0.0, 0.5, 0.5)]
    vbox, refiners = refine_shot_widgets(imgs, boxes, shot_id="s")
    assert len(vbox.children) == 2 and [r.name for r in refiners] == ["shot 's' keyframe 0", "shot 's' keyframe 1"]
    for r, b in zip(refiners, boxes):
        np.testing.assert_allclose(r.box, b, atol=1 / 90 + 1e-12)  # half a pixel
    with pytest.raises(IdentifyError, match="2 images but 1 boxes"):
        refine_shot_widgets(imgs, boxes[:1])


@settings(max_examples=60, deadline=None)
@given(st.floats(-0.9, 0.0), st.floats(-0.9, 0.0), st.floats(0.05, 0.9), st.floats(0.05, 0.9), st.integers(0, 2**31))
def test_uniform_jitter_moves_each_edge_at_most_the_share(u0, v0, w, h, seed):
    from studykit.identify import jitter_box

    box = (u0, v0, u0 + w, v0 + h)
    out = jitter_box(box, 0.1, np.random.default_rng(seed), distribution="uniform")
    for k, size in enumerate((w, h, w, h)):
        assert abs(out[k] - box[k]) <= 0.1 * size + 1e-12
    with pytest.raises(IdentifyError, match="distribution must be one of"):
        jitter_box(box, 0.1, np.random.default_rng(seed), distribution="laplace")
