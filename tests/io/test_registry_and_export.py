"""The format registry and waypoint selection for export."""

from __future__ import annotations

import math
import zipfile

import numpy as np
import pytest

from studykit.errors import FormatError
from studykit.geometry import angle_between, forward
from studykit.io import export, formats, load_shot, save_trajectory, select_waypoints
from studykit.shot import GeoOrigin, Keyframe, Shot


def test_formats_lists_every_format():
    by_name = {f.name: f for f in formats()}
    assert {"kml", "earth-studio-json", "esp", "litchi", "qgc-plan", "qgc-wpl", "wpml", "session", "trajectory"} <= set(by_name)
    assert {n for n, f in by_name.items() if f.can_export} == {"kml", "litchi", "qgc-plan", "wpml"}
    assert ".waypoints" in by_name["qgc-wpl"].suffixes and ".txt" in by_name["qgc-wpl"].suffixes
    assert by_name["earth-studio-json"].options == ("frame_step",)


def test_json_and_csv_are_sniffed(tmp_path, trajectory):
    csv_path, json_path = save_trajectory(trajectory, tmp_path / "plan")
    assert load_shot(json_path) == load_shot(csv_path)
    assert load_shot(json_path).shot_id == trajectory.shot.shot_id


def _line(n=50, speed=2.0, yaw=0.3):
    """Samples of a constant-velocity straight line with constant camera angles."""
    t = np.linspace(0.0, 10.0, n)
    p = np.stack([speed * t, np.full(n, 20.0), 0.5 * speed * t], axis=1)
    return t, p, np.full(n, yaw), np.full(n, -0.2)


def test_straight_line_needs_two_waypoints():
    idx, e_pos, e_ang = select_waypoints(*_line(), position_tolerance_m=0.01, angle_tolerance_deg=0.1)
    assert idx.tolist() == [0, 49]
    assert e_pos < 1e-9 and e_ang < 1e-6


def _flown_error(t, p, yaw, pitch, idx):
    """Independent check: numpy.interp of the kept samples, compared at every sample."""
    pos = np.stack([np.interp(t, t[idx], p[idx, a]) for a in range(3)], axis=1)
    y = np.interp(t, t[idx], yaw[idx])
    ph = np.interp(t, t[idx], pitch[idx])
    return (np.linalg.norm(pos - p, axis=1).max(),
            math.degrees(angle_between(forward(y, ph), forward(yaw, pitch)).max()))


@pytest.mark.parametrize("tol", [(0.05, 0.5), (0.5, 2.0), (2.0, 10.0)])
def test_selection_meets_tolerance_and_reports_it(tol, make_traj):
    traj = make_traj(3)
    s = traj.sample(np.linspace(traj.t[0], traj.t[-1], 200))
    t, p, yaw, pitch = s.t, s.position, np.unwrap(s.camera_yaw), s.camera_pitch
    idx, e_pos, e_ang = select_waypoints(t, p, yaw, pitch, *tol)
    assert idx[0] == 0 and idx[-1] == len(t) - 1 and np.all(np.diff(idx) > 0)
    check_pos, check_ang = _flown_error(t, p, yaw, pitch, idx)
    assert check_pos == pytest.approx(e_pos, abs=1e-9) and check_ang == pytest.approx(e_ang, abs=1e-6)
    assert e_pos <= tol[0] and e_ang <= tol[1]


def test_looser_tolerance_needs_fewer_waypoints(make_traj):
    traj = make_traj(5)
    s = traj.sample(np.linspace(traj.t[0], traj.t[-1], 200))
    args = (s.t, s.position, np.unwrap(s.camera_yaw), s.camera_pitch)
    counts = [len(select_waypoints(*args, tp, ta)[0]) for tp, ta in ((0.05, 0.5), (0.5, 2.0), (5.0, 20.0))]
    assert counts[0] > counts[1] >= counts[2] >= 2


def test_export_needs_an_origin(tmp_path):
    shot = Shot((Keyframe([0, 10, 0], 0.0, 0.0), Keyframe([10, 10, 0], 0.0, 0.0)))
    with pytest.raises(FormatError, match=r"needs a geodetic origin .* pass origin=GeoOrigin"):
        export(shot, tmp_path / "m.plan")
    report = export(shot, tmp_path / "m.plan", origin=GeoOrigin(47.0, 8.0, 500.0))
    assert report.n_waypoints == 2
    with pytest.raises(FormatError, match=r"the shot has origin .* but origin=.* was passed"):
        export(shot.replace(origin=GeoOrigin(1.0, 1.0)), tmp_path / "m.plan", origin=GeoOrigin(47.0, 8.0, 500.0))
    with pytest.raises(FormatError, match=r"cannot tell the format from suffix '.gpx'"):
        export(shot, tmp_path / "m.gpx", origin=GeoOrigin(47.0, 8.0, 500.0))
    with pytest.raises(FormatError, match=r"format 'esp' cannot export"):
        export(shot, tmp_path / "m.esp", format="esp", origin=GeoOrigin(47.0, 8.0, 500.0))


