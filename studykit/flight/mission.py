"""The plan as a mission, for vehicles that cannot be streamed to.

:func:`mission_items` samples the plan every ``spacing_s`` seconds into
``MISSION_ITEM_INT`` waypoints in ``MAV_FRAME_GLOBAL_RELATIVE_ALT_INT`` (latitude and
longitude × 1e7, altitude above home), each preceded by the speed to fly to it
(``MAV_CMD_DO_CHANGE_SPEED``), the heading there and the gimbal's pitch and yaw there
(``MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW`` or ``MAV_CMD_DO_MOUNT_CONTROL``). Item 0 is home,
as ArduPilot expects, and item 1 the take-off. A mission only passes through the samples —
the vehicle's own waypoint navigation fills in between — so it follows the plan less
tightly than streaming.

What SITL taught (issue 13): every param is finite — ArduPilot refuses a whole mission for
one NaN (``MAV_MISSION_INVALID_PARAM3`` on the gimbal items' rates), so the rates are 0 ("no
rate": the angles are used) — and ArduCopter takes no heading from a waypoint's param 4 (it
reads it back as 0), so headings are ``MAV_CMD_CONDITION_YAW`` items (PX4: the waypoint's
yaw). :func:`upload_plan` uploads, downloads the mission again and compares every field
(:func:`compare_missions`), naming what the autopilot changed.
"""

from __future__ import annotations

import dataclasses
import math
import queue

import numpy as np

from ..errors import FlightError
from ..shot import Trajectory
from ._mav import GCS_COMPONENT_ID, GCS_SYSTEM_ID, command_name, mavlink, new_encoder
from .setpoints import default_home, vector_world_to_ned, world_to_ned

__all__ = ["mission_items", "upload_plan", "download_mission", "compare_missions", "MissionUpload"]


def _geodetic(ned: np.ndarray, home_geodetic) -> tuple[np.ndarray, np.ndarray]:
    import pymap3d

    lat0, lon0, alt0 = (float(v) for v in home_geodetic)
    lat, lon, _ = pymap3d.ned2geodetic(ned[:, 0], ned[:, 1], ned[:, 2], lat0, lon0, alt0)
    return np.atleast_1d(lat), np.atleast_1d(lon)


