"""Figures people look at: keyframe PNGs, frame strips (the paper's Figs. 6 and 7) and a
top-down map with trajectories (Fig. 6's bottom row). Matplotlib with the Agg backend."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .. import geometry
from ..errors import RenderError
from ..scene import Scene
from ._camera import Camera, FrameInfo, render_camera
from ._overlays import current_keyframe, projected_target_box
from ._shade import Look, shade_rays
from ._video import save_png

__all__ = ["METHOD_COLOURS", "METHOD_MARKERS", "method_colour", "render_keyframes", "frame_strip", "top_down_map",
           "render_top_down", "save_figure"]

#: One colour per planning method for every figure of studykit (matplotlib's tab10 colours).
#: ``studykit.analysis.plot`` keeps its own copy (the analysis imports nothing of the
#: planner or renderer); tests/notebooks/test_figures.py checks that the tables agree and
#: cover every method of the planner's registry.
METHOD_COLOURS = {"ours": "#2ca02c", "ours-cf": "#9467bd", "ang": "#1f77b4", "lookat": "#d62728"}
#: A marker per method, so that paths stay apart where they coincide and in grey print.
METHOD_MARKERS = {"ours": "o", "ours-cf": "^", "ang": "s", "lookat": "D"}
_SPARE = ("#8c564b", "#e377c2", "#bcbd22", "#17becf", "#ff7f0e")


def method_colour(method: str, index: int = 0) -> str:
    """The colour of ``method`` (:data:`METHOD_COLOURS`); a method outside the table (a new
    one, or a label) gets a spare colour by its position ``index``."""
    return METHOD_COLOURS.get(method, _SPARE[index % len(_SPARE)])


def _figure(**kw):
    from matplotlib.figure import Figure

    return Figure(**kw)


def save_figure(fig, path, dpi: int | None = None) -> Path:
    """Save a matplotlib Figure atomically (format from the suffix); returns the path."""
    from .._atomic import atomic_path

    path = Path(path)
    with atomic_path(path, suffix=path.suffix) as tmp:
        fig.savefig(tmp, dpi=dpi)
    return path


def render_keyframes(scene: Scene, shot, folder, resolution: tuple[int, int] | None = None, *,
                     shadows: bool = True, antialias: int = 1, overlays: Sequence = (),
                     look: Look | None = None, prefix: str = "keyframe", progress: bool = True) -> list[Path]:
    """Render each keyframe's view as ``<folder>/<prefix>_<i>.png``; returns the paths.

    ``resolution`` defaults to the shot's; field of view is the shot's ``fov_y``.
    """
    from tqdm.auto import tqdm

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    res = tuple(resolution or shot.resolution)
    paths = []
    for i, kf in enumerate(tqdm(shot.keyframes, desc="keyframes", disable=not progress, leave=False, delay=1.0)):
        cam = Camera(kf.position, kf.yaw, kf.pitch, shot.fov_y, res)
        img, _ = render_camera(scene, cam, shadows=shadows, antialias=antialias, look=look)
        info = FrameInfo(camera=cam, index=i, shot=shot)
        for overlay in overlays:
            overlay(img, info)
        paths.append(save_png(img, folder / f"{prefix}_{i:02d}.png"))
    return paths


def _label(traj, i: int) -> str:
    return str(getattr(traj, "method", None) or f"trajectory {i}")


def frame_strip(scene: Scene, trajectories, n: int = 5, resolution: tuple[int, int] = (320, 180), *,
                fov_y: float | None = None, targets: bool = True, thirds: bool = True, shadows: bool = True,
                labels: Sequence[str] | None = None, look: Look | None = None, progress: bool = True):
    """A matplotlib Figure: one row of ``n`` evenly spaced frames per trajectory, with the
    rule-of-thirds lines (dashed white) and the current target's projected box (yellow)."""
    from matplotlib.patches import Rectangle
    from tqdm.auto import tqdm

    trajs = [trajectories] if hasattr(trajectories, "resample") else list(trajectories)
    if not trajs:
        raise RenderError("frame_strip: give at least one trajectory")
    if n < 1:
        raise RenderError(f"frame_strip: n must be >= 1, got {n}")
    w, h = resolution
    fig = _figure(figsize=(2.2 * n + 0.5, (2.2 * h / w + 0.25) * len(trajs) + 0.45), dpi=150)
    axes = fig.subplots(len(trajs), n, squeeze=False)
    bar = tqdm(total=n * len(trajs), desc="frame strip", disable=not progress, leave=False, delay=1.0)
    for r, traj in enumerate(trajs):
        times = traj.t[0] + np.linspace(0.0, traj.end_time, n)
        s = traj.sample(times)
        shot = getattr(traj, "shot", None)
        fov = float(fov_y if fov_y is not None else (shot.fov_y if shot is not None else math.radians(50)))
        for c in range(n):
            ax = axes[r, c]
            cam = Camera(s.position[c], float(s.camera_yaw[c]), float(s.camera_pitch[c]), fov, (w, h))
            img, _ = render_camera(scene, cam, shadows=shadows, look=look)
            # screen coordinates on the axes; aspect h / w keeps the frame's proportions
            ax.imshow(img, extent=(-1, 1, -1, 1), interpolation="bilinear", aspect=h / w)
            if thirds:
                for t in (-1 / 3, 1 / 3):
                    ax.axvline(t, color="white", lw=0.7, ls=(0, (4, 3)), alpha=0.9)
                    ax.axhline(t, color="white", lw=0.7, ls=(0, (4, 3)), alpha=0.9)
            if targets:
                kf = current_keyframe(FrameInfo(camera=cam, theta=float(s.theta[c]), trajectory=traj, shot=shot))
                tgt = kf.target if kf is not None else None
                box = projected_target_box(tgt, cam.position, cam.yaw, cam.pitch, cam.fov_y, cam.aspect) if tgt else None
                if box is not None:
                    u0, v0, u1, v1 = box
                    ax.add_patch(Rectangle((u0, v0), u1 - u0, v1 - v0, fill=False, ec="#ffd21f", lw=1.2))
            ax.set_xlim(-1, 1)
            ax.set_ylim(-1, 1)
            ax.set_xticks([])
            ax.set_yticks([])
            if r == 0 or len(trajs) > 1:
                ax.set_title(f"t = {times[c] - traj.t[0]:.1f} s", fontsize=7, pad=2)
            if c == 0:
                ax.set_ylabel(labels[r] if labels else _label(traj, r), fontsize=8)
            bar.update(1)
    bar.close()
    fig.subplots_adjust(left=0.05, right=0.995, top=0.86 if len(trajs) < 3 else 0.92, bottom=0.02, wspace=0.04,
                        hspace=0.12)
    return fig


