"""MAVLink missions: QGroundControl ``.plan`` (JSON) and ``QGC WPL 110`` text files
(``.waypoints``/``.txt``), import; ``.plan`` export.

Both become one list of mission items (command, frame, seven params) read by one
interpreter. Keyframes come from the navigation commands with a position (NAV_WAYPOINT,
SPLINE_WAYPOINT, LOITER_*, TAKEOFF, LAND); an item at latitude = longitude = 0 means "here"
and stays with the previous keyframe (e.g. LOITER_TIME after a waypoint). Heights: frame 0
(GLOBAL) above sea level, taken as ellipsoidal; frame 3 (RELATIVE_ALT) above home; frame 10
(TERRAIN_ALT) above a flat ground at home height (warned). Home is ``plannedHomePosition``
(.plan) or item 0 (WPL, the ArduPilot/QGC convention) and is the default origin.

Camera orientation: a waypoint's yaw (param 4) where given, else the heading toward the next
keyframe (the autopilots' default; warned); CONDITION_YAW (absolute or relative, param 4)
sets the next keyframe's yaw. DO_MOUNT_CONTROL (param 1 pitch, param 3 yaw) and
DO_GIMBAL_MANAGER_PITCHYAW (param 1 pitch, param 2 yaw; earth-frame yaw with flag 16, else
relative to the vehicle) set the gimbal until changed. DO_SET_ROI / DO_SET_ROI_LOCATION make
the following keyframes look at the region of interest (yaw and pitch toward it, the ROI as
their target) until DO_SET_ROI_NONE or an ROI at 0, 0; every ROI is a target candidate.
DO_CHANGE_SPEED is kept as per-keyframe speed; before the first one the keyframes get the
plan's default speed — ``hoverSpeed`` for multirotors, ``cruiseSpeed`` for fixed-wing and
VTOL ``vehicleType`` s, as QGC's plan format defines them. Every other command is dropped
with a warning that lists it.

Export (``.plan``): per waypoint a DO_CHANGE_SPEED when the speed toward it changes, a
DO_GIMBAL_MANAGER_PITCHYAW with the gimbal pitch, and a NAV_WAYPOINT (frame 3, height above
the origin as home) whose yaw is the camera heading (the gimbal does not yaw).
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import common as mav

from ..errors import FormatError
from ..shot import GeoOrigin, Target
from . import _geo
from ._common import GeoPoint, ImportOptions, View, atomic_write_text, build_shot, fail, finite, json_path, read_json, read_text, warn
from ._format import FormatSpec

__all__ = ["MissionItem", "load_plan", "load_wpl", "write_plan", "mission_shot"]

_NAV_POSITION = {
    mav.MAV_CMD_NAV_WAYPOINT, mav.MAV_CMD_NAV_SPLINE_WAYPOINT, mav.MAV_CMD_NAV_LOITER_UNLIM,
    mav.MAV_CMD_NAV_LOITER_TURNS, mav.MAV_CMD_NAV_LOITER_TIME, mav.MAV_CMD_NAV_LOITER_TO_ALT,
    mav.MAV_CMD_NAV_TAKEOFF, mav.MAV_CMD_NAV_LAND,
}
_FRAMES = {0: "amsl", 5: "amsl", 3: "relative", 6: "relative", 10: "terrain", 11: "terrain", 2: "mission"}
_YAW_LOCK = 16  # GIMBAL_MANAGER_FLAGS_YAW_LOCK: yaw in the earth frame


def _cmd_name(cmd: int) -> str:
    e = mav.enums["MAV_CMD"].get(cmd)
    return e.name.replace("MAV_CMD_", "") if e is not None else f"command {cmd}"


@dataclasses.dataclass(frozen=True)
class MissionItem:
    """One mission item: ``params`` has 7 entries, NaN where the file has null/NaN;
    ``where`` is its JSON path or line."""

    command: int
    frame: int
    params: tuple[float, ...]
    where: str
    extra: dict = dataclasses.field(default_factory=dict)


def _param(v, path, at: str) -> float:
    if v is None:
        return math.nan
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise fail(path, f"{v!r}: expected a number or null", json_at=at)
    return float(v)


def _plan_items(path: Path):
    d = read_json(path, "QGroundControl .plan")
    if not isinstance(d, dict) or d.get("fileType") != "Plan":
        raise fail(path, 'expected a QGroundControl plan with "fileType": "Plan"', json_at="$.fileType")
    mission = d.get("mission")
    if not isinstance(mission, dict) or not isinstance(mission.get("items"), list):
        raise fail(path, "expected mission.items, a list of mission items", json_at="$.mission.items")
    home = mission.get("plannedHomePosition")
    home_origin = None
    if home is not None:
        if not (isinstance(home, list) and len(home) == 3):
            raise fail(path, f"{home!r}: expected [lat, lon, alt]", json_at="$.mission.plannedHomePosition")
        h = [finite(x, path, "plannedHomePosition", json_at="$.mission.plannedHomePosition") for x in home]
        home_origin = GeoOrigin(*h)
    items, skipped = [], []
    for i, it in enumerate(mission["items"]):
        at = json_path(("mission", "items", i))
        if not isinstance(it, dict):
            raise fail(path, "expected a mission item object", json_at=at)
        if it.get("type") != "SimpleItem":
            skipped.append(f"{at} ({it.get('type')!r} {it.get('complexItemType', '')})".strip())
            continue
        for key in ("command", "frame", "params"):
            if key not in it:
                raise fail(path, f"missing {key!r}", json_at=at)
        params = it["params"]
        if not isinstance(params, list) or len(params) != 7:
            raise fail(path, f"params {params!r}: expected a list of 7 numbers or nulls", json_at=at + ".params")
        p = tuple(_param(v, path, f"{at}.params[{k}]") for k, v in enumerate(params))
        extra = {"altitude_mode": it.get("AltitudeMode"), "altitude": it.get("Altitude")}
        items.append(MissionItem(int(it["command"]), int(it["frame"]), p, at, extra))
    if skipped:
        warn(f"{path}: dropped unsupported complex mission items: " + "; ".join(skipped))
    return items, home_origin, _default_speed(mission, path)


#: MAV_TYPEs that fly missions as fixed wings: QGC's plan format gives them ``cruiseSpeed``;
#: every other vehicle (multirotors, helicopters, rovers) flies at ``hoverSpeed``.
_FIXED_WING_TYPES = frozenset(
    e for name, e in vars(mav).items() if name == "MAV_TYPE_FIXED_WING" or name.startswith("MAV_TYPE_VTOL_")
)


def _default_speed(mission: dict, path: Path) -> float | None:
    """The mission's default forward speed (m/s): QGC's plan format keeps two, ``cruiseSpeed``
    for fixed-wing and VTOL vehicles and ``hoverSpeed`` for multirotors, chosen by
    ``vehicleType`` (MAV_TYPE; without it, ``hoverSpeed`` where given: studykit plans camera
    drones)."""
    kind = mission.get("vehicleType")
    fixed_wing = isinstance(kind, int) and not isinstance(kind, bool) and kind in _FIXED_WING_TYPES
    key = "cruiseSpeed" if fixed_wing or (kind is None and "hoverSpeed" not in mission) else "hoverSpeed"
    value = mission.get(key)
    if value is None:
        return None
    speed = finite(value, path, key, json_at=f"$.mission.{key}")
    return speed if speed > 0 else None


def _wpl_items(path: Path):
    lines = read_text(path).splitlines()
    if not lines or not lines[0].strip().startswith("QGC WPL"):
        raise fail(path, f"first line {lines[0] if lines else ''!r}: expected 'QGC WPL 110'", line=1)
    version = lines[0].split()[-1]
    if version != "110":
        raise fail(path, f"QGC WPL version {version}: expected 110", line=1)
    items, home = [], None
    for n, raw in enumerate(lines[1:], start=2):
        if not raw.strip():
            continue
        f = raw.split()
        if len(f) != 12:
            raise fail(path, f"{len(f)} fields; expected 12 (seq, current, frame, command, p1..p7, autocontinue)", line=n)
        vals = [finite(x, path, f"field {k + 1}", line=n) if x.lower() != "nan" else math.nan for k, x in enumerate(f)]
        seq, frame, cmd = int(vals[0]), int(vals[2]), int(vals[3])
        item = MissionItem(cmd, frame, tuple(vals[4:11]), f"line {n}")
        if seq == 0 and home is None and not items:
            # Item 0 of an ArduPilot/QGC WPL file is the home position (absolute height).
            if not all(math.isfinite(v) for v in vals[8:11]):
                raise fail(path, "home item 0 lacks latitude/longitude/altitude", line=n)
            home = GeoOrigin(vals[8], vals[9], vals[10])
            continue
        items.append(item)
    return items, home, None


def mission_shot(items, home: GeoOrigin | None, path: Path, opts: ImportOptions, cruise=None):
    """The Shot of a list of :class:`MissionItem` (module docstring)."""
    origin = opts.origin or home
    if origin is None:
        first = next((it for it in items if it.command in _NAV_POSITION and it.params[4] and it.params[5]), None)
        if first is None:
            raise fail(path, "no home position and no waypoint with coordinates; expected at least two waypoints")
        origin = GeoOrigin(first.params[4], first.params[5], opts.ground())
    home_h = opts.ground_alt_m if opts.ground_alt_m is not None else (home.alt_m if home is not None else origin.alt_m)
    views: list[View] = []
    dropped, auto_yaw, terrain, rois = [], [], [], []
    gimbal_pitch, gimbal_yaw, gimbal_yaw_earth = 0.0, math.nan, False
    pending_yaw, roi, speed = None, None, cruise

    def height(it: MissionItem, value: float) -> float:
        kind = _FRAMES.get(it.frame)
        if kind is None or kind == "mission":
            e = mav.enums["MAV_FRAME"].get(it.frame)
            raise fail(path, f"{it.where}: frame {it.frame} ({e.name if e else 'unknown'}) is not supported for a "
                             "position; expected 0/5 (global), 3/6 (relative to home) or 10/11 (terrain)")
        if not math.isfinite(value):
            if it.extra.get("altitude") is not None and it.extra.get("altitude_mode") == 3:
                terrain.append(it.where)
                return home_h + float(it.extra["altitude"])
            raise fail(path, f"{it.where}: altitude (param 7) is null; expected a height")
        if kind == "amsl":
            return value
        if kind == "terrain":
            terrain.append(it.where)
        return home_h + value

    for it in items:
        c, p = it.command, it.params
        if c in _NAV_POSITION:
            lat, lon = p[4], p[5]
            here = (not math.isfinite(lat) or not math.isfinite(lon)) or (lat == 0.0 and lon == 0.0)
            if here and c == mav.MAV_CMD_NAV_TAKEOFF and not views:
                lat, lon, here = origin.lat_deg, origin.lon_deg, False
            if here:
                if not views:
                    raise fail(path, f"{it.where}: {_cmd_name(c)} at the current position before any waypoint")
                if pending_yaw is not None:
                    views[-1].heading_deg, pending_yaw = pending_yaw, None
                continue
            if not (-90 <= lat <= 90 and -180 <= lon <= 180):
                raise fail(path, f"{it.where}: latitude {lat} / longitude {lon}: expected [-90, 90] / [-180, 180]")
            yaw_param = p[3] if c in (mav.MAV_CMD_NAV_WAYPOINT, mav.MAV_CMD_NAV_LOITER_TIME, mav.MAV_CMD_NAV_LOITER_UNLIM,
                                      mav.MAV_CMD_NAV_TAKEOFF, mav.MAV_CMD_NAV_LAND) else math.nan
            if c in (mav.MAV_CMD_NAV_LOITER_TIME, mav.MAV_CMD_NAV_LOITER_UNLIM):
                yaw_param = math.nan  # param 4 of loiters is the exit direction flag, not a yaw
            heading = pending_yaw if pending_yaw is not None else (yaw_param if math.isfinite(yaw_param) else None)
            pending_yaw = None
            view = View(where=f"{path}: {it.where}", lat_deg=lat, lon_deg=lon, alt_m=height(it, p[6]), heading_deg=heading,
                        pitch_deg=gimbal_pitch, extra={"command": _cmd_name(c), "speed_m_s": speed})
            if roi is not None:
                view.look_at, view.target, view.target_name = roi, roi, "ROI"
            if heading is not None and math.isfinite(gimbal_yaw):
                view.heading_deg = gimbal_yaw if gimbal_yaw_earth else heading + gimbal_yaw
            elif heading is None and math.isfinite(gimbal_yaw) and gimbal_yaw_earth:
                view.heading_deg = gimbal_yaw
            views.append(view)
        elif c == mav.MAV_CMD_CONDITION_YAW:
            angle = p[0]
            if p[3] == 1:  # relative to the current heading; param 3 the direction
                sign = -1.0 if p[2] == -1 else 1.0
                pending_yaw = _current_heading(views, origin) + sign * angle
            else:
                pending_yaw = angle
            pending_yaw %= 360.0
        elif c == mav.MAV_CMD_DO_MOUNT_CONTROL:
            if math.isfinite(p[0]):
                gimbal_pitch = p[0]
            if math.isfinite(p[2]):
                gimbal_yaw, gimbal_yaw_earth = p[2], False
        elif c == mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW:
            if math.isfinite(p[0]):
                gimbal_pitch = p[0]
            if math.isfinite(p[1]):
                flags = int(p[4]) if math.isfinite(p[4]) else 0
                gimbal_yaw, gimbal_yaw_earth = p[1], bool(flags & _YAW_LOCK)
        elif c in (mav.MAV_CMD_DO_SET_ROI, mav.MAV_CMD_DO_SET_ROI_LOCATION):
            lat, lon = p[4], p[5]
            if c == mav.MAV_CMD_DO_SET_ROI and math.isfinite(p[0]) and int(p[0]) not in (0, 3):
                dropped.append(f"{it.where}: DO_SET_ROI mode {int(p[0])} (only location ROIs are supported)")
                continue
            if (lat == 0.0 and lon == 0.0) or not (math.isfinite(lat) and math.isfinite(lon)):
                roi = None
            else:
                roi = GeoPoint(lat, lon, height(it, p[6] if math.isfinite(p[6]) else 0.0))
                rois.append(roi)
        elif c == mav.MAV_CMD_DO_SET_ROI_NONE:
            roi = None
        elif c == mav.MAV_CMD_DO_CHANGE_SPEED:
            if math.isfinite(p[1]) and p[1] > 0:
                speed = p[1]
        else:
            dropped.append(f"{it.where}: {_cmd_name(c)} ({c})")
    if dropped:
        warn(f"{path}: dropped unsupported mission commands: " + "; ".join(dropped))
    if terrain:
        warn(f"{path}: heights above terrain ({'; '.join(terrain)}) are measured from a flat ground at the home height "
             f"{home_h:g} m (no terrain model)")
    if len(views) < 2:
        raise fail(path, f"mission has {len(views)} waypoint(s) with a position; a shot needs at least two")
    # Yaw where none was given: toward the next keyframe (the last keeps its predecessor's).
    local = [_geo.geodetic_to_local(v.lat_deg, v.lon_deg, v.alt_m, origin) for v in views]
    for i, v in enumerate(views):
        if v.heading_deg is None and v.look_at is None:
            j = i + 1 if i + 1 < len(views) else i - 1
            a, b = (local[i], local[j]) if j > i else (local[j], local[i])
            yaw = _geo.heading_between(a, b)
            v.heading_deg = _heading_at(yaw, v, origin)
            auto_yaw.append(v.where.split(": ", 1)[-1])
        elif v.heading_deg is None:
            v.heading_deg = 0.0
    if auto_yaw:
        warn(f"{path}: no yaw at {len(auto_yaw)} waypoint(s) ({'; '.join(auto_yaw)}): taken as the heading toward the "
             "next waypoint (the autopilots' default)")
    cands = [Target(_geo.geodetic_to_local(r.lat_deg, r.lon_deg, r.alt_m, origin), opts.target_radius_m,
                    opts.target_height_m, name="ROI") for r in dict.fromkeys(rois)]
    return build_shot(views, opts, path=path, origin=origin, shot_id=path.stem, candidates=cands,
                      metadata={"source_format": "mavlink-mission"})


def _heading_at(yaw: float, view: View, origin: GeoOrigin) -> float:
    """Heading (deg) in the view's own ENU frame of a yaw (rad) of the origin's frame."""
    return float(_geo.direction_to_geodetic(yaw, 0.0, view.lat_deg, view.lon_deg, origin)[0])


def _current_heading(views: list[View], origin: GeoOrigin) -> float:
    """The vehicle's heading (deg) at the last keyframe: its yaw, else that of the segment
    flown into it (auto yaw), else north."""
    if not views:
        return 0.0
    if views[-1].heading_deg is not None:
        return float(views[-1].heading_deg)
    if len(views) >= 2:
        a, b = (_geo.geodetic_to_local(v.lat_deg, v.lon_deg, v.alt_m, origin) for v in views[-2:])
        return _heading_at(_geo.heading_between(a, b), views[-1], origin)
    return 0.0


def load_plan(path: Path, opts: ImportOptions) -> list:
    opts.check_extra("qgc-plan")
    items, home, cruise = _plan_items(path)
    return [mission_shot(items, home, path, opts, cruise)]


def load_wpl(path: Path, opts: ImportOptions) -> list:
    opts.check_extra("qgc-wpl")
    items, home, _ = _wpl_items(path)
    return [mission_shot(items, home, path, opts)]


def _item(seq: int, command: int, frame: int, params) -> dict:
    return {
        "autoContinue": True, "command": int(command), "doJumpId": seq, "frame": frame,
        "params": [None if isinstance(v, float) and math.isnan(v) else v for v in params], "type": "SimpleItem",
    }


def write_plan(wps, path: Path, options: dict) -> None:
    """A QGroundControl plan of the waypoints (module docstring)."""
    unknown = sorted(set(options) - {"firmware"})
    if unknown:
        raise FormatError(f"{path}: qgc-plan export: unknown option(s) {unknown}; expected firmware")
    firmware = options.get("firmware", "ardupilot")
    firmware_type = {"ardupilot": 3, "px4": 12}.get(firmware)
    if firmware_type is None:
        raise FormatError(f"{path}: qgc-plan export: firmware={firmware!r}; expected 'ardupilot' or 'px4'")
    at_zero = [i for i in range(len(wps)) if round(float(wps.lat_deg[i]), 10) == 0.0 and round(float(wps.lon_deg[i]), 10) == 0.0]
    if at_zero:
        raise FormatError(f"{path}: waypoint(s) {at_zero} at latitude 0, longitude 0, which MAVLink reads as 'the current "
                          "position'; move the shot's origin")
    items, seq, last_speed = [], 1, None
    for i in range(len(wps)):
        speed = round(float(wps.approach_speed_m_s[i]), 3)
        if speed > 0 and speed != last_speed:
            items.append(_item(seq, mav.MAV_CMD_DO_CHANGE_SPEED, 2, [1, speed, -1, 0, 0, 0, 0]))
            seq, last_speed = seq + 1, speed
        items.append(_item(seq, mav.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, 2,
                           [round(float(wps.pitch_deg[i]), 6), 0.0, math.nan, math.nan, 0, 0, 0]))
        seq += 1
        items.append(_item(seq, mav.MAV_CMD_NAV_WAYPOINT, 3,
                           [0, 0, 0, round(float(wps.heading_deg[i]), 6), round(float(wps.lat_deg[i]), 10),
                            round(float(wps.lon_deg[i]), 10), round(float(wps.height_m[i]), 4)]))
        items[-1].update({"Altitude": items[-1]["params"][6], "AltitudeMode": 1, "AMSLAltAboveTerrain": None})
        seq += 1
    o = wps.origin
    # a multirotor (vehicleType 2) flies at hoverSpeed where no DO_CHANGE_SPEED says otherwise;
    # cruiseSpeed (fixed wings) gets the same value so that no reader falls back to 15 m/s
    default_speed = float(np.median(wps.approach_speed_m_s))
    plan = {
        "fileType": "Plan",
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "groundStation": "studykit",
        "mission": {
            "cruiseSpeed": default_speed, "firmwareType": firmware_type, "globalPlanAltitudeMode": 1,
            "hoverSpeed": default_speed, "items": items, "plannedHomePosition": [o.lat_deg, o.lon_deg, o.alt_m],
            "vehicleType": 2, "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }
    atomic_write_text(path, json.dumps(plan, indent=4) + "\n")


#: this module's formats, assembled by :mod:`studykit.io._registry`
FORMATS = (
    FormatSpec("qgc-plan", (".plan",), "QGroundControl mission plan (.plan JSON)",
        load=load_plan,
        export=write_plan),
    FormatSpec("qgc-wpl", (".waypoints", ".txt"), "QGC WPL 110 text mission (ArduPilot)",
        load=load_wpl,
        sniff=lambda text: text.lstrip().startswith("QGC WPL")),
)
