"""Google Earth KML: tours (``gx:Tour`` of ``gx:FlyTo`` with ``Camera`` or ``LookAt``) and
camera views of placemarks, import and tour export.

Conventions. KML ``heading`` is a compass heading like our yaw; ``tilt`` 0 looks straight
down and 90 at the horizon, so ``pitch = tilt - 90°``. ``roll`` cannot be flown by a gimbal
camera (our roll is 0): it is dropped with a warning. A ``LookAt`` is converted to the
camera pose it implies: the camera sits ``range`` metres from the look-at point, back along
the view direction given by ``heading`` and ``tilt``. ``altitudeMode``: ``absolute`` heights
are taken as ellipsoidal; ``relativeToGround``/``relativeToSeaFloor`` heights and the
``clamp*`` modes are measured from a flat ground at ``ground_alt_m`` (studykit has no
terrain model; a warning says so); following the KML reference a Camera's clamp modes
act as relative ones and a LookAt's or Point's put it on the ground. Keyframe times are the tour's cumulative ``gx:duration``
of FlyTo and Wait entries (``metadata["keyframe_times_s"]``).

Each tour is one shot; views outside tours form one shot per Document/Folder that holds
them. Point placemarks become target candidates (``metadata["target_candidates"]``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from lxml import etree

from ..shot import Target
from . import _geo
from ._common import ImportOptions, View, build_shot, default_origin, fail, finite, warn, atomic_write_bytes
from ._format import FormatSpec
from ._xml import child, local, parse_xml, text_of

__all__ = ["load_kml", "write_kml_tour", "KML_NS", "GX_NS"]

KML_NS = "http://www.opengis.net/kml/2.2"
GX_NS = "http://www.google.com/kml/ext/2.2"
ALTITUDE_MODES = ("absolute", "relativeToGround", "clampToGround", "relativeToSeaFloor", "clampToSeaFloor")


class _Ctx:
    def __init__(self, path: Path, opts: ImportOptions):
        self.path = path
        self.opts = opts
        self.flat_ground: list[int] = []
        self.rolls: list[str] = []


def _num(elem, name: str, ctx: _Ctx, default=None) -> float:
    c = child(elem, name)
    if c is None or c.text is None or not c.text.strip():
        if default is None:
            raise fail(ctx.path, f"<{local(elem)}> has no <{name}>; expected a number", line=elem.sourceline)
        return float(default)
    return finite(c.text, ctx.path, f"<{name}>", line=c.sourceline)


def _altitude_mode(elem, ctx: _Ctx) -> str:
    for c in elem:
        if local(c) == "altitudeMode":
            mode = (c.text or "").strip()
            if mode not in ALTITUDE_MODES:
                raise fail(ctx.path, f"unknown altitudeMode {mode!r}; expected one of {list(ALTITUDE_MODES)}", line=c.sourceline)
            return mode
    return "clampToGround"


def _height(elem, ctx: _Ctx, alt: float | None = None) -> float:
    """Ellipsoidal height of a Camera, LookAt or Point. The KML reference: a Camera's
    clamp modes act as relative ones (an eye on the terrain would see nothing); for a LookAt
    or Point they put it on the ground, ignoring <altitude>."""
    if alt is None:
        alt = _num(elem, "altitude", ctx, default=0.0)
    mode = _altitude_mode(elem, ctx)
    if mode == "absolute":
        return alt
    ctx.flat_ground.append(elem.sourceline)
    clamped = mode.startswith("clamp") and local(elem) != "Camera"
    return ctx.opts.ground() + (0.0 if clamped else alt)


def _view(elem, ctx: _Ctx, time_s=None, extra=None) -> View:
    """A View of a <Camera> or <LookAt> element."""
    kind = local(elem)
    lon = _num(elem, "longitude", ctx)
    lat = _num(elem, "latitude", ctx)
    if not -90.0 <= lat <= 90.0 or not -180.0 <= lon <= 180.0:
        raise fail(ctx.path, f"<{kind}> latitude {lat} / longitude {lon}: expected [-90, 90] / [-180, 180]", line=elem.sourceline)
    h = _height(elem, ctx)
    heading = _num(elem, "heading", ctx, default=0.0)
    tilt = _num(elem, "tilt", ctx, default=0.0)
    if not 0.0 <= tilt <= 180.0:
        raise fail(ctx.path, f"<{kind}> tilt {tilt}: expected 0 (straight down) to 180 (straight up)", line=elem.sourceline)
    where = f"{ctx.path}:{elem.sourceline} <{kind}>"
    if kind == "Camera":
        roll = _num(elem, "roll", ctx, default=0.0)
        if roll != 0.0:
            ctx.rolls.append(f"line {elem.sourceline}: roll {roll:g}°")
        return View(where=where, lat_deg=lat, lon_deg=lon, alt_m=h, heading_deg=heading, pitch_deg=tilt - 90.0,
                    time_s=time_s, extra=dict(extra or {}))
    rng = _num(elem, "range", ctx)
    if rng < 0:
        raise fail(ctx.path, f"<LookAt> range {rng}: expected a distance >= 0 m", line=elem.sourceline)
    return View(where=where, lat_deg=lat, lon_deg=lon, alt_m=h, heading_deg=heading, pitch_deg=tilt - 90.0,
                time_s=time_s, extra=dict(extra or {}), look_from_range_m=rng)


def _tour_views(tour, ctx: _Ctx) -> list[View]:
    playlist = child(tour, "Playlist")
    views: list[View] = []
    t = 0.0
    for item in (playlist if playlist is not None else []):
        kind = local(item)
        if kind in ("FlyTo", "Wait"):
            dur = _num(item, "duration", ctx, default=0.0)
            if dur < 0:
                raise fail(ctx.path, f"<gx:{kind}> duration {dur}: expected >= 0 s", line=item.sourceline)
            t += dur
        if kind == "FlyTo":
            view_elem = next((c for c in item if local(c) in ("Camera", "LookAt")), None)
            if view_elem is None:
                raise fail(ctx.path, "<gx:FlyTo> has no <Camera> or <LookAt>; expected one", line=item.sourceline)
            mode = text_of(item, "flyToMode") or "bounce"
            views.append(_view(view_elem, ctx, time_s=t, extra={"fly_to_mode": mode}))
    if not views:
        raise fail(ctx.path, "empty tour: <gx:Tour> has no <gx:FlyTo> with a <Camera> or <LookAt>", line=tour.sourceline)
    return views


def _inside(elem, names) -> bool:
    p = elem.getparent()
    while p is not None:
        if local(p) in names:
            return True
        p = p.getparent()
    return False


def _container(elem):
    p = elem.getparent()
    while p is not None and local(p) not in ("Document", "Folder"):
        p = p.getparent()
    return p


def _candidates(root, ctx: _Ctx, origin) -> list[Target]:
    out = []
    for pm in root.iter("{*}Placemark"):
        point = child(pm, "Point")
        if point is None or _inside(pm, ("Update",)):
            continue
        coords = text_of(point, "coordinates")
        if not coords:
            raise fail(ctx.path, "<Point> has no <coordinates>; expected 'lon,lat[,alt]'", line=point.sourceline)
        parts = coords.split(",")
        if len(parts) not in (2, 3):
            raise fail(ctx.path, f"<coordinates> {coords!r}: expected 'lon,lat[,alt]'", line=point.sourceline)
        lon, lat = (finite(x, ctx.path, "<coordinates>", line=point.sourceline) for x in parts[:2])
        alt = finite(parts[2], ctx.path, "<coordinates>", line=point.sourceline) if len(parts) == 3 else 0.0
        h = _height(point, ctx, alt)
        centre = _geo.geodetic_to_local(lat, lon, h, origin) + np.array([0.0, ctx.opts.target_height_m / 2, 0.0])
        out.append(Target(centre, ctx.opts.target_radius_m, ctx.opts.target_height_m, name=text_of(pm, "name")))
    return out


def load_kml(path: Path, opts: ImportOptions, data: bytes | None = None) -> list:
    """Shots of a KML file (see the module docstring)."""
    path = Path(path)
    ctx = _Ctx(path, opts)
    root = parse_xml(path, data)
    if local(root) != "kml":
        raise fail(path, f"root element <{local(root)}>: expected <kml>", line=root.sourceline)
    groups: list[tuple[str, list[View]]] = []
    for i, tour in enumerate(root.iter("{*}Tour")):
        groups.append((text_of(tour, "name") or f"tour{i + 1}", _tour_views(tour, ctx)))
    by_container: dict = {}
    for elem in root.iter("{*}Camera", "{*}LookAt"):
        if _inside(elem, ("Tour", "Update")):
            continue
        by_container.setdefault(_container(elem), []).append(_view(elem, ctx))
    for j, (cont, views) in enumerate(by_container.items()):
        name = (text_of(cont, "name") if cont is not None else None) or f"views{j + 1}"
        groups.append((name, views))
    if not groups:
        raise fail(path, "no <gx:Tour> and no <Camera>/<LookAt> view found; expected a tour or camera views")
    if ctx.rolls:
        warn(f"{path}: dropped camera roll (a gimbal camera flies with roll 0): " + "; ".join(ctx.rolls))
    all_views = [v for _, vs in groups for v in vs]
    origin = default_origin(all_views, opts)
    candidates = _candidates(root, ctx, origin)
    if ctx.flat_ground:
        lines = sorted(set(ctx.flat_ground))
        warn(
            f"{path}: heights relative to ground or clamped to it (lines {lines}) are measured from a flat ground "
            f"at {opts.ground():g} m ellipsoidal height (no terrain model); pass ground_alt_m=... to change it"
        )
    shots, seen = [], set()
    for name, views in groups:
        sid = name
        k = 2
        while sid in seen:
            sid, k = f"{name}-{k}", k + 1
        seen.add(sid)
        shots.append(build_shot(views, opts, path=path, origin=origin, shot_id=sid, candidates=candidates,
                                metadata={"source_format": "kml"}))
    return shots


# ---------------------------------------------------------------- export


def _sub(parent, tag: str, text=None, ns: str = KML_NS):
    e = etree.SubElement(parent, f"{{{ns}}}{tag}")
    if text is not None:
        e.text = text
    return e


def write_kml_tour(wps, path: Path, options: dict) -> None:
    """A KML with a gx:Tour of gx:FlyTo Camera views at the waypoints (absolute heights) and
    a LineString of the path, to preview a plan in Google Earth."""
    unknown = sorted(set(options) - {"fly_to_mode"})
    if unknown:
        raise fail(path, f"kml export: unknown option(s) {unknown}; expected fly_to_mode")
    mode = options.get("fly_to_mode", "smooth")
    if mode not in ("smooth", "bounce"):
        raise fail(path, f"kml export: fly_to_mode={mode!r}; expected 'smooth' or 'bounce'")
    root = etree.Element(f"{{{KML_NS}}}kml", nsmap={None: KML_NS, "gx": GX_NS})
    doc = _sub(root, "Document")
    _sub(doc, "name", wps.name)
    tour = _sub(doc, "Tour", ns=GX_NS)
    _sub(tour, "name", wps.name)
    playlist = _sub(tour, "Playlist", ns=GX_NS)
    prev_t = wps.t[0]
    for i in range(len(wps)):
        fly = _sub(playlist, "FlyTo", ns=GX_NS)
        _sub(fly, "duration", f"{wps.t[i] - prev_t:.6f}", ns=GX_NS)
        _sub(fly, "flyToMode", mode, ns=GX_NS)
        prev_t = wps.t[i]
        cam = _sub(fly, "Camera")
        _sub(cam, "longitude", f"{wps.lon_deg[i]:.10f}")
        _sub(cam, "latitude", f"{wps.lat_deg[i]:.10f}")
        _sub(cam, "altitude", f"{wps.alt_m[i]:.4f}")
        _sub(cam, "heading", f"{wps.heading_deg[i]:.6f}")
        _sub(cam, "tilt", f"{wps.pitch_deg[i] + 90.0:.6f}")
        _sub(cam, "roll", "0")
        _sub(cam, "altitudeMode", "absolute")
    pm = _sub(doc, "Placemark")
    _sub(pm, "name", f"{wps.name} path")
    line = _sub(pm, "LineString")
    _sub(line, "altitudeMode", "absolute")
    _sub(line, "coordinates", " ".join(f"{lo:.10f},{la:.10f},{al:.4f}" for lo, la, al in zip(wps.lon_deg, wps.lat_deg, wps.alt_m)))
    atomic_write_bytes(path, etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True))


def _sniff(text: str) -> bool:
    return "<kml" in text[:4096]


#: this module's formats, assembled by :mod:`studykit.io._registry`
FORMATS = (
    FormatSpec("kml", (".kml",), "Google Earth KML: gx:Tour of FlyTo Camera/LookAt, placemark camera views",
        load=load_kml,
        export=write_kml_tour,
        sniff=_sniff),
)
