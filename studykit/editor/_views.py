"""What the editor shows, computed in Python: the top-down map, camera previews and traces.

- :class:`MapView` — ``render_top_down`` of the scene with the world <-> map-pixel transform
  (east to the right, north up);
- :func:`preview_frame` — a 320 × 180 frame of a keyframe or of a trajectory at time t, with
  the thirds grid and the projected target box;
- :func:`traces` — framing error (deg) and target visibility over time, for the panel under
  the map (:mod:`studykit.metrics` at a low frame rate: a trace, not a result table).
"""

from __future__ import annotations

import base64
import dataclasses
import math

import numpy as np

from ..errors import EditorError
from ..shot import Shot, Trajectory

__all__ = ["MapView", "PreviewPose", "data_url", "preview_frame", "trajectory_pose", "traces", "path_points"]

# Traces are sampled at this rate: enough to see where framing goes wrong, cheap to recompute
# after every edit (a 20 s shot is 200 samples).
_TRACE_FPS = 10.0
# Map margin around the shot's keyframes and targets, and the smallest map side (m); without
# a shot the map shows the scene's built-up extent (or its bounds).
_MAP_MARGIN_M = 100.0
_MAP_MIN_SPAN_M = 300.0


def data_url(image: np.ndarray, fmt: str = "png", quality: int = 85) -> str:
    """An (H, W, 3) uint8 RGB image as a ``data:`` URL (``png`` or ``jpeg``)."""
    import cv2

    img = np.asarray(image)
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise EditorError(f"data_url: image must be an (H, W, 3) uint8 array, got {img.dtype} {img.shape}")
    bgr = np.ascontiguousarray(img[:, :, ::-1])
    if fmt == "png":
        ok, buf = cv2.imencode(".png", bgr, [cv2.IMWRITE_PNG_COMPRESSION, 3])
        mime = "image/png"
    elif fmt == "jpeg":
        ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
        mime = "image/jpeg"
    else:
        raise EditorError(f"data_url: fmt must be 'png' or 'jpeg', got {fmt!r}")
    if not ok:
        raise EditorError(f"data_url: OpenCV could not encode a {img.shape} image as {fmt}")
    return f"data:{mime};base64," + base64.b64encode(buf.tobytes()).decode("ascii")


