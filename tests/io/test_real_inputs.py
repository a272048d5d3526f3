"""Every file in shared/real-inputs parses, with values checked against the file itself
(first and last keyframe, counts) and positions checked against PROJ (pyproj)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pyproj import Transformer

from studykit.errors import FormatError, ShotError, StudykitWarning
from studykit.geometry import forward
from studykit.io import _geo, load_shot, load_shots, target_candidates
from studykit.shot import GeoOrigin


def proj_local(origin: GeoOrigin, lat, lon, h):
    """World-frame position (north, up, east) by PROJ, independent of pymap3d."""
    t = Transformer.from_pipeline(
        "+proj=pipeline +step +proj=axisswap +order=2,1 +step +proj=unitconvert +xy_in=deg +xy_out=rad "
        f"+step +proj=cart +ellps=WGS84 +step +proj=topocentric +ellps=WGS84 +lat_0={origin.lat_deg} "
        f"+lon_0={origin.lon_deg} +h_0={origin.alt_m}"
    )
    e, n, u = t.transform(lat, lon, h)
    return np.array([n, u, e])


def deg(x):
    return math.degrees(x)


def test_touring_demo_tour(real_file):
    path = real_file("google_earth/Touring.Complete_Demo.kml")
    with pytest.warns(StudykitWarning, match="flat ground"):
        shot = load_shot(path)
    assert shot.shot_id == "Play me!"
    assert len(shot.keyframes) == 5
    # first FlyTo: Camera 170.157, -43.671, 9700 (no altitudeMode: relative to ground), heading -6.333, tilt 33.5
    assert shot.origin == GeoOrigin(-43.671, 170.157, 0.0)
    first = shot.keyframes[0]
    np.testing.assert_allclose(first.position, [0.0, 9700.0, 0.0], atol=1e-6)
    assert deg(first.yaw) == pytest.approx(-6.333)
    assert deg(first.pitch) == pytest.approx(33.5 - 90.0)
    # durations 5, wait 1, 6, 3, 3, 5 -> times at the FlyTos
    assert shot.metadata["keyframe_times_s"] == [5.0, 12.0, 15.0, 18.0, 23.0]
    assert shot.metadata["fly_to_mode"] == ["bounce", "bounce", "smooth", "smooth", "bounce"]
    # second: Camera 174.063, -39.663, 18275 absolute
    np.testing.assert_allclose(shot.keyframes[1].position, proj_local(shot.origin, -39.663, 174.063, 18275.0), atol=1e-3)
    # last: LookAt 175.365, -36.523, 0 (relativeToGround), heading -95, tilt 65, range 2500:
    # the camera sits 2500 m back along the view direction from the look-at point.
    last = shot.keyframes[-1]
    look_at = proj_local(shot.origin, -36.523, 175.365, 0.0)
    assert np.linalg.norm(last.position - look_at) == pytest.approx(2500.0, abs=1e-6)
    np.testing.assert_allclose((look_at - last.position) / 2500.0, forward(last.yaw, last.pitch), atol=1e-9)
    lat, lon, alt = _geo.local_to_geodetic(last.position, shot.origin)
    # 2500 m at 25° below the horizon: 2500 sin 25° = 1056.5 m above the point (plus the
    # curvature over the 2.3 km horizontal offset, 0.4 m)
    assert float(alt) == pytest.approx(2500 * math.sin(math.radians(25.0)), abs=1.0)
    # heading and tilt are those of the look-at point's own frame
    h, p = _geo.direction_to_geodetic(last.yaw, last.pitch, -36.523, 175.365, shot.origin)
    assert (float(h), float(p)) == (pytest.approx(360.0 - 95.0, abs=1e-6), pytest.approx(65.0 - 90.0, abs=1e-6))
    # the two point placemarks are target candidates (the polygon is not)
    cands = target_candidates(shot)
    assert [c.name for c in cands] == ["New Zealand's Southern Alps", "The End"]


def test_golden_gate_views_need_clamp_and_drop(real_file):
    path = real_file("google_earth/golden-gate.kml")
    with pytest.warns(StudykitWarning), pytest.raises(ShotError, match=r"golden-gate.kml:38 .*33.45\d° .*pitch='clamp'"):
        load_shot(path)
    with pytest.warns(StudykitWarning) as rec:
        shot = load_shot(path, pitch="clamp", duplicates="drop")
    messages = " | ".join(str(w.message) for w in rec)
    assert "roll 45°" in messages and "roll 30°" in messages and "roll -15°" in messages and "roll 5°" in messages
    assert "clamped 1 pitch" in messages
    assert "dropped 2 view(s)" in messages
    # 11 views (a Document-level Camera and 10 placemarks), two of them at the position of the next
    assert len(shot.keyframes) == 9
    first, last = shot.keyframes[0], shot.keyframes[-1]
    assert shot.origin == GeoOrigin(37.8110, -122.4790, 0.0)
    np.testing.assert_allclose(first.position, [0.0, 127.0, 0.0], atol=1e-6)
    assert (deg(first.yaw), deg(first.pitch)) == (pytest.approx(18.0), pytest.approx(85.0 - 90.0))
    np.testing.assert_allclose(last.position, proj_local(shot.origin, 37.8135, -122.4778, 80.0), atol=1e-3)
    assert deg(last.yaw) == pytest.approx(-7.5, abs=0.01)
    assert deg(last.pitch) == pytest.approx(100.0 - 90.0, abs=0.01)
    # "On ground looking up" (tilt 123.456) is kept but clamped to the gimbal's 30°
    assert max(deg(k.pitch) for k in shot.keyframes) == pytest.approx(30.0)


def test_sample_tour_has_one_view(real_file):
    path = real_file("google_earth/sample_tour.kml")
    with pytest.warns(StudykitWarning), pytest.raises(FormatError, match=r"sample_tour.kml: shot 'Example Tour' \(first view: .*sample_tour.kml:35 <LookAt>\) has 1 camera view"):
        load_shot(path)


def test_earth_studio_tracking_export(real_file):
    path = real_file("google_earth/fiumicino-5.json")
    with pytest.warns(StudykitWarning, match="numFrames is 96 but the file has 97 cameraFrames"):
        shot = load_shot(path)
    assert len(shot.keyframes) == 97
    assert deg(shot.fov_y) == pytest.approx(20.0)
    assert shot.resolution == (1920, 1080)
    # coordinate of frame 0: 41.80111998059499, 12.239373634406405, altitude 1
    assert shot.origin.lat_deg == pytest.approx(41.80111998059499, abs=1e-9)
    assert shot.origin.lon_deg == pytest.approx(12.239373634406405, abs=1e-12)
    np.testing.assert_allclose(shot.keyframes[0].position, [0.0, 1.0, 0.0], atol=1e-6)
    # the last frame's coordinate: 41.803618833141854, 12.248447457251245, 1
    np.testing.assert_allclose(shot.keyframes[-1].position,
                               proj_local(shot.origin, 41.803618833141854, 12.248447457251245, 1.0), atol=0.01)
    # a level camera (zero pitch, zero roll: no roll warning) heading 339°
    assert deg(shot.keyframes[0].pitch) == pytest.approx(0.0, abs=1e-6)
    assert deg(shot.keyframes[0].yaw) % 360 == pytest.approx(339.0, abs=1e-5)
    assert shot.metadata["keyframe_times_s"][-1] == pytest.approx(96 / 24)
    cands = target_candidates(shot)
    assert len(cands) == 7 and cands[0].name == "Track Point 1"


def test_earth_studio_tracking_frame_step(real_file):
    path = real_file("google_earth/fiumicino-5.json")
    with pytest.warns(StudykitWarning):
        shot = load_shot(path, frame_step=10)
    assert len(shot.keyframes) == 11  # frames 0, 10, ..., 90 and the last, 96
    assert shot.metadata["keyframe_times_s"][-1] == pytest.approx(4.0)


def test_earth_studio_project(real_file):
    path = real_file("google_earth/furuhashi-zoomin-2020.esp")
    with pytest.warns(StudykitWarning) as rec:
        shot = load_shot(path)
    messages = " | ".join(str(w.message) for w in rec)
    assert "logarithmic altitude model is undocumented" in messages
    # with the POI effect fully on at 8 s, the rotation keyframe and the POI direction differ
    assert "miss the point of interest (t = 8 s: 45.1°)" in messages
    assert len(shot.keyframes) == 2
    assert shot.resolution == (1920, 1080)
    assert shot.metadata["keyframe_times_s"] == [0.0, 8.0]  # time 0.8 of 300 frames at 30 fps
    # longitude/latitude keyframe values 0.8872262399700735 / 0.6976076705485682 of
    # [-180, 180] / [-89.9999, 89.9999]
    assert shot.origin.lon_deg == pytest.approx(-180 + 360 * 0.8872262399700735)
    assert shot.origin.lat_deg == pytest.approx(-89.9999 + 179.9998 * 0.6976076705485682)
    first, last = shot.keyframes
    assert first.position[1] == pytest.approx(65117481.0)  # altitude value 1 = maxValueRange
    assert last.position[1] == pytest.approx(65117481.0**0.43406461419314, rel=1e-6)
    assert deg(first.pitch) == pytest.approx(-90.0)  # rotationY 0: straight down
    assert deg(last.yaw) == pytest.approx(0.4492686602210536 * 360, abs=1e-6)
    assert deg(last.pitch) == pytest.approx(0.4014095171793721 * 180 - 90, abs=1e-6)
    assert first.target is not None and first.target.name == "point of interest"
    assert shot.metadata["poi_influence"] == [0.0, 1.0]


def test_litchi_full_header(real_file):
    path = real_file("drone_missions/waypoints.csv")
    with pytest.warns(StudykitWarning) as rec:
        shot = load_shot(path)
    messages = " | ".join(str(w.message) for w in rec)
    assert "take photo" in messages and "above ground" in messages
    assert len(shot.keyframes) == 52
    assert shot.origin == GeoOrigin(21.2568756, -157.8072611, 0.0)
    np.testing.assert_allclose(shot.keyframes[0].position, [0.0, 100.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(shot.keyframes[-1].position, proj_local(shot.origin, 21.2577038, -157.8054449, 100.0), atol=1e-3)
    assert deg(shot.keyframes[0].yaw) == pytest.approx(180.0)
    assert deg(shot.keyframes[-1].yaw) == pytest.approx(180.0, abs=0.01)
    assert all(abs(deg(k.pitch)) < 0.01 for k in shot.keyframes)
    assert shot.metadata["speed_m_s"][0] == 15.0


def test_litchi_spaces_and_header_typo(real_file):
    path = real_file("drone_missions/LitchiMissionTest.csv")
    with pytest.warns(StudykitWarning) as rec:
        shot = load_shot(path)
    assert any("repeats column name(s) {'actionparam9': [25, 26]}" in str(w.message) for w in rec)
    assert len(shot.keyframes) == 10
    np.testing.assert_allclose(shot.keyframes[0].position, [0.0, 30.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(shot.keyframes[-1].position,
                               proj_local(shot.origin, 43.000594241923, -88.9992108794717, 30.0), atol=1e-3)
    assert deg(shot.keyframes[0].yaw) == pytest.approx(88.630554, abs=1e-6)  # looking down, heading kept
    # straight down 97 m from the origin: the vertical there is tilted by 97 m / 6371 km = 0.00087°
    assert deg(shot.keyframes[-1].pitch) == pytest.approx(-90.0, abs=0.001)


def test_qgc_plan_ardupilot(real_file):
    path = real_file("drone_missions/ArduPilotSITL-ArduCopter.plan")
    with pytest.warns(StudykitWarning) as rec:
        shot = load_shot(path)
    messages = " | ".join(str(w.message) for w in rec)
    assert "$.mission.items[5]" in messages and "$.mission.items[7]" in messages  # terrain heights
    assert "no yaw at 3 waypoint(s)" in messages
    home = GeoOrigin(-35.363261, 149.16523, 584.0)  # plannedHomePosition
    assert shot.origin == home
    # takeoff, 4 waypoints, loiter, spline waypoint, waypoint, land = 9 keyframes
    assert len(shot.keyframes) == 9
    assert shot.metadata["command"][0] == "NAV_TAKEOFF" and shot.metadata["command"][-1] == "NAV_LAND"
    np.testing.assert_allclose(shot.keyframes[0].position, proj_local(home, -35.3605661, 149.16523, 584.0 + 30), atol=1e-3)
    np.testing.assert_allclose(shot.keyframes[-1].position, proj_local(home, -35.3605661, 149.16523, 584.0), atol=1e-3)
    # item 3 is AMSL 734 m (frame 0)
    np.testing.assert_allclose(shot.keyframes[2].position, proj_local(home, -35.363261, 149.1982764, 734.0), atol=1e-3)
    # DO_SET_ROI at -35.3902103, 149.1982764 (relative 0): the next waypoint, straight above it,
    # looks straight down at it; all later keyframes have the ROI as target
    roi = proj_local(home, -35.3902103, 149.1982764, 584.0)
    k = shot.keyframes[3]
    assert k.target is not None
    np.testing.assert_allclose(k.target.center, roi, atol=1e-3)
    np.testing.assert_allclose(forward(k.yaw, k.pitch), (roi - k.position) / np.linalg.norm(roi - k.position), atol=1e-9)
    assert all(kf.target is not None for kf in shot.keyframes[3:])
    # hoverSpeed 5 (vehicleType 2, a quadrotor; cruiseSpeed 15 is for fixed wings), then DO_CHANGE_SPEED 10
    assert shot.metadata["speed_m_s"][:3] == [5, 5, 10.0]


def test_qgc_wpl_copter_mission(real_file):
    path = real_file("drone_missions/copter_mission.txt")
    with pytest.warns(StudykitWarning, match=r"CONDITION_DISTANCE \(114\).*CONDITION_CHANGE_ALT \(113\).*DO_JUMP \(177\).*NAV_RETURN_TO_LAUNCH \(20\)"):
        shot = load_shot(path)
    home = GeoOrigin(-35.362881, 149.165222, 582.0)  # item 0
    assert shot.origin == home
    assert len(shot.keyframes) == 7  # takeoff + 6 waypoints; the loiter at "here" joins waypoint 2
    np.testing.assert_allclose(shot.keyframes[0].position, [0.0, 20.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(shot.keyframes[-1].position, proj_local(home, -35.364652, 149.163995, 602.0), atol=1e-3)
    # CONDITION_YAW 640° relative, clockwise, after a waypoint with yaw 0: 640 mod 360 = 280°
    h, _ = _geo.direction_to_geodetic(shot.keyframes[1].yaw, shot.keyframes[1].pitch, -35.364652, 149.163501, home)
    assert float(h) == pytest.approx(280.0, abs=1e-6)


def test_every_real_file_is_covered(real_inputs):
    """A new file in shared/real-inputs must get a test of its own."""
    covered = {"Touring.Complete_Demo.kml", "golden-gate.kml", "sample_tour.kml", "fiumicino-5.json",
               "furuhashi-zoomin-2020.esp", "waypoints.csv", "LitchiMissionTest.csv",
               "ArduPilotSITL-ArduCopter.plan", "copter_mission.txt"}
    found = {p.name for d in ("google_earth", "drone_missions") for p in (real_inputs / d).iterdir()}
    assert found == covered


def test_load_shots_returns_every_group(real_file):
    with pytest.warns(StudykitWarning):
        shots = load_shots(real_file("google_earth/Touring.Complete_Demo.kml"))
    assert [s.shot_id for s in shots] == ["Play me!"]


def test_shipped_copies_are_the_originals(real_inputs, shipped_inputs):
    """tests/data/real-inputs holds byte-identical copies (its SOURCES.md names their origin)."""
    SHIPPED, NOT_SHIPPED = shipped_inputs
    shipped = sorted(p.relative_to(SHIPPED).as_posix() for p in SHIPPED.rglob("*") if p.is_file() and p.name != "SOURCES.md")
    assert shipped, "no real input shipped"
    for rel in shipped:
        assert (SHIPPED / rel).read_bytes() == (real_inputs / rel).read_bytes(), rel
        assert rel not in NOT_SHIPPED, rel
    sources = (SHIPPED / "SOURCES.md").read_text(encoding="utf-8")
    assert all(rel in sources for rel in shipped)

