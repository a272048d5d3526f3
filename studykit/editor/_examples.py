"""A starting shot to edit: keyframes on an arc around one of the scene's landmarks."""

from __future__ import annotations

import math

import numpy as np

from .. import geometry
from ..errors import EditorError
from ..shot import Keyframe, Shot

__all__ = ["example_shot"]


def example_shot(scene, landmark: str | None = None, n_keyframes: int = 3, distance_m: float = 150.0,
                 height_m: float = 50.0, arc_deg: float = 90.0, shot_id: str = "editor-example") -> Shot:
    """``n_keyframes`` keyframes on an arc of ``arc_deg`` at ``distance_m`` from ``landmark``
    (default: the scene's first landmark that is not terrain), ``height_m`` above its centre, each aimed at it and
    given it as target — what a user would start a shot from."""
    if not 2 <= int(n_keyframes) <= 12:
        raise EditorError(f"example_shot: n_keyframes must be 2..12, got {n_keyframes!r}")
    if landmark is None:
        from ..scene import TERRAIN_KINDS

        ids = [i for i in scene.landmarks() if scene.object(i).kind not in TERRAIN_KINDS]
        if not ids:
            raise EditorError(f"example_shot: scene {scene.name!r} has no landmarks; pass landmark= (an object name)")
        obj = scene.object(ids[0])
    else:
        obj = scene.object_by_name(landmark)
    target = scene.bounding_cylinder(obj.id)
    kfs = []
    for b_deg in np.linspace(-135.0 - arc_deg / 2, -135.0 + arc_deg / 2, int(n_keyframes)):
        b = math.radians(float(b_deg))
        pos = target.center + np.array([distance_m * math.cos(b), height_m, distance_m * math.sin(b)])
        yaw, pitch = geometry.yaw_pitch_from_direction(target.center - pos)
        kfs.append(Keyframe(pos, float(yaw), float(pitch), target=target))
    return Shot(keyframes=tuple(kfs), scene=scene.name, shot_id=shot_id)
