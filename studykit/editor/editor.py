"""``ShotEditor``: design a shot over a scene's map while the planner re-plans it live.

The editor is plain Python first: every action of the widget is a method
(:meth:`~ShotEditor.add_keyframe`, :meth:`~ShotEditor.move`, :meth:`~ShotEditor.undo`,
:meth:`~ShotEditor.save`, ...), and the widget (:attr:`ShotEditor.widget`, built on first
display) only sends those actions and draws what the editor publishes. State changes happen
under one lock and bump :attr:`~ShotEditor.version`; the re-planner (a background thread,
:mod:`studykit.editor._replan`) plans ``ours`` and the baseline for the newest version and
a result is applied only while its version is current. Undo/redo keep every shot of the
session, with their plans, so stepping back shows the old plan at once.
"""

from __future__ import annotations

import atexit
import collections
import math
import threading
import time
import weakref
from typing import Any

import numpy as np

from ..errors import EditorError, StudykitError
from ..shot import Keyframe, Shot, Target, Trajectory
from . import _views
from ._draft import Draft, keep_aim, keyframe_at
from ._background import NO_TARGET, Background
from ._outputs import Outputs
from ._replan import KeyframeWarning, LatestWorker, PlanResult, capture, keyframe_of_warning

__all__ = ["ShotEditor", "DEFAULT_OPTIONS_N"]

#: The editor plans with this many stages by default: a warm re-plan of ``ours`` and a
#: baseline then fits the 0.3 s budget from the end of a drag to the redrawn path.
DEFAULT_OPTIONS_N = 40
_BASELINES = ("ang", "lookat", "ours-cf")
# Open editors, closed at interpreter exit: a worker thread still inside the solver or the
# ray caster when the interpreter tears down aborts the process.
_LIVE: "weakref.WeakSet[ShotEditor]" = weakref.WeakSet()


@atexit.register
def _close_all() -> None:
    for ed in list(_LIVE):
        ed.close(timeout=5.0)