def mission_items(traj: Trajectory, home_geodetic, home=None, spacing_s: float = 2.0, gimbal: str | None = "v2",
                  acceptance_radius_m: float = 0.0, target_system: int = 1, target_component: int = 1,
                  autopilot: str = "ardupilot") -> list:  # fmt: skip
    """MISSION_ITEM_INT messages (seq 0..n-1) flying ``traj``; every param finite.

    ``home_geodetic`` (latitude °, longitude °, altitude m) of the vehicle's home, which
    sits at world position ``home`` (default under the plan's start). ``gimbal``: ``"v2"``,
    ``"mount"`` or None (no gimbal items). ``acceptance_radius_m`` 0 leaves it to the
    autopilot (ArduCopter: ``WPNAV_RADIUS``; it stores no other). ``autopilot``
    ``"ardupilot"`` gives headings as ``CONDITION_YAW``, ``"px4"`` as the waypoint's yaw.
    """
    if not isinstance(traj, Trajectory):
        raise FlightError(f"mission_items: traj must be a Trajectory, got {type(traj).__name__}")
    if not spacing_s > 0:
        raise FlightError(f"mission_items: spacing_s must be > 0 s, got {spacing_s}")
    if gimbal not in ("v2", "mount", None):
        raise FlightError(f"mission_items: gimbal must be 'v2', 'mount' or None, got {gimbal!r}")
    if autopilot not in ("ardupilot", "px4"):
        raise FlightError(f"mission_items: autopilot must be 'ardupilot' or 'px4', got {autopilot!r}")
    if not (math.isfinite(acceptance_radius_m) and acceptance_radius_m >= 0):
        raise FlightError(f"mission_items: acceptance_radius_m must be >= 0, got {acceptance_radius_m!r}")
    try:
        lat0, lon0, alt0 = (float(v) for v in home_geodetic)
    except (TypeError, ValueError):
        raise FlightError(f"mission_items: home_geodetic must be (lat_deg, lon_deg, alt_m), got {home_geodetic!r}") from None
    if not (-90 <= lat0 <= 90 and -180 <= lon0 <= 180):
        raise FlightError(f"mission_items: home_geodetic latitude/longitude out of range: {home_geodetic!r}")
    home_w = default_home(traj) if home is None else np.asarray(home, float).reshape(3)
    T = traj.end_time
    times = np.unique(np.append(np.arange(0.0, T, spacing_s), T))
    s = traj.sample(traj.t[0] + times)
    ned = world_to_ned(s.position, home_w)
    lat, lon = _geodetic(ned, (lat0, lon0, alt0))
    enc = new_encoder(GCS_SYSTEM_ID, GCS_COMPONENT_ID)
    frame = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    items: list = []

    def add(command, p1=0.0, p2=0.0, p3=0.0, p4=0.0, x=0, y=0, z=0.0, fr=frame):
        params = [float(v) for v in (p1, p2, p3, p4, z)]
        if not all(math.isfinite(v) for v in params):
            raise FlightError(f"mission_items: item {len(items)} ({command_name(command)}) has a non-finite param {params}")
        items.append(enc.mission_item_int_encode(
            target_system, target_component, len(items), fr, command, 0, 1, *params[:4], int(x), int(y), params[4],
            mavlink.MAV_MISSION_TYPE_MISSION,
        ))  # fmt: skip

    add(mavlink.MAV_CMD_NAV_WAYPOINT, x=round(lat0 * 1e7), y=round(lon0 * 1e7), z=0.0, fr=mavlink.MAV_FRAME_GLOBAL_INT)
    add(mavlink.MAV_CMD_NAV_TAKEOFF, z=max(-ned[0, 2], 2.0))
    speed = np.linalg.norm(vector_world_to_ned(s.velocity), axis=1)
    headings = np.degrees(np.asarray(s.quad_yaw)) % 360.0
    for k in range(len(times)):
        seg = times[k] - times[k - 1] if k > 0 else 0.0
        if k > 0:
            dist = float(np.linalg.norm(ned[k] - ned[k - 1]))
            add(mavlink.MAV_CMD_DO_CHANGE_SPEED, 1, max(0.5, dist / seg if seg > 0 else speed[k]), -1, 0)
        if autopilot == "ardupilot":
            # Yaw rate to turn there in the segment's time; 0 = the autopilot's default rate.
            turn = abs((headings[k] - headings[k - 1] + 180.0) % 360.0 - 180.0) if k > 0 else 0.0
            rate = turn / seg if seg > 0 and turn > 0 else 0.0
            add(mavlink.MAV_CMD_CONDITION_YAW, headings[k], rate, 0, 0, fr=mavlink.MAV_FRAME_MISSION)
        pitch, gyaw = math.degrees(s.gimbal_pitch[k]), math.degrees(s.gimbal_yaw[k])
        if gimbal == "v2":
            # Rates 0 (not NaN): the angles are followed; flags 0: yaw relative to the vehicle.
            add(mavlink.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW, pitch, gyaw, 0.0, 0.0, fr=mavlink.MAV_FRAME_MISSION)
        elif gimbal == "mount":
            add(mavlink.MAV_CMD_DO_MOUNT_CONTROL, pitch, 0.0, gyaw, 0.0, z=mavlink.MAV_MOUNT_MODE_MAVLINK_TARGETING,
                fr=mavlink.MAV_FRAME_MISSION)  # fmt: skip
        yaw_param = headings[k] if autopilot == "px4" else 0.0
        add(mavlink.MAV_CMD_NAV_WAYPOINT, 0.0, acceptance_radius_m, 0.0, yaw_param,
            x=round(lat[k] * 1e7), y=round(lon[k] * 1e7), z=-ned[k, 2])  # fmt: skip
    return items


_FIELDS = ("frame", "command", "autocontinue", "param1", "param2", "param3", "param4", "x", "y", "z")
_PARAM_NAMES = {
    mavlink.MAV_CMD_NAV_WAYPOINT: ("hold time", "acceptance radius", "pass radius", "yaw"),
    mavlink.MAV_CMD_CONDITION_YAW: ("heading", "yaw rate", "direction", "relative"),
    mavlink.MAV_CMD_DO_CHANGE_SPEED: ("speed type", "speed", "throttle", "relative"),
}


