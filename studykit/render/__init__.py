"""A CPU ray-casting renderer for scenes and trajectories (no GPU, display or OpenGL).

- :func:`render_frame` / :class:`Camera` — one frame (sun with shadow rays, sky gradient,
  haze, facades with window rows), optionally with the object-id buffer;
- :func:`render_video` — a trajectory as an H.264 MP4, frames rendered in worker processes
  (``workers=``, default the machine's cores) and streamed in order; ``antialias="adaptive"``
  supersamples edges only; :func:`close_workers` stops the kept worker pool;
- :func:`side_by_side` — two clips next to each other (the survey's comparison);
- overlays: :func:`thirds_grid`, :func:`target_box`, :func:`intended_cross`,
  :func:`method_label`; :func:`projected_target_box`;
- :func:`render_keyframes` (PNGs), :func:`frame_strip` and :func:`top_down_map` figures.
"""

from __future__ import annotations

from ._camera import ADAPTIVE_OFFSETS, Camera, FrameInfo, render_camera, render_frame, render_ids
from ._figures import (
    METHOD_COLOURS,
    METHOD_MARKERS,
    frame_strip,
    method_colour,
    render_keyframes,
    render_top_down,
    save_figure,
    top_down_map,
)
from ._parallel import close_workers, default_workers
from ._paths import linear_trajectory
from ._overlays import (
    current_keyframe,
    cylinder_box_points,
    intended_cross,
    method_label,
    projected_target_box,
    target_box,
    thirds_grid,
)
from ._shade import Look
from ._video import iter_frames, read_video_frames, render_video, save_png, side_by_side

__all__ = [
    "METHOD_COLOURS",
    "METHOD_MARKERS",
    "method_colour",
    "Camera",
    "FrameInfo",
    "Look",
    "render_frame",
    "render_camera",
    "render_ids",
    "render_video",
    "close_workers",
    "default_workers",
    "ADAPTIVE_OFFSETS",
    "iter_frames",
    "read_video_frames",
    "side_by_side",
    "save_png",
    "render_keyframes",
    "save_figure",
    "frame_strip",
    "top_down_map",
    "render_top_down",
    "projected_target_box",
    "cylinder_box_points",
    "current_keyframe",
    "thirds_grid",
    "target_box",
    "intended_cross",
    "method_label",
    "linear_trajectory",
]
