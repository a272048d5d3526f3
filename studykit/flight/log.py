"""The telemetry log of a flight: what the vehicle reported and what it was sent.

One table, one row per message, with the columns of :data:`COLUMNS` (units in the names,
NaN where a kind of row has no such value):

- ``kind``: ``position`` (LOCAL_POSITION_NED), ``attitude`` (ATTITUDE), ``gimbal``
  (GIMBAL_DEVICE_ATTITUDE_STATUS or MOUNT_STATUS: roll, pitch, yaw as the gimbal reports
  them, ``text`` the frame they are in — ``body``, ``vehicle_yaw`` or ``earth``, see
  :mod:`studykit.flight.attitude`),
  ``setpoint`` (SET_POSITION_TARGET_LOCAL_NED sent), ``gimbal_setpoint`` (gimbal command
  sent) and ``event`` (mode changes, status texts, phases, the abort reason in ``text``);
- ``t_local_s``: our monotonic clock since the link opened; ``t_vehicle_s``: the vehicle's
  boot time (from the message's ``time_boot_ms``, or the clock mapping); ``plan_t_s``: for
  setpoints, the plan time they sample (NaN during transit and hold).

The flight's metadata (home, plan start on the vehicle's clock, autopilot, status, ...) is
kept in the Parquet schema metadata or, for CSV, in a first ``# studykit-flight-log {json}``
line. Both writes are atomic. :func:`read_log` is the one parser, by file suffix.
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import threading
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .._atomic import atomic_path
from ..errors import FlightError, FormatError

__all__ = ["COLUMNS", "KINDS", "FlightRecorder", "FlightLog", "read_log", "write_log"]

KINDS = ("position", "attitude", "gimbal", "setpoint", "gimbal_setpoint", "event")
COLUMNS = (
    "kind", "t_local_s", "t_vehicle_s", "plan_t_s",
    "north_m", "east_m", "down_m", "vn_m_s", "ve_m_s", "vd_m_s", "an_m_s2", "ae_m_s2", "ad_m_s2",
    "roll_rad", "pitch_rad", "yaw_rad", "yaw_rate_rad_s", "gimbal_roll_rad", "gimbal_pitch_rad", "gimbal_yaw_rad",
    "text",
)  # fmt: skip
# Columns a log written before they existed may lack (filled with NaN on reading).
_OPTIONAL = ("gimbal_roll_rad",)
_FLOAT_COLUMNS = tuple(c for c in COLUMNS if c not in ("kind", "text"))
_MAGIC = "studykit-flight-log"


class FlightRecorder:
    """Collects log rows from several threads; ``__call__(kind, t_local, t_vehicle, fields)``.

    ``t_local`` is the link's :attr:`~studykit.flight.link.Link.local_time`; ``t0`` is
    subtracted from it (0 by default).
    """

    def __init__(self, t0: float = 0.0):
        self.t0 = float(t0)
        self._rows: list[dict[str, Any]] = []
        self._lock = threading.Lock()

    def __call__(self, kind: str, t_local: float, t_vehicle: float, fields: Mapping[str, Any]) -> None:
        if kind not in KINDS:
            raise FlightError(f"FlightRecorder: kind must be one of {KINDS}, got {kind!r}")
        row = {"kind": kind, "t_local_s": t_local - self.t0, "t_vehicle_s": t_vehicle}
        row.update(fields)
        with self._lock:
            self._rows.append(row)

    def __len__(self) -> int:
        return len(self._rows)

    def frame(self):
        import pandas as pd

        with self._lock:
            rows = list(self._rows)
        df = pd.DataFrame(rows, columns=list(COLUMNS))
        for c in _FLOAT_COLUMNS:
            df[c] = df[c].astype(float)
        df["text"] = df["text"].fillna("").astype(str)
        return df.sort_values("t_local_s", kind="stable").reset_index(drop=True)


@dataclasses.dataclass(frozen=True, eq=False)
class FlightLog:
    """A flight's telemetry table (:data:`COLUMNS`) and its metadata dict.

    Metadata keys used by :func:`studykit.flight.compare`: ``home_world_m`` (3,) — the
    world position of the local NED origin —, ``plan_start_vehicle_s`` — the vehicle time at
    which plan time 0 was sent —, ``status`` and ``reason``.
    """

    frame: Any
    meta: Mapping[str, Any]

    def __post_init__(self) -> None:
        for c in _OPTIONAL:
            if c not in self.frame.columns:
                self.frame[c] = np.nan
        missing = [c for c in COLUMNS if c not in self.frame.columns]
        if missing:
            raise FormatError(f"flight log: missing column(s) {missing}; expected {list(COLUMNS)}")

    def rows(self, kind: str):
        """Rows of one ``kind``, sorted by vehicle time."""
        if kind not in KINDS:
            raise FlightError(f"FlightLog.rows: kind must be one of {KINDS}, got {kind!r}")
        df = self.frame[self.frame["kind"] == kind]
        return df.sort_values("t_vehicle_s", kind="stable").reset_index(drop=True)

    @property
    def home(self) -> np.ndarray:
        return np.asarray(self.meta.get("home_world_m", (0.0, 0.0, 0.0)), float)

    @property
    def status(self) -> str:
        return str(self.meta.get("status", "unknown"))

    @property
    def reason(self) -> str:
        return str(self.meta.get("reason", ""))

    def setpoint_periods(self) -> np.ndarray:
        """Intervals (s, our clock) between consecutive plan setpoints sent."""
        sp = self.frame[(self.frame["kind"] == "setpoint") & self.frame["plan_t_s"].notna()]
        return np.diff(sp["t_local_s"].to_numpy())

    def save(self, path) -> Path:
        return write_log(self, path)


def _clean_meta(meta: Mapping[str, Any]) -> dict[str, Any]:
    def conv(v):
        if isinstance(v, np.ndarray):
            return v.tolist()
        if isinstance(v, (np.floating, np.integer)):
            return v.item()
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, Mapping):
            return {str(k): conv(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [conv(x) for x in v]
        return v

    return {str(k): conv(v) for k, v in meta.items()}


def _write_parquet(log: FlightLog, path: Path) -> Path:
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(log.frame, preserve_index=False)
    meta = dict(table.schema.metadata or {})
    meta[_MAGIC.encode()] = json.dumps(_clean_meta(log.meta)).encode()
    table = table.replace_schema_metadata(meta)
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)
    return path


def _write_csv(log: FlightLog, path: Path) -> Path:
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
        fh.write(f"# {_MAGIC} {json.dumps(_clean_meta(log.meta))}\n")
        log.frame.to_csv(fh, index=False)
    return path


def _read_parquet(path: Path) -> FlightLog:
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path)
    except Exception as exc:  # pyarrow raises ArrowInvalid, OSError...
        raise FormatError(f"{path}: not a readable Parquet file ({exc})") from None
    raw = (table.schema.metadata or {}).get(_MAGIC.encode())
    if raw is None:
        raise FormatError(f"{path}: Parquet file without {_MAGIC!r} metadata; not a studykit flight log")
    return FlightLog(table.to_pandas(), json.loads(raw))


def _read_csv(path: Path) -> FlightLog:
    import pandas as pd

    text = path.read_text()
    first, _, rest = text.partition("\n")
    prefix = f"# {_MAGIC} "
    if not first.startswith(prefix):
        raise FormatError(f"{path}: line 1 must start with {prefix!r}; not a studykit flight log")
    try:
        meta = json.loads(first[len(prefix) :])
    except json.JSONDecodeError as exc:
        raise FormatError(f"{path}: line 1: metadata is not JSON ({exc})") from None
    df = pd.read_csv(io.StringIO(rest), dtype={"kind": str, "text": str}, keep_default_na=True)
    if "text" in df.columns:
        df["text"] = df["text"].fillna("")
    return FlightLog(df, meta)


# One registry: suffix -> (reader, writer).
_FORMATS = {".parquet": (_read_parquet, _write_parquet), ".csv": (_read_csv, _write_csv)}


def _format(path: Path, op: str):
    fmt = _FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise FormatError(f"{path}: unknown flight log suffix {path.suffix!r}; use one of {sorted(_FORMATS)}")
    return fmt[0] if op == "read" else fmt[1]


def write_log(log: FlightLog, path) -> Path:
    """Write ``log`` to ``path`` (``.parquet`` or ``.csv``) atomically; returns the path."""
    path = Path(path)
    return _format(path, "write")(log, path)


def read_log(path) -> FlightLog:
    """Read a flight log written by :func:`write_log` (format from the suffix)."""
    path = Path(path)
    if not path.is_file():
        raise FormatError(f"{path}: no such flight log")
    return _format(path, "read")(path)
