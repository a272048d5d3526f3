"""Round trips: trajectory files exactly, session files exactly, and export -> import of
every mission/tour format within tolerance."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from studykit.errors import StudykitWarning
from studykit.geometry import angle_between, forward
from studykit.io import SESSION_TOLERANCE, Session, export, load_session, load_shot, load_trajectory, save_session, save_trajectory
from studykit.shot import GeoOrigin, Keyframe, Shot, Target

FAST = settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@FAST
@given(st.integers(0, 10_000), st.integers(2, 40), st.floats(0.01, 1.0))
def test_trajectory_file_round_trip_is_exact(tmp_path, make_traj, seed, n, dt):
    traj = make_traj(seed, n=n, dt=dt)
    csv_path, _ = save_trajectory(traj, tmp_path / f"traj-{seed}", options={"N": n, "weights": {"jerk": 0.1}})
    back = load_trajectory(csv_path)
    for name in ("t", "states", "inputs", "theta", "theta_rate", "progress_input"):
        assert np.array_equal(getattr(back, name), getattr(traj, name)), name
    assert back.method == traj.method
    assert back.shot == traj.shot
    assert dict(back.stats) == dict(traj.stats)
    header = csv_path.read_text().splitlines()[0].split(",")
    for col in ("t_s", "north_m", "up_m", "east_m", "vel_north_m_s", "quad_yaw_deg", "gimbal_yaw_deg",
                "gimbal_pitch_deg", "camera_yaw_deg", "camera_pitch_deg", "theta_m"):
        assert col in header


def test_trajectory_csv_degree_columns_agree_with_states(tmp_path, trajectory):
    import pandas as pd

    csv_path, json_path = save_trajectory(trajectory, tmp_path / "t.csv")
    assert json_path.name == "t.json"
    df = pd.read_csv(csv_path)
    np.testing.assert_allclose(np.radians(df["camera_yaw_deg"]), trajectory.camera_yaw)
    np.testing.assert_allclose(np.radians(df["gimbal_pitch_deg"]), trajectory.gimbal_pitch)
    np.testing.assert_allclose(df["speed_m_s"], trajectory.speed)
    assert df["snap_north_m_s4"].isna().tolist() == [False] * trajectory.n_stages + [True]


screen = st.floats(-1, 1)


@st.composite
def keyframes(draw, n):
    out = []
    for i in range(n):
        pos = [draw(st.floats(-100, 100)), draw(st.floats(1, 60)), draw(st.floats(-100, 100))]
        pos[0] += 3.0 * i  # keep consecutive keyframes apart
        target = None
        if draw(st.booleans()):
            target = Target([draw(st.floats(-50, 50)), draw(st.floats(0, 20)), draw(st.floats(-50, 50))],
                            draw(st.floats(0.1, 10)), draw(st.floats(0.1, 30)), name=draw(st.none() | st.text(max_size=5)))
        box = None
        if draw(st.booleans()):
            u0, v0 = draw(st.floats(-1, 0.8)), draw(st.floats(-1, 0.8))
            box = (u0, v0, u0 + draw(st.floats(0.05, 0.2)), v0 + draw(st.floats(0.05, 0.2)))
        out.append(Keyframe(
            pos, draw(st.floats(-math.pi, math.pi)), draw(st.floats(-math.pi / 2, math.pi / 6)), target=target,
            target_box=box, intended_screen=draw(st.none() | st.tuples(screen, screen)),
            description=draw(st.none() | st.text(max_size=20)),
        ))
    return out


@FAST
@given(st.data())
def test_session_round_trip(tmp_path, data):
    shots = []
    for j in range(data.draw(st.integers(1, 3))):
        kfs = data.draw(keyframes(data.draw(st.integers(2, 4))))
        md = {"description": data.draw(st.text(max_size=30))} if data.draw(st.booleans()) else {}
        origin = GeoOrigin(data.draw(st.floats(-80, 80)), data.draw(st.floats(-179, 179)), 10.0) if data.draw(st.booleans()) else None
        shots.append(Shot(tuple(kfs), shot_id=f"s{j}", fov_y=math.radians(data.draw(st.floats(20, 90))), origin=origin, metadata=md))
    session = Session("P07", data.draw(st.sampled_from(["professional", "hobby", "none"])), "oldtown", tuple(shots),
                      created="2021-05-01T10:00:00Z")
    path = save_session(session, tmp_path / "P07.json")
    back = load_session(path)
    # Numbers are rounded at the file boundary (SESSION_DECIMALS): equal to the stated tolerance
    m, deg, scr = SESSION_TOLERANCE["m"], SESSION_TOLERANCE["deg"], SESSION_TOLERANCE["screen"]
    assert (back.participant, back.expertise, back.scene, back.created) == (session.participant, session.expertise, session.scene, session.created)
    assert len(back.shots) == len(session.shots)
    for a, b in zip(back.shots, session.shots):
        assert (a.shot_id, a.metadata, a.resolution) == (b.shot_id, b.metadata, b.resolution)
        assert (a.origin is None) == (b.origin is None)
        if a.origin is not None:
            assert a.origin.lat_deg == pytest.approx(b.origin.lat_deg, abs=SESSION_TOLERANCE["geo_deg"])
            assert a.origin.lon_deg == pytest.approx(b.origin.lon_deg, abs=SESSION_TOLERANCE["geo_deg"])
        assert math.degrees(a.fov_y) == pytest.approx(math.degrees(b.fov_y), abs=deg)
        for ka, kb in zip(a.keyframes, b.keyframes, strict=True):
            np.testing.assert_allclose(ka.position, kb.position, rtol=0, atol=m)
            assert ka.yaw_deg == pytest.approx(kb.yaw_deg, abs=deg) and ka.pitch_deg == pytest.approx(kb.pitch_deg, abs=deg)
            assert (ka.target is None) == (kb.target is None) and ka.description == kb.description
            if ka.target is not None:
                np.testing.assert_allclose(ka.target.center, kb.target.center, rtol=0, atol=m)
                assert (ka.target.radius, ka.target.height) == pytest.approx((kb.target.radius, kb.target.height), abs=m)
                assert ka.target.name == kb.target.name
            for x, y in ((ka.target_box, kb.target_box), (ka.intended_screen, kb.intended_screen)):
                assert (x is None) == (y is None)
                if x is not None:
                    assert x == pytest.approx(y, abs=scr)
    # what was read back is written back byte for byte: rounding is a fixed point
    again = save_session(back, tmp_path / "again.json")
    assert again.read_bytes() == path.read_bytes()


def _reimport(path, origin):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StudykitWarning)
        return load_shot(path, origin=origin)


SUFFIX = {"litchi": ".csv", "qgc-plan": ".plan", "wpml": ".kmz", "kml": ".kml"}


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.integers(0, 1000), st.sampled_from(sorted(SUFFIX)), st.floats(-60, 60).filter(lambda x: abs(x) > 0.01), st.floats(-179, 179))
def test_export_import_round_trip(tmp_path, make_traj, seed, fmt, lat, lon):
    origin = GeoOrigin(lat, lon, 250.0)
    traj = make_traj(seed, origin=origin)
    path = tmp_path / f"m{seed}{SUFFIX[fmt]}"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StudykitWarning)  # capped speeds
        report = export(traj, path, position_tolerance_m=0.3, angle_tolerance_deg=1.5)
    assert report.format == fmt and report.n_waypoints >= 2
    assert report.max_position_error_m <= 0.3 and report.max_angle_error_deg <= 1.5
    back = _reimport(path, origin)
    assert len(back.keyframes) == report.n_waypoints
    ends = traj.sample([traj.t[0], traj.t[-1]])
    for k, i in ((back.keyframes[0], 0), (back.keyframes[-1], 1)):
        np.testing.assert_allclose(k.position, ends.position[i], atol=0.01)
        assert math.degrees(angle_between(forward(k.yaw, k.pitch), forward(ends.camera_yaw[i], ends.camera_pitch[i]))) < 0.01
    # The reimported waypoints, flown as the export model says, stay near the plan: check at
    # the plan's stages with an independent interpolation (numpy.interp on the KML times).
    if fmt == "kml":
        times = np.asarray(back.metadata["keyframe_times_s"]) + traj.t[0]
        s = traj.sample(traj.t)
        pos = np.stack([np.interp(traj.t, times, back.positions[:, a]) for a in range(3)], axis=1)
        yaw = np.interp(traj.t, times, np.unwrap([k.yaw for k in back.keyframes]))
        pitch = np.interp(traj.t, times, [k.pitch for k in back.keyframes])
        assert np.linalg.norm(pos - s.position, axis=1).max() <= 0.3 + 0.01
        ang = angle_between(forward(yaw, pitch), forward(s.camera_yaw, s.camera_pitch))
        assert math.degrees(ang.max()) <= 1.5 + 0.01


@pytest.mark.parametrize("fmt", sorted(SUFFIX))
def test_shot_export_round_trip(tmp_path, fmt):
    origin = GeoOrigin(46.5, 7.9, 1200.0)
    kfs = (Keyframe([0, 30, 0], 0.2, -0.3), Keyframe([40, 35, 10], 1.0, -0.5), Keyframe([80, 25, -30], 2.5, -1.2))
    shot = Shot(kfs, origin=origin, shot_id="three", metadata={"keyframe_times_s": [0.0, 8.0, 20.0]})
    path = tmp_path / f"three{SUFFIX[fmt]}"
    report = export(shot, path)
    assert report.n_waypoints == 3 and report.max_position_error_m == 0.0
    back = _reimport(path, origin)
    for a, b in zip(back.keyframes, shot.keyframes):
        np.testing.assert_allclose(a.position, b.position, atol=0.01)
        assert math.remainder(a.yaw - b.yaw, 2 * math.pi) == pytest.approx(0.0, abs=1e-4)
        assert a.pitch == pytest.approx(b.pitch, abs=1e-4)
    if fmt == "kml":
        assert back.metadata["keyframe_times_s"] == pytest.approx([0.0, 8.0, 20.0])
    if fmt == "litchi":  # Litchi holds each waypoint's speed toward the next one
        d = np.linalg.norm(np.diff(shot.positions, axis=0), axis=1)
        assert back.metadata["speed_m_s"] == pytest.approx([d[0] / 8, d[1] / 12, d[1] / 12], abs=1e-3)
