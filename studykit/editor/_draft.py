"""The shot being edited, as an immutable draft, and every edit as a pure function on it.

A :class:`Draft` is the keyframes plus the fields of the :class:`~studykit.shot.Shot` they
will become. It may hold fewer than two keyframes (a shot designed from nothing starts
empty), so it is not a Shot itself; :attr:`Draft.shot` is the Shot once there are two. Each
edit returns a new draft that has been validated the way the Shot validates (gimbal pitch
range, distinct consecutive positions), so that a rejected edit leaves the editor unchanged
and says why. Positions are metres in the world frame (x north, y up, z east); the editor's
public API speaks ``north_m`` / ``east_m`` / ``up_m`` and degrees.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from .. import geometry
from ..errors import EditorError, ShotError
from ..model import VehicleLimits
from ..shot import Keyframe, Shot, Target

__all__ = ["Draft", "aimed", "keep_aim", "keyframe_at"]

# A keyframe added without a target looks this far down (deg): the usual oblique aerial view.
_DEFAULT_PITCH_DEG = -15.0
# A first keyframe, with nothing to copy its altitude from, flies this high above the ground.
_DEFAULT_HEIGHT_M = 40.0


@dataclasses.dataclass(frozen=True, eq=False)
class Draft:
    """``keyframes`` and the other :class:`~studykit.shot.Shot` fields (``template``: scene,
    fov_y, resolution, limits, participant, shot_id, origin, metadata)."""

    keyframes: tuple[Keyframe, ...]
    template: Mapping[str, Any]

    @classmethod
    def of(cls, shot: Shot | None, scene_name: str = "none", shot_id: str = "editor") -> "Draft":
        if shot is None:
            return cls((), {"scene": scene_name, "shot_id": shot_id})
        if not isinstance(shot, Shot):
            raise EditorError(f"ShotEditor: shot must be a studykit Shot or None, got {type(shot).__name__}")
        d = {f.name: getattr(shot, f.name) for f in dataclasses.fields(Shot) if f.name != "keyframes"}
        return cls(tuple(shot.keyframes), d)

    @property
    def limits(self) -> VehicleLimits:
        return self.template.get("limits") or VehicleLimits()

    @property
    def fov_y(self) -> float:
        return float(self.template.get("fov_y", math.radians(50.0)))

    @property
    def resolution(self) -> tuple[int, int]:
        return tuple(self.template.get("resolution", (1280, 720)))

    @property
    def aspect(self) -> float:
        w, h = self.resolution
        return w / h

    @property
    def shot(self) -> Shot | None:
        """The Shot of these keyframes; None with fewer than two."""
        if len(self.keyframes) < 2:
            return None
        return Shot(keyframes=self.keyframes, **self.template)

    def __len__(self) -> int:
        return len(self.keyframes)

    # ------------------------------------------------------------------ validation
    def _checked(self, keyframes, action: str) -> "Draft":
        new = Draft(tuple(keyframes), self.template)
        lim = self.limits
        for i, kf in enumerate(new.keyframes):
            if not lim.gimbal_pitch_min - 1e-9 <= kf.pitch <= lim.gimbal_pitch_max + 1e-9:
                raise EditorError(
                    f"{action}: keyframe {i} pitch {kf.pitch_deg:.1f}° is outside the gimbal range "
                    f"[{math.degrees(lim.gimbal_pitch_min):.0f}°, {math.degrees(lim.gimbal_pitch_max):.0f}°]"
                )
        try:
            new.shot  # noqa: B018 - builds the Shot only to run its checks
        except ShotError as exc:
            raise EditorError(f"{action}: {exc}") from None
        return new

    def index(self, i, action: str) -> int:
        """``i`` as a keyframe index (negative counts from the end), or an EditorError."""
        n = len(self.keyframes)
        try:
            k = int(i)
        except (TypeError, ValueError):
            raise EditorError(f"{action}: keyframe index must be an integer, got {i!r}") from None
        if k != i or not -n <= k < n:
            raise EditorError(f"{action}: keyframe index {i!r} is out of range (the shot has {n} keyframes)")
        return k % n

    # ------------------------------------------------------------------ edits
    def replace_keyframe(self, i: int, kf: Keyframe, action: str) -> "Draft":
        kfs = list(self.keyframes)
        kfs[self.index(i, action)] = kf
        return self._checked(kfs, action)

    def insert(self, kf: Keyframe, index: int | None, action: str = "add_keyframe") -> "Draft":
        kfs = list(self.keyframes)
        n = len(kfs)
        at = n if index is None else int(index)
        if not 0 <= at <= n:
            raise EditorError(f"{action}: index must be in 0..{n} (where the new keyframe goes), got {index!r}")
        kfs.insert(at, kf)
        return self._checked(kfs, action)

    def delete(self, i, action: str = "delete") -> "Draft":
        k = self.index(i, action)
        kfs = list(self.keyframes)
        del kfs[k]
        return self._checked(kfs, action)

    def reorder(self, i, j, action: str = "reorder") -> "Draft":
        k = self.index(i, action)
        n = len(self.keyframes)
        try:
            to = int(j)
        except (TypeError, ValueError):
            raise EditorError(f"{action}: new index must be an integer, got {j!r}") from None
        if not 0 <= to < n:
            raise EditorError(f"{action}: new index must be in 0..{n - 1}, got {j!r}")
        kfs = list(self.keyframes)
        kfs.insert(to, kfs.pop(k))
        return self._checked(kfs, action)


def _bearing_elevation(frm: np.ndarray, to: np.ndarray) -> tuple[float, float]:
    yaw, pitch = geometry.yaw_pitch_from_direction(np.asarray(to, float) - np.asarray(frm, float))
    return float(yaw), float(pitch)


def _clip_pitch(pitch: float, limits: VehicleLimits) -> float:
    return float(np.clip(pitch, limits.gimbal_pitch_min, limits.gimbal_pitch_max))


def aimed(position, target: Target, limits: VehicleLimits) -> tuple[float, float]:
    """Yaw and pitch (rad) that point a camera at ``position`` at the target's centre
    (pitch clipped to the gimbal range)."""
    yaw, pitch = _bearing_elevation(position, target.center)
    return yaw, _clip_pitch(pitch, limits)


def keep_aim(kf: Keyframe, new_position, limits: VehicleLimits) -> Keyframe:
    """``kf`` moved to ``new_position``; with a target, its heading and pitch turn with the
    bearing and elevation of the target, so the target stays where it was in the keyframe's
    picture (to first order) instead of leaving it after a long drag."""
    new_position = np.asarray(new_position, float)
    if kf.target is None:
        return kf.replace(position=new_position)
    yaw0, pitch0 = _bearing_elevation(kf.position, kf.target.center)
    yaw1, pitch1 = _bearing_elevation(new_position, kf.target.center)
    yaw = float(geometry.wrap_angle(kf.yaw + float(geometry.wrap_angle(yaw1 - yaw0))))
    pitch = _clip_pitch(kf.pitch + (pitch1 - pitch0), limits)
    return kf.replace(position=new_position, yaw=yaw, pitch=pitch)


def keyframe_at(draft: Draft, north_m: float, east_m: float, up_m: float | None, yaw_deg: float | None,
                pitch_deg: float | None, target: Target | None, ground_height=None) -> Keyframe:
    """A new keyframe at (north, east). Unset fields come from the nearest keyframe: its
    altitude and its target; the camera is then aimed at that target. Without any keyframe
    it flies ``_DEFAULT_HEIGHT_M`` above ``ground_height(north, east)`` (or 0) looking north."""
    for name, v in (("north_m", north_m), ("east_m", east_m), ("up_m", up_m), ("yaw_deg", yaw_deg), ("pitch_deg", pitch_deg)):
        if v is not None and not (isinstance(v, (int, float, np.floating, np.integer)) and math.isfinite(float(v))):
            raise EditorError(f"add_keyframe: {name} must be a finite number, got {v!r}")
    near = None
    if draft.keyframes:
        d = [math.hypot(kf.position[0] - north_m, kf.position[2] - east_m) for kf in draft.keyframes]
        near = draft.keyframes[int(np.argmin(d))]
    if up_m is None:
        if near is not None:
            up_m = float(near.position[1])
        else:
            ground = float(ground_height(north_m, east_m)) if ground_height is not None else 0.0
            up_m = (ground if math.isfinite(ground) else 0.0) + _DEFAULT_HEIGHT_M
    if target is None and near is not None:
        target = near.target
    pos = np.array([float(north_m), float(up_m), float(east_m)])
    yaw, pitch = (0.0, math.radians(_DEFAULT_PITCH_DEG))
    if target is not None:
        yaw, pitch = aimed(pos, target, draft.limits)
    elif near is not None:
        yaw, pitch = near.yaw, near.pitch
    if yaw_deg is not None:
        yaw = math.radians(float(yaw_deg))
    if pitch_deg is not None:
        pitch = math.radians(float(pitch_deg))
    return Keyframe(pos, yaw, pitch, target=target)
