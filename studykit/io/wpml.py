"""DJI WPML missions: the KMZ with ``wpmz/template.kml`` and ``wpmz/waylines.wpml`` that
DJI's waypoint apps load; export and (for round trips) import of ``waylines.wpml``.

Export: one wayline, heights ``relativeToStartPoint`` (the origin is the start point; its
position is written as ``wpml:takeOffRefPoint``), per waypoint the speed of the segment that
ends there, the heading (``smoothTransition``, so heading is interpolated between
waypoints) and the gimbal pitch: set at the first waypoint (``gimbalRotate`` on reaching
it) and rotated evenly to each next waypoint's pitch (``gimbalEvenlyRotate`` between
adjacent points), which is the linear interpolation of the export model.

Import reads the same elements back: coordinates, ``executeHeight`` (relative to the
take-off point, at ``takeOffRefPoint`` if present else at ``ground_alt_m``; or WGS84
ellipsoidal heights), ``waypointHeadingAngle`` and the gimbal pitch actions.
"""

from __future__ import annotations

import io
import time
import zipfile
from pathlib import Path

from lxml import etree

from ..errors import FormatError
from ..shot import GeoOrigin
from ._common import ImportOptions, View, atomic_write_bytes, build_shot, fail, finite, warn
from ._format import FormatSpec
from ._xml import child, children, parse_xml, text_of

__all__ = ["WPML_NS", "write_wpml", "load_wpml"]

KML_NS = "http://www.opengis.net/kml/2.2"
WPML_NS = "http://www.dji.com/wpmz/1.0.2"
_MAX_SPEED_M_S = 15.0


def _e(parent, tag: str, text=None, ns: str = WPML_NS):
    el = etree.SubElement(parent, f"{{{ns}}}{tag}")
    if text is not None:
        el.text = str(text)
    return el


def _mission_config(doc, wps) -> None:
    mc = _e(doc, "missionConfig")
    _e(mc, "flyToWaylineMode", "safely")
    _e(mc, "finishAction", "goHome")
    _e(mc, "exitOnRCLost", "executeLostAction")
    _e(mc, "executeRCLostAction", "goBack")
    _e(mc, "takeOffSecurityHeight", "20")
    o = wps.origin
    _e(mc, "takeOffRefPoint", f"{o.lat_deg:.10f},{o.lon_deg:.10f},{o.alt_m:.4f}")
    _e(mc, "globalTransitionalSpeed", f"{min(float(max(wps.speed_m_s)), _MAX_SPEED_M_S):.3f}")


def _gimbal_action(group, action_id: int, func: str, pitch: float) -> None:
    a = _e(group, "action")
    _e(a, "actionId", action_id)
    _e(a, "actionActuatorFunc", func)
    p = _e(a, "actionActuatorFuncParam")
    if func == "gimbalRotate":
        _e(p, "gimbalHeadingYawBase", "north")
        _e(p, "gimbalRotateMode", "absoluteAngle")
    _e(p, "gimbalPitchRotateEnable", 1)
    _e(p, "gimbalPitchRotateAngle", f"{pitch:.4f}")
    _e(p, "gimbalRollRotateEnable", 0)
    _e(p, "gimbalRollRotateAngle", 0)
    if func == "gimbalRotate":
        _e(p, "gimbalYawRotateEnable", 0)
        _e(p, "gimbalYawRotateAngle", 0)
        _e(p, "gimbalRotateTimeEnable", 0)
        _e(p, "gimbalRotateTime", 0)
    _e(p, "payloadPositionIndex", 0)