def render_top_down(scene: Scene, extent=None, width_px: int = 800, *, shadows: bool = True,
                    look: Look | None = None) -> tuple[np.ndarray, tuple[float, float, float, float]]:
    """Orthographic view from straight above: image (h, w, 3) uint8 with east to the right
    and north up, and its extent ``(east_min, east_max, north_min, north_max)`` m."""
    lo, hi = scene.bounds
    if extent is None:
        built = scene.metadata.get("extent_m")  # a generated city's built-up area
        extent = (built[2], built[3], built[0], built[1]) if built else (lo[2], hi[2], lo[0], hi[0])
    e0, e1, n0, n1 = (float(x) for x in extent)
    if not (e1 > e0 and n1 > n0):
        raise RenderError(f"render_top_down: extent must be (east_min, east_max, north_min, north_max), got {extent}")
    w = int(width_px)
    h = max(2, int(round(w * (n1 - n0) / (e1 - e0))))
    east = e0 + (np.arange(w) + 0.5) * (e1 - e0) / w
    north = n1 - (np.arange(h) + 0.5) * (n1 - n0) / h
    E, N = np.meshgrid(east, north)
    top = float(hi[1]) + 10.0
    origins = np.stack([N.ravel(), np.full(E.size, top), E.ravel()], axis=1).astype(np.float32)
    d = np.tile(np.array([0.0, -1.0, 0.0], np.float32), (E.size, 1))
    look = look or Look(sun_elevation_deg=50.0)
    rgb, _ = shade_rays(scene, origins, d, look, shadows, pixel_angle=0.0, haze=False)
    return rgb.reshape(h, w, 3), (e0, e1, n0, n1)


