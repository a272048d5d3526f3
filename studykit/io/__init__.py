"""Keyframe import and export: participant sessions, trajectories, and the files real tools
write (Google Earth KML and Earth Studio, Litchi, QGroundControl, DJI WPML).

One registry of formats (:func:`formats`) behind two entry points, :func:`load_shot` /
:func:`load_shots` and :func:`export`. Geodetic files are converted with pymap3d to ENU about
a :class:`~studykit.shot.GeoOrigin`, then ``x = north, y = up, z = east``; the origin is kept
in ``Shot.origin`` so that a plan can be exported back.
"""

from __future__ import annotations

from ._common import ImportOptions, target_candidates
from ._export import ExportReport, export, select_waypoints
from ._registry import FormatInfo, formats, load_shot, load_shots
from .session import (
    EXPERTISE,
    SESSION_DECIMALS,
    SESSION_TOLERANCE,
    Session,
    load_session,
    load_sessions,
    save_session,
    session_schema,
)
from .trajectory import load_trajectory, save_trajectory, trajectory_sidecar

__all__ = [
    "EXPERTISE",
    "SESSION_DECIMALS",
    "SESSION_TOLERANCE",
    "ExportReport",
    "FormatInfo",
    "ImportOptions",
    "Session",
    "export",
    "formats",
    "load_session",
    "load_sessions",
    "load_shot",
    "load_shots",
    "load_trajectory",
    "save_session",
    "save_trajectory",
    "select_waypoints",
    "session_schema",
    "target_candidates",
    "trajectory_sidecar",
]