def _placemark(folder, wps, i: int, execute: bool) -> None:
    pm = etree.SubElement(folder, f"{{{KML_NS}}}Placemark")
    pt = etree.SubElement(pm, f"{{{KML_NS}}}Point")
    etree.SubElement(pt, f"{{{KML_NS}}}coordinates").text = f"{wps.lon_deg[i]:.10f},{wps.lat_deg[i]:.10f}"
    _e(pm, "index", i)
    _e(pm, "executeHeight" if execute else "height", f"{wps.height_m[i]:.4f}")
    _e(pm, "waypointSpeed", f"{min(float(wps.speed_m_s[i]), _MAX_SPEED_M_S):.4f}")
    hp = _e(pm, "waypointHeadingParam")
    _e(hp, "waypointHeadingMode", "smoothTransition")
    heading = (float(wps.heading_deg[i]) + 180.0) % 360.0 - 180.0  # DJI wants [-180, 180]
    _e(hp, "waypointHeadingAngle", f"{heading:.4f}")
    _e(hp, "waypointPoiPoint", "0.000000,0.000000,0.000000")
    _e(hp, "waypointHeadingAngleEnable", 1)
    _e(hp, "waypointHeadingPathMode", "followBadArc")
    tp = _e(pm, "waypointTurnParam")
    _e(tp, "waypointTurnMode", "toPointAndStopWithDiscontinuityCurvature")
    _e(tp, "waypointTurnDampingDist", 0)
    _e(pm, "useStraightLine", 1)
    gid = 2 * i
    if i == 0:
        g = _e(pm, "actionGroup")
        _e(g, "actionGroupId", gid)
        _e(g, "actionGroupStartIndex", 0)
        _e(g, "actionGroupEndIndex", 0)
        _e(g, "actionGroupMode", "sequence")
        _e(_e(g, "actionTrigger"), "actionTriggerType", "reachPoint")
        _gimbal_action(g, 0, "gimbalRotate", float(wps.pitch_deg[0]))
    if i + 1 < len(wps):
        g = _e(pm, "actionGroup")
        _e(g, "actionGroupId", gid + 1)
        _e(g, "actionGroupStartIndex", i)
        _e(g, "actionGroupEndIndex", i + 1)
        _e(g, "actionGroupMode", "sequence")
        _e(_e(g, "actionTrigger"), "actionTriggerType", "betweenAdjacentPoints")
        _gimbal_action(g, 0, "gimbalEvenlyRotate", float(wps.pitch_deg[i + 1]))


def _document(wps, template: bool) -> bytes:
    root = etree.Element(f"{{{KML_NS}}}kml", nsmap={None: KML_NS, "wpml": WPML_NS})
    doc = etree.SubElement(root, f"{{{KML_NS}}}Document")
    if template:
        now = str(int(time.time() * 1000))
        _e(doc, "author", "studykit")
        _e(doc, "createTime", now)
        _e(doc, "updateTime", now)
    _mission_config(doc, wps)
    folder = etree.SubElement(doc, f"{{{KML_NS}}}Folder")
    if template:
        _e(folder, "templateType", "waypoint")
    _e(folder, "templateId", 0)
    if template:
        cs = _e(folder, "waylineCoordinateSysParam")
        _e(cs, "coordinateMode", "WGS84")
        _e(cs, "heightMode", "relativeToStartPoint")
    else:
        _e(folder, "executeHeightMode", "relativeToStartPoint")
        _e(folder, "waylineId", 0)
        seg = [float(((wps.position[k + 1] - wps.position[k]) ** 2).sum() ** 0.5) for k in range(len(wps) - 1)]
        _e(folder, "distance", f"{sum(seg):.3f}")
        _e(folder, "duration", f"{float(wps.t[-1] - wps.t[0]):.3f}")
    _e(folder, "autoFlightSpeed", f"{min(float(max(wps.speed_m_s)), _MAX_SPEED_M_S):.3f}")
    for i in range(len(wps)):
        _placemark(folder, wps, i, execute=not template)
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)


def write_wpml(wps, path: Path, options: dict) -> None:
    """The DJI WPML KMZ of the waypoints (module docstring)."""
    if options:
        raise FormatError(f"{path}: wpml export: unknown option(s) {sorted(options)}; it takes none")
    fast = [i for i, v in enumerate(wps.speed_m_s) if v > _MAX_SPEED_M_S]
    if fast:
        warn(f"{path}: segment speeds above {_MAX_SPEED_M_S} m/s at waypoints {fast} were capped")
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("wpmz/template.kml", _document(wps, template=True))
        z.writestr("wpmz/waylines.wpml", _document(wps, template=False))
    atomic_write_bytes(path, buf.getvalue())