def test_export_rejects_unflyable_pitch(tmp_path, trajectory):
    states = np.array(trajectory.states)
    states[5, 5] = math.radians(60.0)
    bad = trajectory.replace(states=states)
    with pytest.raises(FormatError, match=r"camera pitch .* outside the gimbal range \[-90°, 30°\]"):
        export(bad, tmp_path / "m.csv", position_tolerance_m=0.001)


def test_wpml_kmz_layout(tmp_path, trajectory):
    report = export(trajectory, tmp_path / "m.kmz")
    with zipfile.ZipFile(report.path) as z:
        assert sorted(z.namelist()) == ["wpmz/template.kml", "wpmz/waylines.wpml"]
        wpml = z.read("wpmz/waylines.wpml").decode()
    assert wpml.count("<wpml:waypointHeadingAngle>") == report.n_waypoints
    assert wpml.count("gimbalEvenlyRotate") == report.n_waypoints - 1
    assert "<wpml:executeHeightMode>relativeToStartPoint</wpml:executeHeightMode>" in wpml


KML = """<?xml version="1.0" encoding="UTF-8"?>
<kml xmlns="http://www.opengis.net/kml/2.2" xmlns:gx="http://www.google.com/kml/ext/2.2"><Document><name>doc</name>
{body}
</Document></kml>"""


def _cam(lat, tilt=80):
    return (f"<Camera><longitude>8.54</longitude><latitude>{lat}</latitude><altitude>500</altitude><tilt>{tilt}</tilt>"
            "<altitudeMode>absolute</altitudeMode></Camera>")


def test_kml_with_several_tours_and_a_folder_of_views(tmp_path):
    tour = "<gx:Tour><name>{n}</name><gx:Playlist>{f}</gx:Playlist></gx:Tour>"
    fly = "<gx:FlyTo><gx:duration>3</gx:duration>{c}</gx:FlyTo>"
    body = (tour.format(n="a", f=fly.format(c=_cam(47.0)) + fly.format(c=_cam(47.001)))
            + tour.format(n="a", f=fly.format(c=_cam(47.01)) + fly.format(c=_cam(47.011)) + fly.format(c=_cam(47.012)))
            + "<Folder><name>views</name><Placemark>" + _cam(47.1) + "</Placemark><Placemark>" + _cam(47.101)
            + "</Placemark></Folder>")
    path = tmp_path / "many.kml"
    path.write_text(KML.format(body=body))
    from studykit.io import load_shots

    shots = load_shots(path)
    assert [s.shot_id for s in shots] == ["a", "a-2", "views"]
    assert [len(s.keyframes) for s in shots] == [2, 3, 2]
    assert len({s.origin for s in shots}) == 1  # one local frame for the whole file
    with pytest.raises(FormatError, match=r"holds 3 shots \['a', 'a-2', 'views'\]"):
        load_shot(path)
    assert load_shot(path, shot="views").keyframes[1].position[0] > 11_000


def test_xml_entities_are_not_expanded(tmp_path):
    body = "<gx:Tour><name>&boom;</name><gx:Playlist></gx:Playlist></gx:Tour>"
    text = KML.format(body=body).replace('<kml ', '<!DOCTYPE kml [<!ENTITY boom "exploded">]>\n<kml ', 1)
    path = tmp_path / "entity.kml"
    path.write_text(text)
    with pytest.raises(FormatError) as err:
        load_shot(path)
    assert "exploded" not in str(err.value)


def test_real_kml_starts_with_a_bom(real_file):
    src = real_file("google_earth/Touring.Complete_Demo.kml")
    assert src.read_bytes().startswith(b"\xef\xbb\xbf")  # the real file's quirk that the importer handles


def test_bom_is_accepted(tmp_path, real_file):
    path = tmp_path / "bom.csv"
    path.write_bytes(b"\xef\xbb\xbf" + (real_file("drone_missions/waypoints.csv")).read_bytes())
    with pytest.warns(Warning):
        assert len(load_shot(path).keyframes) == 52


def test_registry_is_one_way():
    """Issue 15: the format modules only expose FORMATS; the registry imports them, never the
    other way round (no module of studykit.io but the registry's users imports _registry)."""
    import ast
    import importlib
    from pathlib import Path

    from studykit.io import _registry
    from studykit.io._format import FormatSpec

    folder = Path(_registry.__file__).parent
    for name in _registry.FORMAT_MODULES:
        tree = ast.parse((folder / f"{name}.py").read_text(encoding="utf-8"))
        imported = {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
        imported |= {a.name for node in ast.walk(tree) if isinstance(node, ast.Import) for a in node.names}
        assert not any(m and m.endswith("_registry") for m in imported), name
        specs = importlib.import_module(f"studykit.io.{name}").FORMATS
        assert specs and all(isinstance(s, FormatSpec) for s in specs), name
    listed = [f.name for f in formats()]
    assert listed == [s.name for m in _registry.FORMAT_MODULES for s in importlib.import_module(f"studykit.io.{m}").FORMATS]