class ShotEditor(Background, Outputs):
    """Edit ``shot`` (a :class:`~studykit.shot.Shot`, or None to start from nothing) over
    ``scene`` (a :class:`~studykit.scene.Scene`, or a reference :func:`studykit.scene.resolve`
    reads: an example name, ``city:SEED`` or a mesh file).

    ``baseline``: the method drawn beside ``ours`` (``ang``, ``lookat`` or ``ours-cf``);
    ``options``: :class:`~studykit.planner.PlannerOptions` (default ``N=40``);
    ``origin``: the :class:`~studykit.shot.GeoOrigin` for exports when the shot has none;
    ``debounce_s``: quiet time before a re-plan starts; ``keep_aim``: moving a keyframe turns
    its camera with the bearing to its target; ``clearance_m`` (default
    ``options.clearance_m``): keyframes and paths closer to the scene are warned about;
    ``scene_aware``: plan with the scene in the problem (``plan(..., scene=)``: clearance
    rows, occlusion cost; the problem is built once per shape, but the scene's corridors, sight
    planes and exact checks made a warm re-plan after a 2 m move 0.70 s median at N = 40 against
    0.22 s scene-free on ten example-study shots, too slow to follow a drag — so off by default;
    the clearance warnings are shown either way). Display the editor (or :attr:`widget`) in
    JupyterLab to edit with the mouse; call the methods to edit from code.
    """

    def __init__(self, shot: Shot | None = None, scene=None, *, baseline: str = "ang", options=None, origin=None,
                 preview_resolution: tuple[int, int] = (320, 180), map_width_px: int = 640, map_extent=None,
                 debounce_s: float = 0.03, keep_aim: bool = True, nudge_m: float = 1.0, shot_id: str = "editor",
                 clearance_m: float | None = None, scene_aware: bool = False) -> None:
        from ..planner import PlannerOptions
        from ..scene import Scene, resolve

        if isinstance(scene, str):
            scene = resolve(scene, where="ShotEditor(scene=...)")
        if not isinstance(scene, Scene):
            raise EditorError(f"ShotEditor: scene must be a studykit Scene or an example scene's name, got {type(scene).__name__}")
        if baseline not in _BASELINES:
            raise EditorError(f"ShotEditor: baseline must be one of {_BASELINES}, got {baseline!r}")
        options = options if options is not None else PlannerOptions(N=DEFAULT_OPTIONS_N)
        if not isinstance(options, PlannerOptions):
            raise EditorError(f"ShotEditor: options must be PlannerOptions, got {type(options).__name__}")
        if not (isinstance(nudge_m, (int, float)) and nudge_m > 0):
            raise EditorError(f"ShotEditor: nudge_m must be a positive number of metres, got {nudge_m!r}")
        self.scene = scene
        self.methods = ("ours", baseline)
        self.options = options
        self.origin = origin
        self.preview_resolution = (int(preview_resolution[0]), int(preview_resolution[1]))
        self.keep_aim = bool(keep_aim)
        self.scene_aware = bool(scene_aware)
        c = clearance_m if clearance_m is not None else getattr(options, "clearance_m", 4.0)
        if not (isinstance(c, (int, float)) and math.isfinite(c) and c >= 0):
            raise EditorError(f"ShotEditor: clearance_m must be a number of metres >= 0, got {clearance_m!r}")
        self.clearance_m = float(c)
        self.nudge_m = float(nudge_m)
        draft = Draft.of(shot, scene.name, shot_id)
        if shot is not None and draft.template.get("scene") in (None, "none"):
            draft = Draft(draft.keyframes, {**draft.template, "scene": scene.name})
        self._lock = threading.RLock()
        self._changed = threading.Condition(self._lock)
        self._history: list[Draft] = [draft]
        self._at = 0
        self._version = 0
        self._edit_at: dict[int, float] = {0: time.perf_counter()}
        self._edit_ids: dict[int, Any] = {0: None}
        self._results: dict[str, PlanResult] = {}
        self._traces: dict[str, dict] = {}
        self._clearance: dict[str | None, list[KeyframeWarning]] = {}
        self._cache: collections.OrderedDict[int, tuple[Draft, dict, dict, dict]] = collections.OrderedDict()
        self._warm: dict[str, Trajectory] = {}
        self._primed: set[str] = set()
        self._selected: int | None = 0 if len(draft) else None
        self._preview: dict[str, Any] = {"mode": "keyframe", "t_s": 0.0}
        self._notes: list[KeyframeWarning] = []
        self.timings: list[dict[str, Any]] = []
        self.discarded = 0
        self._view = None
        self._map: _views.MapView | None = None
        self._map_args = (int(map_width_px), map_extent)
        self._planner = LatestWorker(self._plan_job, debounce_s, "studykit-editor-plan", self._plan_failed)
        self._previewer = LatestWorker(self._preview_job, 0.0, "studykit-editor-preview", self._job_failed)
        # traces on their own thread: the planner is free for the next edit at once
        self._tracer = LatestWorker(self._trace_job, 0.0, "studykit-editor-traces", self._job_failed)
        _LIVE.add(self)
        self._planner.submit((0, draft))

    # ------------------------------------------------------------------ state
    @property
    def draft(self) -> Draft:
        with self._lock:
            return self._history[self._at]

    @property
    def shot(self) -> Shot | None:
        """The shot as edited now (None with fewer than two keyframes)."""
        return self.draft.shot

    @property
    def keyframes(self) -> tuple[Keyframe, ...]:
        return self.draft.keyframes

    @property
    def version(self) -> int:
        """Bumped by every change of the shot (edits, undo, redo)."""
        with self._lock:
            return self._version

    @property
    def selected(self) -> int | None:
        with self._lock:
            return self._selected

    @property
    def can_undo(self) -> bool:
        with self._lock:
            return self._at > 0

    @property
    def can_redo(self) -> bool:
        with self._lock:
            return self._at < len(self._history) - 1

    @property
    def plans(self) -> dict[str, Trajectory | None]:
        """Trajectories of the current shot planned so far (None where planning failed)."""
        with self._lock:
            return {m: r.trajectory for m, r in self._results.items()}

    @property
    def plan_errors(self) -> dict[str, str]:
        with self._lock:
            return {m: r.error for m, r in self._results.items() if r.error}

    @property
    def traces(self) -> dict[str, dict]:
        with self._lock:
            return dict(self._traces)

    @property
    def warnings(self) -> list[KeyframeWarning]:
        """The current shot's warnings: the planner's (per method) and the editor's own."""
        with self._lock:
            draft = self._history[self._at]
            out = []
            for m in self.methods:
                r = self._results.get(m)
                if r is None:
                    continue
                out += r.warnings
                if r.error and not r.error.startswith(NO_TARGET):
                    # a failed plan usually names the keyframe at fault: show it there
                    k = keyframe_of_warning(r.error, draft.shot)
                    out.append(KeyframeWarning(k, m, f"not planned: {r.error}", "PlanningError"))
            for found in self._clearance.values():
                out += found
            return out + self._missing_targets(draft) + list(self._notes)

    def warnings_of(self, i: int) -> list[KeyframeWarning]:
        """The warnings shown next to keyframe ``i``."""
        return [w for w in self.warnings if w.keyframe == i]

    @staticmethod
    def _missing_targets(draft: Draft) -> list[KeyframeWarning]:
        return [KeyframeWarning(i, "editor", f"keyframe {i} has no target: draw a box around it on the preview "
                                "(ours frames targets; it is not planned until every keyframe has one)")
                for i, kf in enumerate(draft.keyframes) if kf.target is None]

    def wait(self, timeout: float = 60.0) -> dict[str, Trajectory | None]:
        """Block until every method has a result for the current shot (or ``timeout`` s
        passed: EditorError); returns :attr:`plans`."""
        deadline = time.perf_counter() + timeout
        with self._changed:
            while True:
                if self._history[self._at].shot is None or all(m in self._results for m in self.methods):
                    return self.plans
                left = deadline - time.perf_counter()
                if left <= 0:
                    raise EditorError(f"wait: the plans of shot version {self._version} were not ready within {timeout} s")
                self._changed.wait(left)

    def wait_traces(self, timeout: float = 60.0) -> dict[str, dict]:
        """Like :meth:`wait`, then until the traces of every planned method are in."""
        self.wait(timeout)
        deadline = time.perf_counter() + timeout
        with self._changed:
            while not all(m in self._traces for m, r in self._results.items() if r.trajectory is not None):
                left = deadline - time.perf_counter()
                if left <= 0:
                    raise EditorError(f"wait_traces: traces of shot version {self._version} not ready within {timeout} s")
                self._changed.wait(left)
            return dict(self._traces)

    # ------------------------------------------------------------------ edits
    def _commit(self, new: Draft, edit_id=None) -> int:
        with self._lock:
            del self._history[self._at + 1:]
            self._history.append(new)
            self._at += 1
            return self._switched(edit_id)

    def _switched(self, edit_id) -> int:
        """The shot changed to ``self._history[self._at]``: new version, plans from the
        cache or a re-plan, views told. Called with the lock held."""
        draft = self._history[self._at]
        self._version += 1
        v = self._version
        self._edit_at[v] = time.perf_counter()
        self._edit_ids[v] = edit_id
        cached = self._cache.get(id(draft))
        if cached is not None and cached[0] is draft:
            self._results, self._traces, self._clearance = dict(cached[1]), dict(cached[2]), dict(cached[3])
        else:
            self._results, self._traces, self._clearance = {}, {}, {}
        n = len(draft)
        if self._selected is not None and self._selected >= n:
            self._selected = n - 1 if n else None
        if self._selected is None and n:
            self._selected = 0
        if cached is None or not all(m in cached[1] for m in self.methods):
            self._planner.submit((v, draft))
        self._changed.notify_all()
        if self._view is not None:
            self._view.shot_changed()
            self._view.plans_changed()
        self._request_preview()
        return v

    def _kf(self, i, action: str) -> tuple[int, Keyframe]:
        d = self.draft
        if i is None:
            i = self.selected
            if i is None:
                raise EditorError(f"{action}: no keyframe is selected and none was given")
        k = d.index(i, action)
        return k, d.keyframes[k]

    def select(self, i: int | None) -> None:
        """Select keyframe ``i`` (None: none); the preview shows its camera."""
        with self._lock:
            self._selected = None if i is None else self.draft.index(i, "select")
            self._preview = {**self._preview, "mode": "keyframe"}
            if self._view is not None:
                self._view.shot_changed()
            self._request_preview()

    def add_keyframe(self, north_m: float, east_m: float, up_m: float | None = None, *, yaw_deg: float | None = None,
                     pitch_deg: float | None = None, index: int | None = None, target: Target | None = None,
                     edit_id=None) -> int:
        """Add a keyframe at (``north_m``, ``east_m``) m, at ``index`` (default: the end);
        unset altitude and target come from the nearest keyframe and the camera is aimed at
        that target. Selects it and returns its index."""
        with self._lock:
            d = self.draft
            kf = keyframe_at(d, north_m, east_m, up_m, yaw_deg, pitch_deg, target, self.scene.ground_height)
            new = d.insert(kf, index)
            self._selected = len(d) if index is None else int(index)
            self._commit(new, edit_id)
            return self._selected

    def delete(self, i: int | None = None, *, edit_id=None) -> None:
        """Delete keyframe ``i`` (default: the selected one)."""
        with self._lock:
            k, _ = self._kf(i, "delete")
            self._commit(self.draft.delete(k), edit_id)

    def reorder(self, i: int, new_index: int, *, edit_id=None) -> None:
        """Move keyframe ``i`` to position ``new_index`` in the sequence; it stays selected."""
        with self._lock:
            k, _ = self._kf(i, "reorder")
            new = self.draft.reorder(k, new_index)
            self._selected = int(new_index)
            self._commit(new, edit_id)

    def move(self, i: int | None = None, *, north_m: float | None = None, east_m: float | None = None,
             up_m: float | None = None, edit_id=None) -> None:
        """Move keyframe ``i`` (default: selected) to the given coordinates (m; None keeps one)."""
        with self._lock:
            k, kf = self._kf(i, "move")
            pos = kf.position.copy()
            for axis, name, value in ((0, "north_m", north_m), (2, "east_m", east_m), (1, "up_m", up_m)):
                if value is not None:
                    if not (isinstance(value, (int, float, np.floating, np.integer)) and math.isfinite(float(value))):
                        raise EditorError(f"move: {name} must be a finite number of metres, got {value!r}")
                    pos[axis] = float(value)
            lim = self.draft.limits
            if pos[1] < lim.min_altitude:
                raise EditorError(f"move: keyframe {k} up_m {pos[1]:.2f} is below the vehicle's min_altitude {lim.min_altitude:g} m")
            new_kf = keep_aim(kf, pos, lim) if self.keep_aim else kf.replace(position=pos)
            self._commit(self.draft.replace_keyframe(k, new_kf, "move"), edit_id)

    def nudge(self, i: int | None = None, *, d_north_m: float = 0.0, d_east_m: float = 0.0, d_up_m: float = 0.0,
              edit_id=None) -> None:
        """Move keyframe ``i`` (default: selected) by the given offsets (m); the arrow keys."""
        with self._lock:
            k, kf = self._kf(i, "nudge")
            p = kf.position
            self.move(k, north_m=p[0] + d_north_m, east_m=p[2] + d_east_m, up_m=p[1] + d_up_m, edit_id=edit_id)

    def set_altitude(self, i: int | None = None, up_m: float | None = None, *, edit_id=None) -> None:
        """Keyframe ``i``'s altitude (m, world y)."""
        if up_m is None:
            raise EditorError("set_altitude: give up_m, the altitude in metres")
        self.move(i, up_m=up_m, edit_id=edit_id)

    def set_heading(self, i: int | None = None, *, yaw_deg: float | None = None, pitch_deg: float | None = None,
                    edit_id=None) -> None:
        """Keyframe ``i``'s camera heading (deg from north towards east) and pitch (deg, up +)."""
        with self._lock:
            k, kf = self._kf(i, "set_heading")
            changes = {}
            for name, value in (("yaw", yaw_deg), ("pitch", pitch_deg)):
                if value is not None:
                    if not (isinstance(value, (int, float, np.floating, np.integer)) and math.isfinite(float(value))):
                        raise EditorError(f"set_heading: {name}_deg must be a finite number of degrees, got {value!r}")
                    changes[name] = math.radians(float(value))
            self._commit(self.draft.replace_keyframe(k, kf.replace(**changes), "set_heading"), edit_id)

    def set_target(self, i: int | None = None, target: Target | None = None, *, edit_id=None) -> None:
        """Give keyframe ``i`` the ``target`` cylinder (None removes it)."""
        if target is not None and not isinstance(target, Target):
            raise EditorError(f"set_target: target must be a studykit Target or None, got {type(target).__name__}")
        with self._lock:
            k, kf = self._kf(i, "set_target")
            self._commit(self.draft.replace_keyframe(k, kf.replace(target=target), "set_target"), edit_id)

    def identify_target(self, i: int | None, box, *, edit_id=None, **identify_options) -> Target:
        """Run target identification for keyframe ``i`` with the screen ``box`` ``(u0, v0,
        u1, v1)`` drawn on its preview; sets and returns the target. The other keyframes'
        boxes (theirs, their target's projection, or the centre box) join the ray cast, as
        in the paper, but only keyframe ``i`` changes."""
        from .. import identify
        from ..render import projected_target_box

        with self._lock:
            k, kf = self._kf(i, "identify_target")
            d = self.draft
        try:
            box = identify.check_box(box, f"identify_target: keyframe {k} box")
        except StudykitError as exc:
            raise EditorError(str(exc)) from None
        kfs = list(d.keyframes)
        if len(kfs) < 2:
            # a Shot needs two keyframes: the one keyframe twice, 1 cm apart
            kfs.append(kf.replace(position=kf.position + np.array([0.01, 0.0, 0.0])))
        boxes = []
        for j, other in enumerate(kfs):
            b = None
            if j == k:
                b = box
            elif other.target_box is not None:
                b = other.target_box
            elif other.target is not None:
                p = projected_target_box(other.target, other.position, other.yaw, other.pitch, d.fov_y, d.aspect)
                if p is not None:
                    c = tuple(float(np.clip(x, -1.0, 1.0)) for x in p)
                    b = c if c[0] < c[2] and c[1] < c[3] else None
            boxes.append(b if b is not None else identify.center_box())
        shot = Shot(keyframes=tuple(kfs), **d.template)
        opts = {"max_rays": 6000, "on_missing": "warn", **identify_options}
        result, error, log = capture(identify.identify, shot, self.scene, boxes, **opts)
        mine = [str(w.message) for w in log if f"keyframe {k}:" in str(w.message)]
        if error is not None:
            raise EditorError(f"identify_target: keyframe {k}: {error}")
        target = result.shot.keyframes[k].target
        if target is None:
            raise EditorError(f"identify_target: keyframe {k}: no target found in box {box}: " + "; ".join(mine))
        with self._lock:
            k2, kf2 = self._kf(k, "identify_target")
            self._commit(self.draft.replace_keyframe(k2, kf2.replace(target=target, target_box=box), "identify_target"),
                         edit_id)
        return target

    def undo(self) -> bool:
        """Step back one edit; False when there is nothing to undo."""
        with self._lock:
            if self._at == 0:
                return False
            self._at -= 1
            self._switched(None)
            return True

    def redo(self) -> bool:
        """Re-apply the edit last undone; False when there is none."""
        with self._lock:
            if self._at >= len(self._history) - 1:
                return False
            self._at += 1
            self._switched(None)
            return True

    # ------------------------------------------------------------------ widget
    @property
    def map(self) -> _views.MapView:
        """The top-down map under the editor (rendered once)."""
        with self._lock:
            if self._map is None:
                self._map = _views.MapView.of(self.scene, self.shot, *self._map_args)
            return self._map

    @property
    def widget(self):
        """The Jupyter widget (anywidget), built on first use."""
        with self._lock:
            if self._view is None:
                from ._widget import EditorView

                self._view = EditorView(self)
                self._request_preview()
            return self._view.widget

    def _repr_mimebundle_(self, **kwargs):
        return self.widget._repr_mimebundle_(**kwargs)

    def close(self, timeout: float = 10.0) -> None:
        """Stop the background threads, waiting up to ``timeout`` s for a running solve (the
        editor cannot plan afterwards)."""
        for w in (self._planner, self._previewer, self._tracer):
            w.close()
        for w in (self._planner, self._previewer, self._tracer):
            w.join(timeout)
        _LIVE.discard(self)
        if self._view is not None:
            self._view.widget.close()

    def __repr__(self) -> str:
        return f"ShotEditor({len(self.keyframes)} keyframes, version {self.version}, methods {self.methods})"
