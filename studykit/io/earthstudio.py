"""Google Earth Studio: the "3D tracking data" JSON export and ``.esp`` project files.

Tracking JSON. ``cameraFrames`` give each frame's ECEF ``position`` and ``rotation`` and the
``coordinate`` (latitude, longitude, altitude) it corresponds to; ``trackPoints`` become
target candidates (``metadata["target_candidates"]``, cylinders standing on the points).
Earth Studio's ECEF is that of a sphere (radius 6 371 010 m in the files we have seen,
where WGS84 would put the camera 20 km off); the importer finds which of the sphere and
WGS84 makes ``position`` agree with ``coordinate`` (refusing files where neither does),
converts ECEF to latitude, longitude and height on that datum, and places those geodetic
coordinates in the local frame with WGS84 like every other format. ``rotation`` is the camera-to-ECEF
rotation as intrinsic XYZ Euler angles in degrees (three.js order) with the camera looking
along its +Z axis and −Y up (x right, y down, z forward): of the axis conventions this is
the one that gives the exported cameras zero roll (the OpenGL reading, −Z forward and +Y
up, turns the same cameras upside down). Any remaining roll is dropped with a warning. Frame ``i`` is at
``i / frameRate`` s; a frame count that disagrees with ``numFrames`` is reported.

``.esp`` project. Camera attributes (longitude, latitude, altitude, rotationX = heading,
rotationY = tilt with 0 looking down) are keyframed as normalised values in
``[minValueRange, maxValueRange]``; keyframe ``time`` is a fraction of the scene duration.
Earth Studio does not document the *logarithmic* altitude model; we read it as geometric
interpolation ``min·(max/min)^v`` and warn. The camera-target effect's point of interest
becomes every keyframe's target. Bezier easing between keyframes is not needed for the
keyframes themselves; an attribute without a keyframe at some keyframe time is interpolated
linearly (with a warning).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pymap3d
from scipy.spatial.transform import Rotation

from ..geometry import forward, yaw_pitch_from_direction
from ..shot import GeoOrigin, Target
from . import _geo
from ._common import GeoPoint, ImportOptions, View, build_shot, fail, finite, json_path, read_json, warn
from ._format import FormatSpec

__all__ = ["load_tracking_json", "load_esp", "GES_SPHERE_RADIUS_M"]

GES_SPHERE_RADIUS_M = 6371010.0
_SPHERE = pymap3d.Ellipsoid(GES_SPHERE_RADIUS_M, GES_SPHERE_RADIUS_M, model="earth-studio-sphere")
_DATUM_TOLERANCE_M = 1.0


def _get(obj, key, path, parts, kind=(dict,), what="a value"):
    if not isinstance(obj, dict) or key not in obj:
        raise fail(path, f"missing {key!r}; expected {what}", json_at=json_path(parts))
    v = obj[key]
    if not isinstance(v, kind):
        raise fail(path, f"{v!r}: expected {what}", json_at=json_path(parts + (key,)))
    return v


def _num(obj, key, path, parts) -> float:
    if not isinstance(obj, dict) or key not in obj:
        raise fail(path, f"missing {key!r}; expected a number", json_at=json_path(parts))
    v = obj[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise fail(path, f"{v!r}: expected a number", json_at=json_path(parts + (key,)))
    return finite(v, path, key, json_at=json_path(parts + (key,)))


def _xyz(obj, path, parts) -> np.ndarray:
    return np.array([_num(obj, k, path, parts) for k in "xyz"])


def _pick_datum(ecef: np.ndarray, geo: np.ndarray, path):
    """The ellipsoid (WGS84 or Earth Studio's sphere) that maps ``ecef`` to ``geo``."""
    best = None
    for ell in (_SPHERE, _geo.WGS84):
        x, y, z = pymap3d.geodetic2ecef(geo[:, 0], geo[:, 1], geo[:, 2], ell=ell)
        err = np.linalg.norm(np.stack([x, y, z], axis=1) - ecef, axis=1)
        if best is None or err.max() < best[1].max():
            best = (ell, err)
    ell, err = best
    if err.max() > _DATUM_TOLERANCE_M:
        k = int(err.argmax())
        raise fail(
            path,
            f"position and coordinate disagree by {err[k]:.1f} m on both WGS84 and Earth Studio's sphere; expected "
            "an Earth Studio export whose ECEF positions match its latitude/longitude/altitude",
            json_at=f"$.cameraFrames[{k}]",
        )
    return ell


def load_tracking_json(path: Path, opts: ImportOptions) -> list:
    """The shot of an Earth Studio 3D tracking export (module docstring)."""
    opts.check_extra("earth-studio-json", ("frame_step",))
    step = opts.extra.get("frame_step", 1)
    if not isinstance(step, int) or step < 1:
        raise fail(path, f"frame_step={step!r}: expected a positive integer")
    d = read_json(path, "Earth Studio tracking")
    if not isinstance(d, dict):
        raise fail(path, "expected a JSON object with cameraFrames", json_at="$")
    frames = _get(d, "cameraFrames", path, (), (list,), "a list of camera frames")
    if len(frames) < 2:
        raise fail(path, f"{len(frames)} camera frame(s); a shot needs at least two", json_at="$.cameraFrames")
    fps = _num(d, "frameRate", path, ())
    if fps <= 0:
        raise fail(path, f"frameRate {fps}: expected > 0", json_at="$.frameRate")
    n_declared = d.get("numFrames")
    if n_declared is not None and n_declared != len(frames):
        warn(
            f"{path}: numFrames is {n_declared} but the file has {len(frames)} cameraFrames; all frames are used, "
            f"frame i at t = i / {fps:g} s (last at {(len(frames) - 1) / fps:g} s)"
        )
    ecef, geo, rot, fovs = [], [], [], []
    for i, f in enumerate(frames):
        parts = ("cameraFrames", i)
        ecef.append(_xyz(_get(f, "position", path, parts, what="an object with x, y, z"), path, parts + ("position",)))
        c = _get(f, "coordinate", path, parts, what="an object with latitude, longitude, altitude")
        geo.append([_num(c, k, path, parts + ("coordinate",)) for k in ("latitude", "longitude", "altitude")])
        rot.append(_xyz(_get(f, "rotation", path, parts, what="an object with x, y, z (degrees)"), path, parts + ("rotation",)))
        fovs.append(_num(f, "fovVertical", path, parts) if "fovVertical" in f else None)
    ecef, geo, rot = np.array(ecef), np.array(geo), np.array(rot)
    ell = _pick_datum(ecef, geo, path)
    # ECEF -> latitude/longitude/height on Earth Studio's own datum; those are then taken as
    # WGS84 geodetic coordinates (what Earth Studio displays) for the local frame.
    lat, lon, alt = pymap3d.ecef2geodetic(ecef[:, 0], ecef[:, 1], ecef[:, 2], ell=ell)
    # Camera-to-ECEF rotation; its columns are the camera's axes in ECEF. Each camera's
    # axes are read in its own ENU frame (the datum's normal at its latitude).
    R = Rotation.from_euler("XYZ", rot, degrees=True).as_matrix()
    fwd = _enu_world(R[:, :, 2], lat, lon)
    cam_up = _enu_world(-R[:, :, 1], lat, lon)
    heading, pitch = (np.degrees(a) for a in yaw_pitch_from_direction(fwd))
    rolls = _rolls(fwd, cam_up)
    keep = list(range(0, len(frames), step))
    if keep[-1] != len(frames) - 1:
        keep.append(len(frames) - 1)
    dropped_roll = [f"frame {i}: {math.degrees(rolls[i]):.3f}°" for i in keep if abs(rolls[i]) > math.radians(0.01)]
    if dropped_roll:
        warn(f"{path}: dropped camera roll (a gimbal camera flies with roll 0): " + "; ".join(dropped_roll))
    views = [
        View(where=f"{path}: $.cameraFrames[{i}]", lat_deg=float(lat[i]), lon_deg=float(lon[i]), alt_m=float(alt[i]),
             heading_deg=float(heading[i]), pitch_deg=float(pitch[i]), time_s=i / fps)
        for i in keep
    ]
    origin = opts.origin or GeoOrigin(float(lat[0]), float(lon[0]), opts.ground())
    cands = []
    for j, tp in enumerate(d.get("trackPoints", []) or []):
        parts = ("trackPoints", j)
        q = _xyz(_get(tp, "position", path, parts, what="an object with x, y, z"), path, parts + ("position",))
        p = _geo.geodetic_to_local(*pymap3d.ecef2geodetic(q[0], q[1], q[2], ell=ell), origin)
        cands.append(Target(p + np.array([0.0, opts.target_height_m / 2, 0.0]), opts.target_radius_m, opts.target_height_m,
                            name=tp.get("name") if isinstance(tp.get("name"), str) else f"Track Point {j + 1}"))
    w, h = d.get("width"), d.get("height")
    res = (int(w), int(h)) if isinstance(w, int) and isinstance(h, int) and w > 0 and h > 0 else None
    fov = fovs[0]
    if fov is not None and any(f != fov for f in fovs):
        warn(f"{path}: fovVertical changes between frames ({min(fovs)}–{max(fovs)}°); the shot uses the first, {fov}°")
    return [build_shot(views, opts, path=path, origin=origin, shot_id=str(d.get("name") or path.stem), fov_y_deg=fov,
                       resolution=res, candidates=cands,
                       metadata={"source_format": "earth-studio-json", "frame_rate": fps,
                                 "ecef_model": ell.model if hasattr(ell, "model") else "wgs84"})]


def _enu_world(v: np.ndarray, lat, lon) -> np.ndarray:
    """ECEF vectors (K, 3) in the world frames (north, up, east) at (lat, lon) (K,)."""
    e, n, u = pymap3d.ecef2enuv(v[:, 0], v[:, 1], v[:, 2], lat, lon)
    return np.stack([n, u, e], axis=1)


def _rolls(fwd: np.ndarray, cam_up: np.ndarray) -> np.ndarray:
    """Signed roll (rad) of cameras (K, 3 axes, each in its own ENU frame): the angle of
    their up axis from the zero-roll up axis."""
    right0 = np.cross(fwd, np.array([0.0, 1.0, 0.0]))
    norm = np.linalg.norm(right0, axis=1, keepdims=True)
    out = np.zeros(len(fwd))
    ok = norm[:, 0] > 1e-9  # looking straight up or down: roll and heading coincide
    right0 = right0[ok] / norm[ok]
    up0 = np.cross(right0, fwd[ok])
    out[ok] = np.arctan2(np.sum(np.cross(up0, cam_up[ok]) * fwd[ok], axis=1), np.sum(up0 * cam_up[ok], axis=1))
    return out


# ---------------------------------------------------------------- .esp

_RANGES = {
    "longitude": (-180.0, 180.0), "latitude": (-90.0, 90.0), "altitude": (1.0, 65117481.0),
    "longitudePOI": (-180.0, 180.0), "latitudePOI": (-90.0, 90.0), "altitudePOI": (1.0, 65117481.0),
    "rotationX": (0.0, 360.0), "rotationY": (0.0, 180.0), "rotationZ": (-180.0, 180.0),
    "influence": (0.0, 1.0),
}


def _find(node, kind: str, parts=()):
    """Depth-first search for the attribute ``{"type": kind}``; returns (node, parts) or None."""
    if isinstance(node, dict):
        if node.get("type") == kind:
            return node, parts
        for k, v in node.items():
            if isinstance(v, (dict, list)):
                r = _find(v, kind, parts + (k,))
                if r is not None:
                    return r
    elif isinstance(node, list):
        for i, v in enumerate(node):
            r = _find(v, kind, parts + (i,))
            if r is not None:
                return r
    return None


class _Attr:
    """One keyframed Earth Studio attribute decoded to real units."""

    def __init__(self, node, parts, kind, path, logarithmic: bool):
        self.kind, self.where = kind, json_path(parts)
        value = node.get("value") or {}
        if not isinstance(value, dict):
            raise fail(path, f"{value!r}: expected an object", json_at=json_path(parts + ("value",)))
        lo, hi = _RANGES[kind]
        lo = finite(value.get("minValueRange", lo), path, "minValueRange", json_at=json_path(parts + ("value",)))
        hi = finite(value.get("maxValueRange", hi), path, "maxValueRange", json_at=json_path(parts + ("value",)))
        self.logarithmic = bool(value.get("logarithmic", logarithmic)) and kind.startswith("altitude")
        if self.logarithmic and lo <= 0:
            raise fail(path, f"logarithmic altitude with minValueRange {lo}: expected > 0", json_at=json_path(parts + ("value",)))
        self.lo, self.hi = lo, hi
        kfs = node.get("keyframes")
        self.times, self.values = [], []
        if kfs:
            if not isinstance(kfs, list):
                raise fail(path, "expected a list of keyframes", json_at=json_path(parts + ("keyframes",)))
            for i, kf in enumerate(kfs):
                kp = parts + ("keyframes", i)
                t = finite(kf.get("time") if isinstance(kf, dict) else None, path, "time", json_at=json_path(kp))
                v = finite(kf.get("value"), path, "value", json_at=json_path(kp))
                self.times.append(t)
                self.values.append(self.decode(v))
        elif "relative" in value:
            self.values = [self.decode(finite(value["relative"], path, "relative", json_at=json_path(parts + ("value",))))]
            self.times = [0.0]
        else:
            raise fail(path, f"attribute {kind!r} has neither keyframes nor a value.relative", json_at=json_path(parts))
        order = np.argsort(self.times)
        self.times = np.asarray(self.times)[order]
        self.values = np.asarray(self.values)[order]

    def decode(self, v: float) -> float:
        if self.logarithmic:
            return self.lo * (self.hi / self.lo) ** v
        return self.lo + v * (self.hi - self.lo)

    def at(self, t: float) -> tuple[float, bool]:
        """Value at scene fraction ``t`` and whether it was interpolated (no keyframe at t)."""
        hit = np.isclose(self.times, t, atol=1e-9)
        if hit.any():
            return float(self.values[hit.argmax()]), False
        return float(np.interp(t, self.times, self.values)), len(self.times) > 1


def load_esp(path: Path, opts: ImportOptions) -> list:
    """The shot of an Earth Studio ``.esp`` project (module docstring)."""
    opts.check_extra("esp")
    d = read_json(path, "Earth Studio project (.esp)")
    scenes = _get(d, "scenes", path, (), (list,), "a list of scenes")
    if not scenes:
        raise fail(path, "no scenes; expected one", json_at="$.scenes")
    if len(scenes) > 1:
        warn(f"{path}: {len(scenes)} scenes; only the first is read")
    scene = scenes[0]
    settings = _get(d, "settings", path, (), (dict,), "an object with frameRate and duration")
    fps = _num(settings, "frameRate", path, ("settings",))
    duration = _num(scene, "duration", path, ("scenes", 0)) if "duration" in scene else _num(settings, "duration", path, ("settings",))
    log_model = bool((scene.get("animationModel") or {}).get("logarithmic", False))

    def attr(kind, required=True):
        found = _find(scene, kind, ("scenes", 0))
        if found is None:
            if required:
                raise fail(path, f"no camera attribute {kind!r}; expected it in the scene's cameraGroup", json_at="$.scenes[0]")
            return None
        return _Attr(found[0], found[1], kind, path, log_model)

    lon, lat, alt = attr("longitude"), attr("latitude"), attr("altitude")
    pan, tilt = attr("rotationX"), attr("rotationY")
    roll = attr("rotationZ", required=False)
    camera = [a for a in (lon, lat, alt, pan, tilt) if a is not None]
    times = np.unique(np.concatenate([a.times for a in camera if len(a.times) > 1] or [np.array([0.0])]))
    if len(times) < 2:
        raise fail(path, "the camera has fewer than two keyframe times; a shot needs at least two keyframes", json_at="$.scenes[0]")
    poi = None
    plon, plat, palt = attr("longitudePOI", False), attr("latitudePOI", False), attr("altitudePOI", False)
    if plon is not None and plat is not None and palt is not None:
        poi = GeoPoint(plat.at(0.0)[0], plon.at(0.0)[0], palt.at(0.0)[0])
    influence = attr("influence", False) if poi is not None else None
    interpolated, views, rolls = [], [], []
    for t in times:
        vals = {}
        for a in camera:
            vals[a.kind], interp = a.at(t)
            if interp:
                interpolated.append(f"{a.kind} at t = {t:g}")
        if roll is not None and len(roll.values) and abs(roll.at(t)[0]) > 1e-9:
            rolls.append(f"t = {t:g}: {roll.at(t)[0]:g}°")
        views.append(View(
            where=f"{path}: $.scenes[0] keyframe time {t:g}",
            lat_deg=vals["latitude"], lon_deg=vals["longitude"], alt_m=vals["altitude"],
            heading_deg=vals["rotationX"], pitch_deg=vals["rotationY"] - 90.0,
            time_s=float(t * duration / fps), target=poi, target_name="point of interest" if poi else None,
            extra={"poi_influence": influence.at(t)[0]} if influence is not None else {},
        ))
    if interpolated:
        warn(f"{path}: attribute values without a keyframe at a keyframe time were interpolated linearly "
             f"(Earth Studio eases them): {'; '.join(interpolated)}")
    if rolls:
        warn(f"{path}: dropped camera roll (rotationZ; a gimbal camera flies with roll 0): " + "; ".join(rolls))
    if alt.logarithmic or (palt is not None and palt.logarithmic):
        warn(f"{path}: Earth Studio's logarithmic altitude model is undocumented; altitudes were read as "
             "min·(max/min)^value (check them against Earth Studio's altitude display)")
    origin = opts.origin or GeoOrigin(views[0].lat_deg, views[0].lon_deg, opts.ground())
    _check_poi_aim(views, poi, origin, path)
    dims = settings.get("dimensions") or {}
    res = (int(dims["width"]), int(dims["height"])) if isinstance(dims.get("width"), int) and isinstance(dims.get("height"), int) else None
    name = settings.get("name") if isinstance(settings.get("name"), str) else path.stem
    return [build_shot(views, opts, path=path, origin=origin, shot_id=name, resolution=res,
                       metadata={"source_format": "esp", "frame_rate": fps, "duration_frames": duration})]


def _check_poi_aim(views, poi, origin, path) -> None:
    """Warn where the camera target effect is fully on but the rotation keyframes do not aim
    at the point of interest (the keyframes keep the rotation values)."""
    if poi is None:
        return
    target = _geo.geodetic_to_local(poi.lat_deg, poi.lon_deg, poi.alt_m, origin)
    off = []
    for v in views:
        if v.extra.get("poi_influence", 0.0) < 0.999:
            continue
        cam = _geo.geodetic_to_local(v.lat_deg, v.lon_deg, v.alt_m, origin)
        yaw, pitch = _geo.direction_to_local(v.heading_deg, v.pitch_deg, v.lat_deg, v.lon_deg, origin)
        d = target - cam
        angle = math.degrees(float(np.arccos(np.clip(np.dot(forward(yaw, pitch), d / np.linalg.norm(d)), -1, 1))))
        if angle > 2.0:
            off.append(f"t = {v.time_s:g} s: {angle:.1f}°")
    if off:
        warn(f"{path}: where the camera-target effect is fully on, the rotation keyframes miss the point of interest "
             f"({'; '.join(off)}); the keyframes keep the rotation values (the POI altitude depends on the "
             "undocumented altitude model)")


#: this module's formats, assembled by :mod:`studykit.io._registry`
FORMATS = (
    FormatSpec("earth-studio-json", (".json",), "Google Earth Studio 3D tracking export (cameraFrames, trackPoints)",
        load=load_tracking_json,
        sniff=lambda text: '"cameraFrames"' in text,
        options=("frame_step",)),
    FormatSpec("esp", (".esp",), "Google Earth Studio project (.esp): keyframed camera, point of interest",
        load=load_esp),
)