def _pitch_of(group, path) -> tuple[str, float] | None:
    trigger = text_of(child(group, "actionTrigger"), "actionTriggerType") if child(group, "actionTrigger") is not None else None
    for a in children(group, "action"):
        func = text_of(a, "actionActuatorFunc")
        p = child(a, "actionActuatorFuncParam")
        if func in ("gimbalRotate", "gimbalEvenlyRotate") and p is not None and text_of(p, "gimbalPitchRotateEnable") != "0":
            value = finite(text_of(p, "gimbalPitchRotateAngle"), path, "<wpml:gimbalPitchRotateAngle>", line=p.sourceline)
            return trigger or "reachPoint", value
    return None


def load_wpml(path: Path, opts: ImportOptions) -> list:
    """The shot of a DJI WPML KMZ (its ``wpmz/waylines.wpml``)."""
    opts.check_extra("wpml")
    try:
        with zipfile.ZipFile(path) as z:
            data = z.read("wpmz/waylines.wpml")
    except (zipfile.BadZipFile, KeyError, OSError) as exc:
        raise fail(path, f"not a DJI WPML KMZ ({exc}); expected a zip with wpmz/waylines.wpml") from None
    inner = Path(f"{path}!wpmz/waylines.wpml")
    root = parse_xml(inner, data)
    doc = child(root, "Document")
    folder = child(doc, "Folder") if doc is not None else None
    if folder is None:
        raise fail(inner, "no <Document><Folder> wayline; expected one")
    mode = text_of(folder, "executeHeightMode") or "relativeToStartPoint"
    if mode not in ("relativeToStartPoint", "WGS84"):
        raise fail(inner, f"executeHeightMode {mode!r}: expected 'relativeToStartPoint' or 'WGS84' (terrain following "
                          "needs a terrain model)", line=folder.sourceline)
    ref = text_of(child(doc, "missionConfig"), "takeOffRefPoint") if child(doc, "missionConfig") is not None else None
    home = None
    if ref:
        parts = ref.split(",")
        if len(parts) != 3:
            raise fail(inner, f"takeOffRefPoint {ref!r}: expected 'lat,lon,height'")
        home = GeoOrigin(*(finite(x, inner, "takeOffRefPoint") for x in parts))
    base = opts.ground_alt_m if opts.ground_alt_m is not None else (home.alt_m if home else opts.ground())
    views, pitch, pending = [], 0.0, None
    for pm in children(folder, "Placemark"):
        pt = child(pm, "Point")
        coords = text_of(pt, "coordinates") if pt is not None else None
        if not coords:
            raise fail(inner, "<Placemark> without <Point><coordinates>; expected 'lon,lat'", line=pm.sourceline)
        lon, lat = (finite(x, inner, "<coordinates>", line=pt.sourceline) for x in coords.split(",")[:2])
        h = finite(text_of(pm, "executeHeight"), inner, "<wpml:executeHeight>", line=pm.sourceline)
        hp = child(pm, "waypointHeadingParam")
        heading = finite(text_of(hp, "waypointHeadingAngle") if hp is not None else None, inner,
                         "<wpml:waypointHeadingAngle>", line=pm.sourceline)
        if pending is not None:
            pitch, pending = pending, None
        for g in children(pm, "actionGroup"):
            got = _pitch_of(g, inner)
            if got is None:
                continue
            trigger, value = got
            if trigger == "betweenAdjacentPoints":
                pending = value
            else:
                pitch = value
        speed = text_of(pm, "waypointSpeed")
        views.append(View(where=f"{inner}:{pm.sourceline}", lat_deg=lat, lon_deg=lon,
                          alt_m=h + (base if mode == "relativeToStartPoint" else 0.0), heading_deg=heading, pitch_deg=pitch,
                          extra={"speed_m_s": float(speed) if speed else None}))
    if len(views) < 2:
        raise fail(inner, f"{len(views)} waypoint(s); a mission needs at least two")
    if pending is not None:
        warn(f"{inner}: a gimbal rotation after the last waypoint was dropped")
    origin = opts.origin or home or GeoOrigin(views[0].lat_deg, views[0].lon_deg, base)
    return [build_shot(views, opts, path=path, origin=origin, shot_id=path.stem, metadata={"source_format": "wpml"})]


#: this module's formats, assembled by :mod:`studykit.io._registry`
FORMATS = (
    FormatSpec("wpml", (".kmz",), "DJI WPML mission (KMZ with wpmz/template.kml and wpmz/waylines.wpml)",
        load=load_wpml,
        export=write_wpml),
)