@dataclasses.dataclass(frozen=True, eq=False)
class MapView:
    """The map image (h, w, 3) and its ``extent`` ``(east_min, east_max, north_min, north_max)`` m."""

    image: np.ndarray
    extent: tuple[float, float, float, float]

    @classmethod
    def of(cls, scene, shot: Shot | None, width_px: int = 640, extent=None) -> "MapView":
        from ..render import render_top_down

        if extent is None and shot is not None:
            # the shot's neighbourhood, square: finer to drag in than a whole city
            p = shot.positions
            pts = np.concatenate([p, np.array([kf.target.center for kf in shot.keyframes if kf.target is not None]).reshape(-1, 3)])
            e0, e1 = pts[:, 2].min() - _MAP_MARGIN_M, pts[:, 2].max() + _MAP_MARGIN_M
            n0, n1 = pts[:, 0].min() - _MAP_MARGIN_M, pts[:, 0].max() + _MAP_MARGIN_M
            span = max(e1 - e0, n1 - n0, _MAP_MIN_SPAN_M)
            ec, nc = (e0 + e1) / 2, (n0 + n1) / 2
            extent = (ec - span / 2, ec + span / 2, nc - span / 2, nc + span / 2)
        img, ext = render_top_down(scene, extent, width_px)
        return cls(img, tuple(float(x) for x in ext))

    @property
    def size(self) -> tuple[int, int]:
        """(width, height) pixels."""
        return int(self.image.shape[1]), int(self.image.shape[0])

    def to_pixel(self, north_m, east_m) -> tuple[np.ndarray, np.ndarray]:
        """Map pixel ``(x, y)`` (x right, y down, continuous) of world points."""
        e0, e1, n0, n1 = self.extent
        w, h = self.size
        x = (np.asarray(east_m, float) - e0) / (e1 - e0) * w
        y = (n1 - np.asarray(north_m, float)) / (n1 - n0) * h
        return x, y

    def to_world(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """``(north_m, east_m)`` of map pixels (inverse of :meth:`to_pixel`)."""
        e0, e1, n0, n1 = self.extent
        w, h = self.size
        east = e0 + np.asarray(x, float) / w * (e1 - e0)
        north = n1 - np.asarray(y, float) / h * (n1 - n0)
        return north, east


@dataclasses.dataclass(frozen=True)
class PreviewPose:
    """A preview camera: ``position`` (3,) m, ``yaw``/``pitch`` rad; ``t_s`` and ``theta_m``
    when it is a trajectory's pose, ``keyframe`` when it is a keyframe's."""

    position: tuple[float, float, float]
    yaw: float
    pitch: float
    t_s: float | None = None
    theta_m: float | None = None
    keyframe: int | None = None
    method: str | None = None


def trajectory_pose(traj: Trajectory, t_s: float) -> PreviewPose:
    """The camera of ``traj`` at time ``t_s`` (clamped into the trajectory)."""
    t = float(np.clip(t_s, traj.t[0], traj.t[-1]))
    smp = traj.sample([t])
    return PreviewPose(tuple(float(x) for x in smp.position[0]), float(smp.camera_yaw[0]), float(smp.camera_pitch[0]),
                       t_s=t, theta_m=float(smp.theta[0]), method=traj.method)


def preview_frame(scene, pose: PreviewPose, shot: Shot | None, target, fov_y: float,
                  resolution=(320, 180), trajectory: Trajectory | None = None) -> np.ndarray:
    """The preview image (h, w, 3) uint8 of ``pose`` with the thirds grid and the projected
    box of ``target`` (a Target; None on a trajectory pose: the target of the keyframe
    nearest in progress)."""
    from ..render import Camera, FrameInfo, render_frame, target_box, thirds_grid

    cam = Camera(np.array(pose.position), pose.yaw, pose.pitch, fov_y, resolution)
    info = FrameInfo(camera=cam, time=pose.t_s, theta=pose.theta_m, trajectory=trajectory, shot=shot)
    return render_frame(scene, cam.position, cam.yaw, cam.pitch, fov_y, resolution,
                        overlays=(thirds_grid(), target_box(target)), info=info)


def path_points(traj: Trajectory) -> dict:
    """The planned path for the map and the side view: east, north, up (m) and t (s) per stage."""
    p = traj.position
    return {"east": p[:, 2].tolist(), "north": p[:, 0].tolist(), "up": p[:, 1].tolist(), "t": traj.t.tolist()}


def _box_inside_share(box) -> float:
    """Share of a screen box ``(u0, v0, u1, v1)`` inside the image [-1, 1]² (0 for None)."""
    if box is None:
        return 0.0
    u0, v0, u1, v1 = box
    area = (u1 - u0) * (v1 - v0)
    if area <= 0:
        return 0.0
    iu = max(0.0, min(u1, 1.0) - max(u0, -1.0))
    iv = max(0.0, min(v1, 1.0) - max(v0, -1.0))
    return float(iu * iv / area)


def traces(traj: Trajectory) -> dict:
    """``t`` (s), ``up`` (m), ``framing_deg`` (angle to the composition's desired direction,
    :func:`studykit.metrics.framing_error`) and ``visible`` (share of the projected box of the
    target of the keyframe nearest in progress that lies inside the image — the box the
    preview draws; 1 = the whole target in frame) at 10 fps. Without targets only ``t`` and
    ``up``. The metrics' own visibility samples the cylinder's surface frame by frame, which
    is too slow to redo after every edit."""
    from .. import metrics
    from ..render import projected_target_box

    shot = traj.shot
    smp = traj.resample(_TRACE_FPS)
    out = {"t": smp.t.tolist(), "up": smp.position[:, 1].tolist(), "framing_deg": None, "visible": None}
    if shot is not None and shot.has_targets:
        fe = metrics.framing_error(traj, fps=_TRACE_FPS)
        out["framing_deg"] = [None if not math.isfinite(x) else float(x) for x in fe.angle_deg]
        chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(shot.positions, axis=0), axis=1))])
        knots = chord / max(chord[-1], 1e-9)
        share = smp.theta / max(float(traj.theta[-1]), 1e-9)
        nearest = np.argmin(np.abs(share[:, None] - knots[None, :]), axis=1)
        vis = []
        for k in range(len(smp.t)):
            tgt = shot.keyframes[int(nearest[k])].target
            box = projected_target_box(tgt, smp.position[k], float(smp.camera_yaw[k]), float(smp.camera_pitch[k]),
                                       shot.fov_y, shot.aspect)
            vis.append(_box_inside_share(box))
        out["visible"] = vis
    return out
