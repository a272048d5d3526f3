"""Fly planned trajectories over MAVLink, safely, and compare flown with planned.

- :mod:`~studykit.flight.setpoints`: a Trajectory to a local-NED setpoint stream and the
  ``type_mask`` constants;
- :mod:`~studykit.flight.autopilot`: ArduPilot Copter and PX4 profiles (modes, where a
  replay ends and aborts); :mod:`~studykit.flight.link`: :class:`Link`, the connection over
  any pymavlink connection string, commands with acknowledgement;
- :mod:`~studykit.flight.params`: the vehicle's limits read from its parameters
  (:func:`read_envelope`); :mod:`~studykit.flight.checks` / :mod:`~studykit.flight.retime`:
  the plan against them, refused or fitted; :mod:`~studykit.flight.guard` /
  :mod:`~studykit.flight.streams`: the autopilot's companion-loss guard and the telemetry
  streams, set and restored; :mod:`~studykit.flight.preflight`: the report of all that;
- :mod:`~studykit.flight.replay`: :func:`replay` (pre-flight, take-off, transit, fixed-rate
  stream on the vehicle's clock, holds without a pilot, aborts) and :func:`dry_run`;
- :mod:`~studykit.flight.mission`: the plan as a ``MISSION_ITEM_INT`` mission, uploaded and
  read back;
- :mod:`~studykit.flight.attitude`, :mod:`~studykit.flight.log`,
  :mod:`~studykit.flight.compare`: camera attitudes, the telemetry log and flown-versus-planned
  tracking errors (achieved camera), plots and camera poses;
- :mod:`~studykit.flight.sim`: :class:`SimVehicle`, a simulated ArduPilot Copter on UDP.

MAVLink 2 with the ``ardupilotmega`` dialect is selected on import (``MAVLINK20=1``).
"""

from __future__ import annotations

from . import _mav  # noqa: F401  (sets MAVLINK20 before anything imports pymavlink)
from .attitude import camera_angles
from .checks import Geofence, LimitPeak, check_geofence, check_limits, limit_peaks
from .compare import Comparison, FlownTrajectory, compare, flown_trajectory, render_flown, target_angle_error
from .dryrun import DryRunLink, read_dry_run
from .link import CommandRejected, Link, VehicleInfo
from .log import FlightLog, FlightRecorder, read_log, write_log
from .guard import GuardReport, configure_guard, restore_guard
from .mission import MissionUpload, compare_missions, download_mission, mission_items, upload_plan
from .params import VehicleEnvelope, envelope_from_params, read_envelope, read_params, set_param
from .preflight import PreflightReport, fit_plan
from .replay import ReplayOptions, ReplayResult, TickInfo, dry_run, replay
from .retime import retime, scale_needed, time_scale
from .setpoints import (
    TYPE_MASK_POS_VEL_ACC_YAW,
    TYPE_MASK_POS_VEL_ACC_YAW_YAWRATE,
    TYPE_MASK_POSITION_YAW,
    SetpointStream,
    ned_to_world,
    setpoint_stream,
    type_mask_fields,
    world_to_ned,
)
from .sim import SimConfig, SimVehicle
from .streams import StreamRequest, request_streams, restore_streams

__all__ = [
    "GuardReport",
    "LimitPeak",
    "MissionUpload",
    "PreflightReport",
    "StreamRequest",
    "VehicleEnvelope",
    "camera_angles",
    "compare_missions",
    "configure_guard",
    "download_mission",
    "envelope_from_params",
    "fit_plan",
    "limit_peaks",
    "read_envelope",
    "read_params",
    "request_streams",
    "restore_guard",
    "restore_streams",
    "retime",
    "scale_needed",
    "set_param",
    "time_scale",
    "CommandRejected",
    "Comparison",
    "FlownTrajectory",
    "compare",
    "flown_trajectory",
    "render_flown",
    "target_angle_error",
    "mission_items",
    "upload_plan",
    "DryRunLink",
    "FlightLog",
    "FlightRecorder",
    "Geofence",
    "Link",
    "ReplayOptions",
    "ReplayResult",
    "SetpointStream",
    "SimConfig",
    "SimVehicle",
    "TYPE_MASK_POSITION_YAW",
    "TYPE_MASK_POS_VEL_ACC_YAW",
    "TYPE_MASK_POS_VEL_ACC_YAW_YAWRATE",
    "TickInfo",
    "VehicleInfo",
    "check_geofence",
    "check_limits",
    "dry_run",
    "ned_to_world",
    "read_dry_run",
    "read_log",
    "replay",
    "setpoint_stream",
    "type_mask_fields",
    "world_to_ned",
    "write_log",
]