def compare_missions(sent: list, got: list) -> list[str]:
    """Every field that differs between the items ``sent`` and read back (``got``), one
    sentence each, e.g. ``"item 4 MAV_CMD_NAV_WAYPOINT: param2 (acceptance radius) sent 1,
    read back 0"``; floats compared to float32 precision."""
    changes = []
    if len(sent) != len(got):
        changes.append(f"the vehicle holds {len(got)} items, {len(sent)} were sent")
    for a, b in zip(sent, got):
        for f in _FIELDS:
            va, vb = getattr(a, f), getattr(b, f)
            if isinstance(va, float) or isinstance(vb, float):
                same = (math.isnan(va) and math.isnan(vb)) or math.isclose(va, vb, rel_tol=1e-6, abs_tol=1e-4)
            else:
                same = va == vb
            if not same:
                what = f
                if f.startswith("param"):
                    names = _PARAM_NAMES.get(a.command)
                    if names:
                        what = f"{f} ({names[int(f[-1]) - 1]})"
                changes.append(f"item {a.seq} {command_name(a.command)}: {what} sent {va:g}, read back {vb:g}")
    return changes


@dataclasses.dataclass(frozen=True)
class MissionUpload:
    """An uploaded mission: ``items`` sent, ``read_back`` from the vehicle, ``changes``
    (:func:`compare_missions`)."""

    items: list
    read_back: list
    changes: list[str]

    def __len__(self) -> int:
        return len(self.items)


def upload_plan(traj: Trajectory, link, home_geodetic=None, verify: bool = True, **kw) -> MissionUpload:
    """Upload :func:`mission_items` of ``traj`` over an open ``link`` (home from the
    vehicle's ``HOME_POSITION`` unless given; headings in the autopilot's own way), then
    download it again and compare every field. Returns a :class:`MissionUpload`."""
    if home_geodetic is None:
        home_geodetic = link.home_geodetic()
    veh = link.vehicle
    kw.setdefault("autopilot", veh.autopilot.key)
    items = mission_items(traj, home_geodetic, target_system=veh.system_id, target_component=veh.component_id, **kw)
    link.upload_mission(items)
    if not verify:
        return MissionUpload(items, [], [])
    got = download_mission(link)
    return MissionUpload(items, got, compare_missions(items, got))


def download_mission(link, timeout: float = 2.0, retries: int = 3) -> list:
    """The vehicle's mission (``MISSION_REQUEST_LIST``, then ``MISSION_REQUEST_INT`` for
    each item): MISSION_ITEM_INT messages in seq order."""
    veh = link._require_vehicle()
    mt = mavlink.MAV_MISSION_TYPE_MISSION
    q = link._subscribe(["MISSION_COUNT", "MISSION_ITEM_INT"])
    try:
        count = None
        for _ in range(retries):
            link.send(link._encoder.mission_request_list_encode(veh.system_id, veh.component_id, mt))
            try:
                while True:
                    _, msg = q.get(timeout=timeout)
                    if msg.get_type() == "MISSION_COUNT" and getattr(msg, "mission_type", 0) == mt:
                        count = msg.count
                        break
            except queue.Empty:
                continue
            break
        if count is None:
            raise FlightError(f"mission download: no MISSION_COUNT after {retries} requests")
        items: list = []
        while len(items) < count:
            seq = len(items)
            for _ in range(retries):
                link.send(link._encoder.mission_request_int_encode(veh.system_id, veh.component_id, seq, mt))
                try:
                    while True:
                        _, msg = q.get(timeout=timeout)
                        if msg.get_type() == "MISSION_ITEM_INT" and msg.seq == seq:
                            items.append(msg)
                            break
                except queue.Empty:
                    continue
                break
            else:
                raise FlightError(f"mission download: item {seq} of {count} did not arrive after {retries} requests")
        link.send(link._encoder.mission_ack_encode(veh.system_id, veh.component_id, mavlink.MAV_MISSION_ACCEPTED, mt))
        return items
    finally:
        link._unsubscribe(q)
