"""The editor's Jupyter widget: an anywidget whose JavaScript draws and sends actions.

Python publishes four dicts as synced traits — ``map`` (image, extent), ``state`` (the
keyframes, selection, undo/redo, version), ``plans`` (paths, traces, warnings per method,
with the version they belong to) and ``preview`` (the camera image) — and the front end
(``_editor.js``) sends one message per user action (``{"action": "move", ...}``), which
:meth:`EditorView.handle` turns into the same :class:`~studykit.editor.ShotEditor` method a
notebook would call. The front end draws a plan whose version is not the shot's as stale
(grey, dashed), so an old path is never shown as the current one.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import anywidget
import traitlets

from ..errors import StudykitError
from . import _views

__all__ = ["EditorWidget", "EditorView"]

_HERE = Path(__file__).parent


class EditorWidget(anywidget.AnyWidget):
    """The front end; see the module docstring for its traits."""

    _esm = _HERE / "_editor.js"
    _css = _HERE / "_editor.css"
    map = traitlets.Dict().tag(sync=True)
    state = traitlets.Dict().tag(sync=True)
    plans = traitlets.Dict().tag(sync=True)
    preview = traitlets.Dict().tag(sync=True)
    status = traitlets.Unicode("").tag(sync=True)
    export_formats = traitlets.List().tag(sync=True)

    def __repr__(self) -> str:
        # the default repr lists every trait, images included: far too long for a notebook
        st = self.state or {}
        return f"ShotEditor widget ({len(st.get('keyframes', []))} keyframes, version {st.get('version')})"


def _target_dict(t) -> dict | None:
    if t is None:
        return None
    return {"north": float(t.center[0]), "east": float(t.center[2]), "up": float(t.center[1]),
            "radius": float(t.radius), "height": float(t.height), "name": t.name}


class EditorView:
    """Keeps an :class:`EditorWidget` in step with a ShotEditor and routes its messages."""

    def __init__(self, editor) -> None:
        self.editor = editor
        m = editor.map
        w, h = m.size
        self.widget = EditorWidget(
            map={"src": _views.data_url(m.image, "jpeg", 88), "extent": list(m.extent), "width": w, "height": h},
            export_formats=["litchi", "qgc-plan", "wpml", "kml"],
        )
        self.widget.on_msg(self._on_msg)
        self.shot_changed()
        self.plans_changed()

    # ------------------------------------------------------------------ Python -> browser
    def shot_changed(self) -> None:
        ed = self.editor
        d = ed.draft
        kfs = []
        for kf in d.keyframes:
            kfs.append({"north": float(kf.position[0]), "east": float(kf.position[2]), "up": float(kf.position[1]),
                        "yaw_deg": kf.yaw_deg, "pitch_deg": kf.pitch_deg, "target": _target_dict(kf.target),
                        "box": list(kf.target_box) if kf.target_box else None})
        lim = d.limits
        self.widget.state = {
            "version": ed.version, "edit_id": ed._edit_ids.get(ed.version), "keyframes": kfs,
            "selected": ed.selected, "can_undo": ed.can_undo, "can_redo": ed.can_redo,
            "methods": list(ed.methods), "pitch_range_deg": [math.degrees(lim.gimbal_pitch_min), math.degrees(lim.gimbal_pitch_max)],
            "min_up_m": float(lim.min_altitude), "nudge_m": ed.nudge_m,
        }

    def plans_changed(self) -> None:
        ed = self.editor
        with ed._lock:
            results, traces = dict(ed._results), dict(ed._traces)
            version = ed.version
        methods = {}
        for m in ed.methods:
            r = results.get(m)
            if r is None:
                methods[m] = {"status": "planning"}
            elif r.trajectory is None:
                methods[m] = {"status": "failed", "error": r.error}
            else:
                methods[m] = {"status": "ok", "path": _views.path_points(r.trajectory), "seconds": r.seconds,
                              "duration_s": r.trajectory.end_time, "traces": traces.get(m)}
        self.widget.plans = {
            "version": version, "edit_id": ed._edit_ids.get(version), "methods": methods,
            "warnings": [w.to_dict() for w in ed.warnings],
        }

    def preview_changed(self, image, pose, version: int) -> None:
        if image is None:
            self.widget.preview = {"src": None, "version": version}
            return
        self.widget.preview = {
            "src": _views.data_url(image, "jpeg", 90), "version": version, "width": int(image.shape[1]),
            "height": int(image.shape[0]), "keyframe": pose.keyframe, "t_s": pose.t_s, "method": pose.method,
        }

    def status(self, text: str) -> None:
        self.widget.status = text

    # ------------------------------------------------------------------ browser -> Python
    def _on_msg(self, widget, content, buffers) -> None:
        try:
            text = self.handle(content)
        except (StudykitError, ValueError, TypeError, KeyError) as exc:
            text = f"{content.get('action', '?')}: {exc}" if isinstance(content, dict) else str(exc)
        if text is not None:
            self.status(text)

    def handle(self, msg: dict[str, Any]) -> str | None:
        """Do the action ``msg`` asks for; returns a status line (or None)."""
        ed = self.editor
        a = msg.get("action")
        eid = msg.get("edit_id")
        i = msg.get("index")
        if a == "select":
            ed.select(i)
        elif a == "move":
            ed.move(i, north_m=msg.get("north_m"), east_m=msg.get("east_m"), up_m=msg.get("up_m"), edit_id=eid)
        elif a == "nudge":
            ed.nudge(i, d_north_m=msg.get("d_north_m", 0.0), d_east_m=msg.get("d_east_m", 0.0),
                     d_up_m=msg.get("d_up_m", 0.0), edit_id=eid)
        elif a == "heading":
            ed.set_heading(i, yaw_deg=msg.get("yaw_deg"), pitch_deg=msg.get("pitch_deg"), edit_id=eid)
        elif a == "add":
            k = ed.add_keyframe(msg["north_m"], msg["east_m"], index=msg.get("at"), edit_id=eid)
            return f"added keyframe {k}"
        elif a == "delete":
            ed.delete(i, edit_id=eid)
        elif a == "reorder":
            ed.reorder(i, msg["to"], edit_id=eid)
        elif a == "undo":
            return None if ed.undo() else "nothing to undo"
        elif a == "redo":
            return None if ed.redo() else "nothing to redo"
        elif a == "scrub":
            ed.scrub(float(msg["t_s"]))
        elif a == "from_preview":
            ed.set_from_preview(i, edit_id=eid)
            return f"keyframe {ed.selected} set from the preview camera"
        elif a == "add_from_preview":
            k = ed.add_from_preview(edit_id=eid)
            return f"added keyframe {k} at the preview camera"
        elif a == "box":
            self.status(f"identifying the target of keyframe {i} ...")
            t = ed.identify_target(i, msg["box"], edit_id=eid)
            return f"keyframe {i}: target {t.name or ''} (radius {t.radius:.1f} m, height {t.height:.1f} m)"
        elif a == "save":
            return f"saved {ed.save(msg['path'])}"
        elif a == "export":
            rep = ed.export(msg["path"], msg.get("format") or None)
            return str(rep)
        else:
            return f"unknown action {a!r}"
        return None
