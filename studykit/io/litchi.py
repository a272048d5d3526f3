"""Litchi mission CSV: import and export.

Columns are found by name (the header may use ``", "`` separators and may repeat a name, as
real files do: a repeated column is reported and the first one is used). Per waypoint:
``latitude``, ``longitude``, ``altitude(m)``, ``heading(deg)``, ``gimbalmode`` (0 none, 1
focus the POI, 2 interpolate), ``gimbalpitchangle``, ``altitudemode`` (0 above take-off, 1
above ground), ``speed(m/s)`` (0 = the mission's cruise speed) and the waypoint's POI
(``poi_latitude``, ``poi_longitude``, ``poi_altitude(m)``; all zero = none). A waypoint with
gimbal mode 1 looks at its POI (yaw and pitch toward it) and gets the POI as its target;
every POI is a target candidate. With gimbal mode 0 the gimbal is not controlled by the
mission and the pitch is taken from ``gimbalpitchangle`` (with a warning). Actions (type −1
and the "stay 0 ms" of zero-filled slots are none) and curved turns (``curvesize`` > 0) are
dropped with a warning that names each waypoint line once. Heights above take-off are
measured from the origin's height; heights above ground from a flat ground (warned). The file
does not say where the take-off was: without ``origin=`` (or ``ground_alt_m=``) the frame is
centred on the first waypoint at 0 m, and a warning names the option — a re-import of an
exported plan needs the shot's origin to land where it was.

Export writes Litchi's full 48-column layout with gimbal mode 2 (interpolate), heights above
take-off (the origin), each waypoint's heading and gimbal pitch, and the speed of the segment
that starts at it (Litchi flies a waypoint's speed toward the next one; its limit is 15 m/s).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

from ..errors import FormatError
from ..shot import Target
from . import _geo
from ._common import GeoPoint, ImportOptions, View, atomic_write_text, build_shot, default_origin, fail, finite, read_text, warn
from ._format import FormatSpec

__all__ = ["load_litchi", "write_litchi", "LITCHI_COLUMNS", "LITCHI_MAX_SPEED_M_S", "LITCHI_MAX_WAYPOINTS"]

LITCHI_MAX_SPEED_M_S = 15.0
LITCHI_MAX_WAYPOINTS = 99
LITCHI_COLUMNS = (
    ["latitude", "longitude", "altitude(m)", "heading(deg)", "curvesize(m)", "rotationdir", "gimbalmode", "gimbalpitchangle"]
    + [c for i in range(1, 16) for c in (f"actiontype{i}", f"actionparam{i}")]
    + ["altitudemode", "speed(m/s)", "poi_latitude", "poi_longitude", "poi_altitude(m)", "poi_altitudemode",
       "photo_timeinterval", "photo_distinterval"]
)
_REQUIRED = ("latitude", "longitude", "altitude(m)", "heading(deg)", "gimbalmode", "gimbalpitchangle")
_ACTIONS = {0: "stay", 1: "take photo", 2: "start recording", 3: "stop recording", 4: "rotate aircraft", 5: "tilt camera"}


def load_litchi(path: Path, opts: ImportOptions) -> list:
    """The shot of a Litchi mission CSV (module docstring)."""
    opts.check_extra("litchi")
    text = read_text(path)
    rows = list(csv.reader(io.StringIO(text), skipinitialspace=True))
    while rows and not any(c.strip() for c in rows[-1]):
        rows.pop()
    if not rows:
        raise fail(path, "empty file; expected a Litchi header line and waypoint rows")
    header = [c.strip().lower() for c in rows[0]]
    missing = [c for c in _REQUIRED if c not in header]
    if missing:
        raise fail(path, f"header lacks column(s) {missing}; expected a Litchi mission header", line=1)
    dups = sorted({c for c in header if header.count(c) > 1})
    if dups:
        where_ = {c: [i + 1 for i, h in enumerate(header) if h == c] for c in dups}
        warn(f"{path}:1: header repeats column name(s) {where_} (a typo in the file); the first of each is used")
    col = {}
    for i, c in enumerate(header):
        col.setdefault(c, i)
    body = rows[1:]
    if len(body) < 2:
        raise fail(path, f"{len(body)} waypoint(s); a mission needs at least two", line=len(rows))
    views, cands, gimbal_free, actions, curves, ground_rows, takeoff_rows = [], [], [], {}, [], [], []
    origin_hint = None
    parsed = []
    for k, row in enumerate(body):
        line = k + 2
        if len(row) != len(header):
            raise fail(path, f"{len(row)} fields; expected {len(header)} as in the header", line=line)

        def num(name, default=None, row=row, line=line):
            if name not in col:
                if default is None:
                    raise fail(path, f"no column {name!r}", line=1)
                return default
            return finite(row[col[name]], path, f"column {name!r}", line=line)

        lat, lon = num("latitude"), num("longitude")
        if not (-90 <= lat <= 90 and -180 <= lon <= 180):
            raise fail(path, f"latitude {lat} / longitude {lon}: expected [-90, 90] / [-180, 180]", line=line)
        parsed.append((line, row, num, lat, lon))
        if origin_hint is None:
            origin_hint = (lat, lon)
    ground = opts.ground()
    for line, row, num, lat, lon in parsed:
        mode = int(num("altitudemode", 0))
        if mode not in (0, 1):
            raise fail(path, f"altitudemode {mode}: expected 0 (above take-off) or 1 (above ground)", line=line)
        if mode == 1:
            ground_rows.append(line)
        else:
            takeoff_rows.append(line)
        h = ground + num("altitude(m)")
        gmode = int(num("gimbalmode"))
        if gmode not in (0, 1, 2):
            raise fail(path, f"gimbalmode {gmode}: expected 0 (none), 1 (focus POI) or 2 (interpolate)", line=line)
        poi = None
        plat, plon, palt = num("poi_latitude", 0.0), num("poi_longitude", 0.0), num("poi_altitude(m)", 0.0)
        if (plat, plon) != (0.0, 0.0):
            pmode = int(num("poi_altitudemode", 0))
            if pmode == 1:
                ground_rows.append(line)
            poi = GeoPoint(plat, plon, ground + palt)
        if gmode == 0:
            gimbal_free.append(line)
        for i in range(1, 16):
            a = f"actiontype{i}"
            if a not in col or not row[col[a]].strip():
                continue
            kind = int(finite(row[col[a]], path, f"column {a!r}", line=line))
            param = num(f"actionparam{i}", 0.0)
            # −1 is Litchi's empty slot; some writers fill unused slots with 0, 0 — a "stay"
            # of 0 ms, which does nothing and is no action either
            if kind < 0 or (kind == 0 and param == 0):
                continue
            lines = actions.setdefault(_ACTIONS.get(kind, f"type {kind}"), [])
            if line not in lines:  # one mention per waypoint, however many slots hold it
                lines.append(line)
        if num("curvesize(m)", 0.0) > 0:
            curves.append(line)
        speed = num("speed(m/s)", 0.0)
        views.append(View(
            where=f"{path}:{line}", lat_deg=lat, lon_deg=lon, alt_m=h,
            heading_deg=num("heading(deg)"), pitch_deg=num("gimbalpitchangle"),
            look_at=poi if gmode == 1 else None, target=poi if gmode == 1 else None,
            target_name="POI" if gmode == 1 else None,
            extra={"speed_m_s": speed if speed > 0 else None},
        ))
        if poi is not None:
            cands.append(poi)
    if gimbal_free:
        warn(f"{path}: gimbal mode 0 (not controlled by the mission) at lines {gimbal_free}: the pitch is taken from "
             "gimbalpitchangle")
    if actions:
        warn(f"{path}: dropped waypoint actions: " + "; ".join(f"{k} at lines {v}" for k, v in actions.items()))
    if curves:
        warn(f"{path}: curved turns (curvesize > 0) at lines {curves} dropped: the path is taken as straight segments")
    if ground_rows:
        warn(f"{path}: heights above ground (altitudemode 1) at lines {sorted(set(ground_rows))} are measured from a "
             f"flat ground at {ground:g} m (no terrain model); pass ground_alt_m=... to change it")
    if opts.origin is None and opts.ground_alt_m is None and takeoff_rows:
        warn(f"{path}: Litchi files do not record the take-off point, and heights are above it: without origin= "
             f"the local frame is centred on the first waypoint at {ground:g} m ellipsoidal height, so geodetic "
             "heights (and a re-export) are off by the real take-off altitude; pass origin=(lat_deg, lon_deg, alt_m) "
             "of the take-off point (for a file studykit exported: the origin of its shot), or ground_alt_m=")
    origin = default_origin(views, opts)
    targets = []
    for c in dict.fromkeys(cands):
        p = _geo.geodetic_to_local(c.lat_deg, c.lon_deg, c.alt_m, origin)
        targets.append(Target(p, opts.target_radius_m, opts.target_height_m, name="POI"))
    return [build_shot(views, opts, path=path, origin=origin, shot_id=path.stem, candidates=targets,
                       metadata={"source_format": "litchi"})]


def write_litchi(wps, path: Path, options: dict) -> None:
    """Litchi CSV of the waypoints (module docstring)."""
    if options:
        raise FormatError(f"{path}: litchi export: unknown option(s) {sorted(options)}; it takes none")
    if len(wps) > LITCHI_MAX_WAYPOINTS:
        raise FormatError(
            f"{path}: {len(wps)} waypoints, but Litchi missions hold at most {LITCHI_MAX_WAYPOINTS}; export with a larger "
            "position_tolerance_m / angle_tolerance_deg"
        )
    fast = [i for i, v in enumerate(wps.speed_m_s) if v > LITCHI_MAX_SPEED_M_S]
    if fast:
        warn(f"{path}: segment speeds above Litchi's {LITCHI_MAX_SPEED_M_S} m/s at waypoints {fast} were capped")
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(LITCHI_COLUMNS)
    for i in range(len(wps)):
        speed = min(max(float(wps.speed_m_s[i]), 0.1), LITCHI_MAX_SPEED_M_S)
        row = [f"{wps.lat_deg[i]:.10f}", f"{wps.lon_deg[i]:.10f}", f"{wps.height_m[i]:.4f}",
               f"{wps.heading_deg[i]:.4f}", "0", "0", "2", f"{wps.pitch_deg[i]:.4f}"]
        row += ["-1", "0"] * 15
        row += ["0", f"{speed:.4f}", "0", "0", "0", "0", "-1", "-1"]
        w.writerow(row)
    atomic_write_text(path, buf.getvalue())


def _sniff(text: str) -> bool:
    head = text.split("\n", 1)[0].lower()
    return "latitude" in head and "gimbalpitchangle" in head


#: this module's formats, assembled by :mod:`studykit.io._registry`
FORMATS = (
    FormatSpec("litchi", (".csv",), "Litchi mission CSV (waypoints, heading, gimbal pitch, POI)",
        load=load_litchi,
        export=write_litchi,
        sniff=_sniff),
)