def top_down_map(scene: Scene, trajectories=(), shots=(), *, extent=None, width_px: int = 800,
                 margin_m: float = 60.0, targets: bool = True, ax=None, look: Look | None = None):
    """Top-down map of the scene with trajectories (coloured by method), keyframes (with
    their view direction) and targets (circles). Returns the Figure.

    ``extent`` defaults to the trajectories' and keyframes' footprint plus ``margin_m``
    (the whole scene when there are none). East is to the right, north up.
    """
    from matplotlib.patches import Circle

    trajs = [trajectories] if hasattr(trajectories, "resample") else list(trajectories)
    shot_list = [shots] if hasattr(shots, "keyframes") else list(shots)
    for t in trajs:
        if getattr(t, "shot", None) is not None and all(t.shot is not s for s in shot_list):
            shot_list.append(t.shot)
    if extent is None:
        pts = [t.position for t in trajs] + [s.positions for s in shot_list]
        pts += [np.array([kf.target.center for kf in s.keyframes if kf.target is not None]).reshape(-1, 3)
                for s in shot_list]
        pts = [p for p in pts if len(p)]
        if pts:
            allp = np.concatenate(pts)
            e0, e1 = allp[:, 2].min() - margin_m, allp[:, 2].max() + margin_m
            n0, n1 = allp[:, 0].min() - margin_m, allp[:, 0].max() + margin_m
            # square-ish map
            span = max(e1 - e0, n1 - n0)
            ec, nc = (e0 + e1) / 2, (n0 + n1) / 2
            extent = (ec - span / 2, ec + span / 2, nc - span / 2, nc + span / 2)
    img, ext = render_top_down(scene, extent, width_px, look=look)
    if ax is None:
        fig = _figure(figsize=(6, 6 * img.shape[0] / img.shape[1]), dpi=150)
        ax = fig.add_subplot(1, 1, 1)
    else:
        fig = ax.figure
    ax.imshow(img, extent=ext, interpolation="bilinear")
    for i, t in enumerate(trajs):
        label = _label(t, i)
        color = method_colour(label, i)
        # later trajectories dashed and thinner, with a marker every tenth of the path, so
        # that coinciding paths stay visible
        ax.plot(t.position[:, 2], t.position[:, 0], color=color, lw=max(1.0, 2.4 - 0.5 * i),
                ls=("-", "--", ":", "-.")[i % 4], label=label, marker=METHOD_MARKERS.get(label, "x"),
                markevery=((i * max(1, len(t.position) // 10)) // 4, max(1, len(t.position) // 10)), ms=4, mfc="white")
    for s in shot_list:
        kp = s.positions
        ax.plot(kp[:, 2], kp[:, 0], "o", ms=5, mfc="white", mec="black", mew=0.8, ls="none")
        span = ext[1] - ext[0]
        for i, kf in enumerate(s.keyframes):
            f = geometry.forward(kf.yaw, 0.0)
            ax.annotate("", xy=(kf.position[2] + f[2] * span * 0.06, kf.position[0] + f[0] * span * 0.06),
                        xytext=(kf.position[2], kf.position[0]), arrowprops=dict(arrowstyle="->", lw=0.8))
            ax.text(kf.position[2], kf.position[0], f" k{i}", fontsize=7, color="black")
            if targets and kf.target is not None:
                tg = kf.target
                ax.add_patch(Circle((tg.center[2], tg.center[0]), tg.radius, fill=False, ec="#ffd21f", lw=1.2))
    ax.set_xlim(ext[0], ext[1])
    ax.set_ylim(ext[2], ext[3])
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_aspect("equal")
    if trajs:
        ax.legend(loc="upper right", fontsize=7, framealpha=0.8)
    return fig
