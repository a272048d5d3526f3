"""The editor's outputs: tables of the keyframes and plans, the session file and exports.
A mixin of :class:`~studykit.editor.ShotEditor`."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import EditorError

__all__ = ["Outputs"]


class Outputs:
    """Tables, :meth:`save` and :meth:`export` of a ShotEditor."""

    # ------------------------------------------------------------------ tables
    def keyframe_table(self):
        """One row per keyframe (pandas DataFrame): position (m), heading and pitch (deg),
        target, and the warnings shown next to it."""
        import pandas as pd

        warns = self.warnings
        rows = []
        for i, kf in enumerate(self.keyframes):
            rows.append({
                "keyframe": i, "north_m": float(kf.position[0]), "east_m": float(kf.position[2]),
                "up_m": float(kf.position[1]), "yaw_deg": kf.yaw_deg, "pitch_deg": kf.pitch_deg,
                "target": None if kf.target is None else (kf.target.name or f"r {kf.target.radius:.1f} m"),
                "warnings": " | ".join(f"{w.source}: {w.message}" for w in warns if w.keyframe == i),
            })
        return pd.DataFrame(rows)

    def plan_table(self):
        """One row per method (pandas DataFrame): status, plan wall time (s), flight time (s),
        median and 95th-percentile framing error (deg) and the target's mean visible share."""
        import pandas as pd

        with self._lock:
            results, traces = dict(self._results), dict(self._traces)
        rows = []
        for m in self.methods:
            r = results.get(m)
            tr = traces.get(m) or {}
            fe = [x for x in (tr.get("framing_deg") or []) if x is not None]
            vis = tr.get("visible") or []
            rows.append({
                "method": m, "status": "planning" if r is None else ("ok" if r.trajectory is not None else "failed"),
                "plan_s": None if r is None else r.seconds,
                "duration_s": r.trajectory.end_time if r is not None and r.trajectory is not None else None,
                "framing_median_deg": float(np.median(fe)) if fe else None,
                "framing_p95_deg": float(np.percentile(fe, 95)) if fe else None,
                "visible_mean": float(np.mean(vis)) if vis else None,
                "error": None if r is None else r.error,
            })
        return pd.DataFrame(rows)

    # ------------------------------------------------------------------ files
    def save(self, path, *, participant: str | None = None, expertise: str = "none", notes: str | None = None) -> Path:
        """Write the shot as a session file (:func:`studykit.io.save_session`); returns the path."""
        from ..io import Session, save_session

        shot = self.shot
        if shot is None:
            raise EditorError(f"save: the shot needs at least two keyframes to be saved, it has {len(self.keyframes)}")
        who = participant or shot.participant or "editor"
        session = Session(participant=who, expertise=expertise, scene=self.scene.name, shots=(shot,),
                          tool="studykit.editor", notes=notes)
        return save_session(session, path)

    def export(self, path, format: str | None = None, *, method: str = "ours", origin=None, timeout: float = 60.0, **options):
        """Export the ``method`` plan through :func:`studykit.io.export` (Litchi ``.csv``, QGC
        ``.plan``, DJI ``.kmz``, KML tour ``.kml``; by suffix unless ``format``); returns the
        :class:`~studykit.io.ExportReport`."""
        from ..io import export

        if method not in self.methods:
            raise EditorError(f"export: method must be one of the editor's {self.methods}, got {method!r}")
        traj = self.wait(timeout).get(method)
        if traj is None:
            raise EditorError(f"export: there is no {method!r} plan of the current shot: {self.plan_errors.get(method, 'nothing planned')}")
        return export(traj, path, format, origin=origin or self.origin, **options)

