"""The editor's background work: previews, re-plans and traces on their own threads, and
how their results are applied (only while their shot version is current). A mixin of
:class:`~studykit.editor.ShotEditor`; it uses the editor's lock, draft and views."""

from __future__ import annotations

import math
import time

import numpy as np

from ..errors import EditorError
from ..shot import Trajectory
from . import _views
from ._draft import Draft
from ._replan import KeyframeWarning, PlanResult, clearance_warnings, plan_capturing

__all__ = ["Background", "NO_TARGET"]

NO_TARGET = "no target at keyframes"
# Plans of this many earlier shots are kept for undo/redo.
_CACHE_SHOTS = 64


class Background:
    """Preview, planning and trace jobs of a ShotEditor (see the module docstring)."""

    # ------------------------------------------------------------------ preview
    @property
    def preview_pose(self) -> _views.PreviewPose | None:
        """The camera the preview shows: the selected keyframe's, or after :meth:`scrub`
        the planned trajectory's at the scrub time (``ours`` when planned, else the baseline)."""
        with self._lock:
            d = self.draft
            if self._preview["mode"] == "time":
                traj = self._preview_trajectory()
                if traj is not None:
                    return _views.trajectory_pose(traj, self._preview["t_s"])
            if self._selected is None:
                return None
            kf = d.keyframes[self._selected]
            return _views.PreviewPose(tuple(float(x) for x in kf.position), kf.yaw, kf.pitch, keyframe=self._selected)

    def _preview_trajectory(self) -> Trajectory | None:
        for m in self.methods:
            r = self._results.get(m)
            if r is not None and r.trajectory is not None:
                return r.trajectory
        return None

    def scrub(self, t_s: float) -> None:
        """Show the planned trajectory's camera at time ``t_s`` (s) in the preview."""
        if not (isinstance(t_s, (int, float, np.floating)) and math.isfinite(float(t_s))):
            raise EditorError(f"scrub: t_s must be a finite number of seconds, got {t_s!r}")
        with self._lock:
            self._preview = {"mode": "time", "t_s": float(t_s)}
            self._request_preview()

    def preview_image(self) -> np.ndarray:
        """The preview frame (h, w, 3) uint8 at ``preview_resolution``, rendered now."""
        with self._lock:
            pose, shot, target, traj = self._preview_inputs()
        if pose is None:
            raise EditorError("preview_image: there is no keyframe to preview; add one")
        return _views.preview_frame(self.scene, pose, shot, target, self.draft.fov_y, self.preview_resolution, traj)

    def _preview_inputs(self):
        pose = self.preview_pose
        d = self.draft
        target = d.keyframes[pose.keyframe].target if pose is not None and pose.keyframe is not None else None
        traj = self._preview_trajectory() if pose is not None and pose.t_s is not None else None
        return pose, d.shot, target, traj

    def _request_preview(self) -> None:
        if self._view is None:
            return
        pose, shot, target, traj = self._preview_inputs()
        self._previewer.submit((self._version, pose, shot, target, traj))

    def _preview_job(self, payload, worker) -> None:
        version, pose, shot, target, traj = payload
        if pose is None:
            image = None
        else:
            image = _views.preview_frame(self.scene, pose, shot, target, self.draft.fov_y, self.preview_resolution, traj)
        if worker.superseded():
            return
        with self._lock:
            if self._view is not None:
                self._view.preview_changed(image, pose, version)

    def set_from_preview(self, i: int | None = None, *, edit_id=None) -> None:
        """Keyframe ``i`` (default: selected) takes the preview camera's position, heading
        and pitch (after :meth:`scrub`: the planned camera at that time)."""
        with self._lock:
            pose = self.preview_pose
            if pose is None:
                raise EditorError("set_from_preview: there is no preview camera yet")
            k, kf = self._kf(i, "set_from_preview")
            pitch = float(np.clip(pose.pitch, self.draft.limits.gimbal_pitch_min, self.draft.limits.gimbal_pitch_max))
            new = kf.replace(position=np.array(pose.position), yaw=pose.yaw, pitch=pitch)
            self._commit(self.draft.replace_keyframe(k, new, "set_from_preview"), edit_id)

    def add_from_preview(self, *, edit_id=None) -> int:
        """A new keyframe at the preview camera, placed in the sequence where the scrubbed
        time lies (after the keyframe it passed last); returns its index."""
        with self._lock:
            pose = self.preview_pose
            if pose is None or pose.t_s is None:
                raise EditorError("add_from_preview: scrub the planned trajectory first (the preview shows a keyframe)")
            d = self.draft
            chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(d.shot.positions, axis=0), axis=1))])
            traj = self._preview_trajectory()
            share = pose.theta_m / max(float(traj.theta[-1]), 1e-9)
            at = int(np.searchsorted(chord / max(chord[-1], 1e-9), share, side="right"))
            at = int(np.clip(at, 1, len(d)))
            north, up, east = pose.position
            return self.add_keyframe(north, east, up, yaw_deg=math.degrees(pose.yaw), pitch_deg=math.degrees(pose.pitch),
                                     index=at, edit_id=edit_id)

    # ------------------------------------------------------------------ planning
    def _plan_job(self, payload, worker) -> None:
        version, draft = payload
        shot = draft.shot
        if shot is None:
            return
        done = []
        for method in self.methods:
            if worker.superseded():
                return
            if method.startswith("ours") and not shot.has_targets:
                missing = [i for i, kf in enumerate(shot.keyframes) if kf.target is None]
                res = PlanResult(version, method, None, f"{NO_TARGET} {missing}", (), 0.0)
            else:
                res = plan_capturing(version, shot, method, self.options, self.scene, self._warm.get(method),
                                     self.scene_aware)
            if res.trajectory is not None:
                self._warm[method] = res.trajectory
                done.append(res)
            self._apply(res, draft)
            if res.trajectory is not None and method not in self._primed and not worker.superseded():
                # the planner builds its re-plan solver on the first warm start: do that now,
                # not on the user's first drag (the result is the same shot's and is dropped)
                self._primed.add(method)
                plan_capturing(version, shot, method, self.options, self.scene, res.trajectory, self.scene_aware)
        self._tracer.submit((version, draft, done))

    def _trace_job(self, payload, worker) -> None:
        """Off the re-plan's critical path: the traces, and the clearance checks of the
        keyframes and of each planned path (the exact distances of open3d)."""
        version, draft, done = payload
        if version != self.version:
            return
        near = clearance_warnings(self.scene, draft.shot, self.clearance_m)
        with self._lock:
            if version == self._version:
                self._clearance[None] = near
                self._publish_warnings(draft)
        for res in done:
            if worker.superseded() or res.version != self.version:
                return
            extra = clearance_warnings(self.scene, draft.shot, self.clearance_m, res.trajectory)
            self._apply_traces(res, draft, _views.traces(res.trajectory), extra)

    def _publish_warnings(self, draft: Draft) -> None:
        self._remember(draft)
        if self._view is not None:
            self._view.plans_changed()
        self._changed.notify_all()

    def _remember(self, draft: Draft) -> None:
        self._cache[id(draft)] = (draft, dict(self._results), dict(self._traces), dict(self._clearance))
        self._cache.move_to_end(id(draft))
        while len(self._cache) > _CACHE_SHOTS:
            self._cache.popitem(last=False)

    def _apply(self, res: PlanResult, draft: Draft) -> None:
        with self._lock:
            if res.version != self._version:
                self.discarded += 1  # a newer edit came in: this plan must not be shown
                return
            self._results[res.method] = res
            self._remember(draft)
            if self._view is not None:
                self._view.plans_changed()
            self.timings.append({"version": res.version, "method": res.method, "plan_s": res.seconds,
                                 "edit_to_path_s": time.perf_counter() - self._edit_at[res.version],
                                 "n_keyframes": len(draft), "ok": res.trajectory is not None})
            if self._preview["mode"] == "time" and res.method == self.methods[0]:
                self._request_preview()
            self._changed.notify_all()

    def _apply_traces(self, res: PlanResult, draft: Draft, tr: dict, extra: list) -> None:
        with self._lock:
            if res.version != self._version:
                return
            self._traces[res.method] = tr
            self._clearance[res.method] = extra
            self._publish_warnings(draft)

    def _job_failed(self, payload, exc: BaseException) -> None:
        """A preview or trace job raised what it should not have: say so (shot warnings, status)."""
        text = f"internal error: {type(exc).__name__}: {exc}"
        with self._lock:
            self._notes.append(KeyframeWarning(None, "editor", text, type(exc).__name__))
            if self._view is not None:
                self._view.plans_changed()
                self._view.status(text)

    def _plan_failed(self, payload, exc: BaseException) -> None:
        """The plan job raised: as :meth:`_job_failed`, and the current shot's missing plans get
        that error, so that :meth:`wait` returns instead of timing out."""
        version, _ = payload
        with self._lock:
            if version == self._version:
                text = f"internal error: {type(exc).__name__}: {exc}"
                for m in self.methods:
                    self._results.setdefault(m, PlanResult(version, m, None, text, (), 0.0))
                self._changed.notify_all()
        self._job_failed(payload, exc)

