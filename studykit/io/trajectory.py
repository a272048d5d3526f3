"""Trajectory files: a CSV with one row per stage and a JSON sidecar.

``<name>.csv`` holds, per stage, the time, the 24 model states, the 6 inputs (held over the
stage that starts at the row; empty on the last row) and the progress variables, in SI units
with the unit in every column name (angles in radians so that a reload is exact), plus
derived convenience columns in degrees (``quad_yaw_deg``, ``camera_yaw_deg``, ...), speed
and net acceleration, which the loader ignores. ``<name>.json`` holds the shot
(``Shot.to_dict``), the method, the planner options and the solver stats. Floats are written
with ``repr`` so that :func:`load_trajectory` reproduces the trajectory bit for bit.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FormatError, ShotError
from ..model import GRAVITY
from ..shot import Shot, Trajectory
from ._common import ImportOptions, atomic_write_text, fail, read_json, read_text
from ._format import FormatSpec

__all__ = ["STATE_COLUMNS", "INPUT_COLUMNS", "save_trajectory", "load_trajectory", "trajectory_sidecar"]

FORMAT_TAG = "studykit-trajectory"
VERSION = 1

_AXES = ("north", "up", "east")
_ANGLES = ("quad_yaw", "gimbal_yaw", "gimbal_pitch")

#: The 24 state columns, in model order [q, q_dot, a, j].
STATE_COLUMNS = (
    tuple(f"{a}_m" for a in _AXES) + tuple(f"{a}_rad" for a in _ANGLES)
    + tuple(f"vel_{a}_m_s" for a in _AXES) + tuple(f"{a}_rate_rad_s" for a in _ANGLES)
    + tuple(f"thrust_{a}_m_s2" for a in _AXES) + tuple(f"{a}_acc_rad_s2" for a in _ANGLES)
    + tuple(f"jerk_{a}_m_s3" for a in _AXES) + tuple(f"{a}_jerk_rad_s3" for a in _ANGLES)
)
#: The 6 input columns (snap of position, angular snap), in model order.
INPUT_COLUMNS = tuple(f"snap_{a}_m_s4" for a in _AXES) + tuple(f"{a}_snap_rad_s4" for a in _ANGLES)
_PROGRESS = ("theta_m", "theta_rate_m_s", "progress_input_m_s2")
_DERIVED = (
    "acc_north_m_s2", "acc_up_m_s2", "acc_east_m_s2", "speed_m_s",
    "quad_yaw_deg", "gimbal_yaw_deg", "gimbal_pitch_deg", "camera_yaw_deg", "camera_pitch_deg",
)
COLUMNS = ("t_s",) + STATE_COLUMNS + INPUT_COLUMNS + _PROGRESS + _DERIVED


def _paths(path) -> tuple[Path, Path]:
    path = Path(path)
    base = path.with_suffix("") if path.suffix.lower() in (".csv", ".json") else path
    return base.with_name(base.name + ".csv"), base.with_name(base.name + ".json")


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating,)):
        return float(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if obj is None or isinstance(obj, (str, int, float, bool)):
        return obj
    if hasattr(obj, "to_dict"):
        return _jsonable(obj.to_dict())
    raise TypeError(f"{type(obj).__name__} is not JSON-serialisable")


def save_trajectory(traj: Trajectory, path, *, options: dict | None = None) -> tuple[Path, Path]:
    """Write ``traj`` as ``<path>.csv`` and ``<path>.json`` (atomically); ``options`` are the
    planner options to record (default: ``traj.stats.get("options")``). Returns both paths."""
    if not isinstance(traj, Trajectory):
        raise FormatError(f"save_trajectory: expected a Trajectory, got {type(traj).__name__}")
    csv_path, json_path = _paths(path)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(COLUMNS)
    acc = traj.acceleration
    for k in range(len(traj.t)):
        s = traj.states[k]
        last = k == traj.n_stages
        row = [repr(float(traj.t[k]))] + [repr(float(x)) for x in s]
        row += [""] * 6 if last else [repr(float(x)) for x in traj.inputs[k]]
        row += [repr(float(traj.theta[k])), repr(float(traj.theta_rate[k]))]
        row += [""] if last else [repr(float(traj.progress_input[k]))]
        row += [repr(float(x)) for x in acc[k]] + [repr(float(np.linalg.norm(s[6:9])))]
        row += [repr(math.degrees(float(x))) for x in (s[3], s[4], s[5], s[3] + s[4], s[5])]
        w.writerow(row)
    try:
        side = {
            "format": FORMAT_TAG,
            "version": VERSION,
            "csv": csv_path.name,
            "n_stages": traj.n_stages,
            "method": traj.method,
            "options": _jsonable(options if options is not None else traj.stats.get("options", {})),
            "stats": _jsonable(dict(traj.stats)),
            "shot": traj.shot.to_dict() if traj.shot is not None else None,
            # Shot.to_dict rounds angles through degrees; these make the reload exact.
            "shot_angles_rad": _shot_angles(traj.shot) if traj.shot is not None else None,
            "units": {"length": "m", "time": "s", "angle": "rad (columns *_rad), deg (columns *_deg)",
                      "gravity_m_s2": GRAVITY, "frame": "x north, y up, z east"},
        }
        side_text = json.dumps(side, indent=2)
    except TypeError as exc:
        raise FormatError(f"{json_path}: cannot write the trajectory's stats/options as JSON ({exc})") from None
    atomic_write_text(csv_path, buf.getvalue())
    atomic_write_text(json_path, side_text + "\n")
    return csv_path, json_path


def _shot_angles(shot: Shot) -> dict:
    return {"fov_y": shot.fov_y, "yaw": [k.yaw for k in shot.keyframes], "pitch": [k.pitch for k in shot.keyframes]}


def _shot_of(side: dict) -> Shot | None:
    if side.get("shot") is None:
        return None
    shot = Shot.from_dict(side["shot"])
    exact = side.get("shot_angles_rad")
    if isinstance(exact, dict) and len(exact.get("yaw", ())) == len(shot.keyframes) == len(exact.get("pitch", ())):
        kfs = tuple(k.replace(yaw=y, pitch=p) for k, y, p in zip(shot.keyframes, exact["yaw"], exact["pitch"]))
        shot = shot.replace(keyframes=kfs, fov_y=exact.get("fov_y", shot.fov_y))
    return shot


def trajectory_sidecar(path) -> dict:
    """The parsed JSON sidecar of a trajectory (``path`` = the .csv, .json or base name)."""
    _, json_path = _paths(path)
    if not json_path.is_file():
        raise FormatError(f"{json_path}: no such file; a trajectory needs its JSON sidecar beside the CSV")
    side = read_json(json_path, "trajectory sidecar")
    if not isinstance(side, dict) or side.get("format") != FORMAT_TAG:
        raise fail(json_path, f"expected a trajectory sidecar with \"format\": \"{FORMAT_TAG}\"", json_at="$.format")
    if side.get("version") != VERSION:
        raise fail(json_path, f"version {side.get('version')!r}: expected {VERSION}", json_at="$.version")
    return side


def _parse_float(text: str, path: Path, line: int, col: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise fail(path, f"column {col!r} = {text!r}: expected a number", line=line) from None
    if not math.isfinite(x):
        raise fail(path, f"column {col!r} = {text!r}: expected a finite number", line=line)
    return x


def load_trajectory(path) -> Trajectory:
    """Read a trajectory written by :func:`save_trajectory` (``path`` = .csv, .json or base)."""
    csv_path, json_path = _paths(path)
    side = trajectory_sidecar(path)
    csv_path = json_path.with_name(side.get("csv", csv_path.name))
    rows = list(csv.reader(io.StringIO(read_text(csv_path))))
    if not rows:
        raise fail(csv_path, "empty file; expected a header row and one row per stage")
    header = rows[0]
    need = ("t_s",) + STATE_COLUMNS + INPUT_COLUMNS + _PROGRESS
    missing = [c for c in need if c not in header]
    if missing:
        raise fail(csv_path, f"header lacks column(s) {missing}", line=1)
    idx = {c: header.index(c) for c in need}
    body = rows[1:]
    n = side.get("n_stages")
    if not isinstance(n, int) or len(body) != n + 1:
        raise fail(csv_path, f"{len(body)} stage rows but the sidecar says n_stages = {n!r}; expected n_stages + 1 rows")
    t, states, inputs, theta, theta_rate, vin = [], [], [], [], [], []
    for k, row in enumerate(body):
        line = k + 2
        if len(row) != len(header):
            raise fail(csv_path, f"{len(row)} fields; expected {len(header)} like the header", line=line)
        get = lambda c: _parse_float(row[idx[c]], csv_path, line, c)  # noqa: E731
        t.append(get("t_s"))
        states.append([get(c) for c in STATE_COLUMNS])
        theta.append(get("theta_m"))
        theta_rate.append(get("theta_rate_m_s"))
        if k < n:
            inputs.append([get(c) for c in INPUT_COLUMNS])
            vin.append(get("progress_input_m_s2"))
    try:
        shot = _shot_of(side)
        return Trajectory(
            t=np.array(t), states=np.array(states), inputs=np.array(inputs).reshape(n, 6),
            theta=np.array(theta), theta_rate=np.array(theta_rate), progress_input=np.array(vin),
            method=side.get("method", "unknown"), shot=shot, stats=side.get("stats", {}),
        )
    except ShotError as exc:
        raise FormatError(f"{json_path}: {exc}") from None


def _load_shot(path: Path, opts: ImportOptions) -> list[Shot]:
    side = trajectory_sidecar(path)
    if side.get("shot") is None:
        raise fail(path, "this trajectory was saved without a shot; nothing to load as a Shot", json_at="$.shot")
    try:
        return [_shot_of(side)]
    except ShotError as exc:
        raise fail(path, str(exc), json_at="$.shot") from None


#: this module's formats, assembled by :mod:`studykit.io._registry`
FORMATS = (
    FormatSpec("trajectory", (".json", ".csv"), "studykit trajectory (CSV per stage + JSON sidecar); loads its shot",
        load=_load_shot,
        sniff=lambda text: f'"{FORMAT_TAG}"' in text or text.startswith("t_s,north_m")),
)
