"""Pinhole cameras and single frames."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from .. import geometry
from ..errors import RenderError
from ..scene import Scene
from . import _kernels
from ._shade import Look, _scratch, trace

__all__ = ["Camera", "FrameInfo", "render_frame", "render_ids", "render_camera", "ADAPTIVE_OFFSETS"]

Overlay = Callable[[np.ndarray, "FrameInfo"], None]


@dataclasses.dataclass(frozen=True, eq=False)
class Camera:
    """A zero-roll pinhole camera: ``position`` (3,) m, heading ``yaw`` and ``pitch`` rad,
    vertical field of view ``fov_y`` rad, ``resolution`` (width, height) pixels."""

    position: np.ndarray
    yaw: float
    pitch: float
    fov_y: float = math.radians(50.0)
    resolution: tuple[int, int] = (1280, 720)

    def __post_init__(self) -> None:
        pos = np.asarray(self.position, dtype=float)
        if pos.shape != (3,) or not np.all(np.isfinite(pos)):
            raise RenderError(f"Camera.position must be 3 finite numbers (m), got {self.position!r}")
        object.__setattr__(self, "position", pos)
        for name in ("yaw", "pitch", "fov_y"):
            v = float(getattr(self, name))
            if not math.isfinite(v):
                raise RenderError(f"Camera.{name} must be finite (rad), got {v}")
            object.__setattr__(self, name, v)
        if not 0.0 < self.fov_y < math.pi:
            raise RenderError(f"Camera.fov_y must be in (0, pi) rad, got {self.fov_y}")
        try:
            w, h = (int(x) for x in self.resolution)
        except (TypeError, ValueError):
            raise RenderError(f"Camera.resolution must be (width, height), got {self.resolution!r}") from None
        if w < 2 or h < 2:
            raise RenderError(f"Camera.resolution must be at least (2, 2) pixels, got {(w, h)}")
        object.__setattr__(self, "resolution", (w, h))

    @property
    def width(self) -> int:
        return self.resolution[0]

    @property
    def height(self) -> int:
        return self.resolution[1]

    @property
    def aspect(self) -> float:
        return self.width / self.height

    @classmethod
    def from_keyframe(cls, keyframe, fov_y: float, resolution=(1280, 720)) -> "Camera":
        return cls(keyframe.position, keyframe.yaw, keyframe.pitch, fov_y, resolution)

    def directions(self, supersample: int = 1) -> np.ndarray:
        """Unit world ray directions (h*s * w*s, 3) float32, row-major from the top-left."""
        return self.ray_buffer(supersample)[:, 3:]

    def ray_buffer(self, supersample: int = 1) -> np.ndarray:
        """(h*s * w*s, 6) float32 rays ``[origin, unit direction]`` through the pixels (and
        ``s`` x ``s`` sub-pixel centres), row-major from the top-left."""
        rays = np.empty((self.width * supersample * self.height * supersample, 6), np.float32)
        self._fill_rays(supersample, rays, fill_origin=True)
        return rays

    def rays_and_directions(self, supersample: int = 1):
        """:meth:`ray_buffer` and its three direction columns as contiguous arrays."""
        rays = np.empty((self.width * supersample * self.height * supersample, 6), np.float32)
        self._fill_rays(supersample, rays, fill_origin=True)
        return rays, tuple(np.ascontiguousarray(rays[:, 3 + k]) for k in range(3))

    def axes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World unit vectors (3,) of the camera's forward, up and right axes."""
        return (geometry.forward(self.yaw, self.pitch), geometry.up(self.yaw, self.pitch),
                geometry.right(self.yaw, self.pitch))

    def _fill_rays(self, supersample: int, rays: np.ndarray, fill_origin: bool) -> None:
        """Write the rays into ``rays`` (N, 6) in one compiled pass; ``fill_origin`` False
        keeps origin columns that already hold the position."""
        w, h = self.width * supersample, self.height * supersample
        f, up, right = self.axes()
        ty = math.tan(self.fov_y / 2.0)
        _kernels.camera_rays(w, h, self.position, f, up, right, (w / h) * ty, ty, fill_origin, rays)

    def _scratch_rays(self, supersample: int):
        """:meth:`ray_buffer` in this thread's buffer reused from frame to frame (the
        renderer's own use: the array is overwritten by the next frame)."""
        n = self.width * supersample * self.height * supersample
        rays, fresh = _scratch("camera_rays", (n, 6), tag=tuple(self.position.tolist()))
        self._fill_rays(supersample, rays, fill_origin=fresh)
        return rays

    def project(self, points) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Screen ``(u, v, depth)`` of world points (..., 3)."""
        return geometry.project_world(points, self.position, self.yaw, self.pitch, self.fov_y, self.aspect)


@dataclasses.dataclass(frozen=True, eq=False)
class FrameInfo:
    """What an overlay knows about the frame it draws on."""

    camera: Camera
    index: int = 0
    time: float | None = None
    theta: float | None = None
    trajectory: Any = None
    shot: Any = None
    extras: dict = dataclasses.field(default_factory=dict)


#: ``antialias="adaptive"``: sub-pixel offsets (x right, y down, pixels) of the rotated-grid
#: pattern cast on edge pixels; with the centre sample each edge pixel averages 5 rays
ADAPTIVE_OFFSETS = np.array([[-0.375, -0.125], [0.125, -0.375], [0.375, 0.125], [-0.125, 0.375]], np.float32)
#: ``antialias="adaptive"``: an edge is supersampled only where its two sides' colours differ
#: by more than this on a gamma-2 scale (about 8 of 255 sRGB codes) in some channel
ADAPTIVE_CONTRAST = 0.03


def _antialias_mode(antialias) -> int:
    """0 for adaptive, else the rays per pixel side."""
    if isinstance(antialias, str):
        if antialias == "adaptive":
            return 0
        raise RenderError(f"antialias must be an integer 1..4 (rays per pixel side) or 'adaptive', got {antialias!r}")
    try:
        k = int(antialias)
    except (TypeError, ValueError):
        k = -1
    if k != antialias or k < 1 or k > 4:
        raise RenderError(f"antialias must be an integer 1..4 (rays per pixel side) or 'adaptive', got {antialias!r}")
    return k


def render_camera(
    scene: Scene,
    camera: Camera,
    *,
    shadows: bool = True,
    antialias: int | str = 1,
    look: Look | None = None,
    haze: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """Image (h, w, 3) uint8 and object-id buffer (h, w) int32 (-1 sky) of one camera.

    ``antialias``: 1 casts one ray per pixel; k = 2..4 casts k x k rays per pixel and
    averages them in linear light (the id buffer keeps the ray nearest the pixel centre's
    upper left); ``"adaptive"`` casts one ray per pixel, finds the pixels on an edge (object,
    surface orientation, shadow or depth changes to a neighbour, :func:`_kernels.find_edges`)
    and casts 4 more rays there on a rotated grid (:data:`ADAPTIVE_OFFSETS`) — about the
    quality of 2 x 2 on edges for a fraction of the rays; ids stay those of the centres.
    """
    k = _antialias_mode(antialias)
    look = look or Look()
    w, h = camera.width, camera.height
    if k == 1:
        rays = camera._scratch_rays(1)
        tr = trace(scene, rays, look, shadows, camera.fov_y / h, haze, width=w)
        return tr.rgb.reshape(h, w, 3), tr.ids.reshape(h, w)
    if k > 1:
        rays = camera._scratch_rays(k)
        tr = trace(scene, rays, look, shadows, camera.fov_y / (h * k), haze, linear=True, width=w * k)
        lin = tr.linear.reshape(h, k, w, k, 3).mean(axis=(1, 3), dtype=np.float32).reshape(-1, 3)
        out = np.empty((h * w, 3), np.uint8)
        _kernels.encode(np.ascontiguousarray(lin), out)
        return out.reshape(h, w, 3), tr.ids.reshape(h, k, w, k)[:, k // 2, :, k // 2]
    rays = camera._scratch_rays(1)
    pixel_angle = camera.fov_y / h
    tr = trace(scene, rays, look, shadows, pixel_angle, haze, linear=True, width=w)
    pixels = np.empty(h * w, np.int64)
    m = _kernels.find_edges(h, w, tr.ids, tr.prim, tr.t, tr.normals, tr.lit, tr.linear, ADAPTIVE_CONTRAST, pixels)
    if m:
        pixels = pixels[:m]
        sub = np.empty((m * len(ADAPTIVE_OFFSETS), 6), np.float32)
        f, up, right = camera.axes()
        ty = math.tan(camera.fov_y / 2.0)
        _kernels.subsample_rays(pixels, w, h, ADAPTIVE_OFFSETS, camera.position, f, up, right, camera.aspect * ty,
                                ty, sub)
        extra = trace(scene, sub, look, shadows, pixel_angle, haze, linear=True, scratch="_aa",
                      centres=(tr, pixels, len(ADAPTIVE_OFFSETS), w))
        _kernels.resolve_samples(tr.linear, pixels, extra.linear)
    out = np.empty((h * w, 3), np.uint8)
    _kernels.encode(tr.linear, out)
    return out.reshape(h, w, 3), tr.ids.reshape(h, w)


def render_frame(
    scene: Scene,
    position,
    yaw: float,
    pitch: float,
    fov_y: float = math.radians(50.0),
    resolution: tuple[int, int] = (1280, 720),
    *,
    shadows: bool = True,
    antialias: int | str = 1,
    overlays: Sequence[Overlay] = (),
    look: Look | None = None,
    return_ids: bool = False,
    info: FrameInfo | None = None,
):
    """Render one frame: (h, w, 3) uint8 RGB; with ``return_ids`` also the (h, w) int32
    object ids (-1 sky). ``overlays`` are drawn in order on the finished image."""
    cam = Camera(position, yaw, pitch, fov_y, resolution)
    img, ids = render_camera(scene, cam, shadows=shadows, antialias=antialias, look=look)
    if overlays:
        frame_info = info if info is not None else FrameInfo(camera=cam)
        if frame_info.camera is not cam:
            frame_info = dataclasses.replace(frame_info, camera=cam)
        for overlay in overlays:
            overlay(img, frame_info)
    return (img, ids) if return_ids else img


def render_ids(scene: Scene, position, yaw: float, pitch: float, fov_y: float, resolution=(160, 90)) -> np.ndarray:
    """Object id of the first hit through each pixel centre (h, w) int32, -1 for sky."""
    cam = Camera(position, yaw, pitch, fov_y, resolution)
    rays = cam.ray_buffer(1)
    prim = scene.cast_raw(rays)["primitive_ids"]
    hit = prim != np.uint32(4294967295)
    ids = np.full(len(rays), -1, np.int32)
    ids[hit] = scene.triangle_object[prim[hit].astype(np.int64)]
    return ids.reshape(cam.height, cam.width)
