"""The study notebooks' plots that belong to no single library: keyframe maps as small
multiples (one shot per panel), the paper's Fig. 6 middle row
(target screen position over time per method, with the desired position), the feasibility
plot (speed, acceleration, yaw rate and gimbal pitch over time against the vehicle limits),
the scene profile (clearance, height above the ground and the target's hidden share over
time, which a map from above cannot show), the identification picture (point cloud, clusters and fitted cylinders) and the camera path
of an imported tour.

Every function returns a :class:`matplotlib.figure.Figure` built without pyplot (Agg-safe,
nothing is shown); angles are plotted in degrees, positions in metres.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from ..errors import ShotError
from ..geometry import forward, project, world_to_view
from ..model import VehicleLimits
from ..render import METHOD_COLOURS, METHOD_MARKERS, method_colour

__all__ = [
    "METHOD_COLOURS",
    "METHOD_MARKERS",
    "keyframe_maps_figure",
    "screen_position_figure",
    "feasibility_figure",
    "scene_profile_figure",
    "identification_figure",
    "camera_path_figure",
    "keyframe_images_figure",
    "saliency_figure",
]



def _figure(**kw):
    from matplotlib.figure import Figure

    return Figure(**kw)


def _as_dict(trajectories) -> dict[str, object]:
    if isinstance(trajectories, Mapping):
        return dict(trajectories)
    out = {}
    for t in trajectories:
        out[str(t.method)] = t
    if not out:
        raise ShotError("figures: give at least one trajectory")
    return out


def _target_screen(traj, fps: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Times (F,), projected target centre ``u``, ``v`` (F,) (NaN behind the camera) and the
    progress θ of every frame."""
    from ..framing import reference
    from ..metrics import keyframe_knots

    shot = traj.shot
    smp = traj.resample(fps)
    # the plan's own keyframe knots: a route with via-points (round a building or a shadow)
    # puts the keyframes at other progress values than the chord-length knots
    centres = reference.target_spline(shot, knots=keyframe_knots(traj))(smp.theta)[:, 0:3]
    pv = world_to_view(centres, smp.position, smp.camera_yaw, smp.camera_pitch)
    u, v = project(pv, shot.fov_y, shot.aspect)
    behind = pv[:, 0] <= 0
    u, v = np.where(behind, np.nan, u), np.where(behind, np.nan, v)
    return smp.t - smp.t[0], u, v, smp.theta


def screen_position_figure(trajectories, *, fps: float = 15.0, rule: str = "thirds", title: str | None = None):
    """Where the target centre is on screen over time, per method (the paper's Fig. 6).

    Rows: ``u`` (right) and ``v`` (up) in screen units against time. The dashed black line is
    the desired position of the composition ``rule`` along the first trajectory's progress;
    crosses mark the participant's intended position at each keyframe. Outside ±1 the
    target centre has left the image (shaded).
    """
    from ..framing import reference

    trajs = _as_dict(trajectories)
    first = next(iter(trajs.values()))
    shot = first.shot
    if shot is None or not shot.has_targets:
        raise ShotError("screen_position_figure: the trajectories' shot needs a target on every keyframe")
    fig = _figure(figsize=(7.5, 4.6), dpi=110)
    axes = fig.subplots(2, 1, sharex=True)
    lines = {method: _target_screen(traj, fps) for method, traj in trajs.items()}
    # the desired position first, wide, light and at the bottom, so no method hides under it
    t, _, _, theta = lines[next(iter(lines))]
    from ..metrics import keyframe_knots

    knots = keyframe_knots(first)
    du, dv = project(reference.direction_spline(shot, rule, knots=knots)(theta), shot.fov_y, shot.aspect)
    kf_t = np.interp(knots, theta, t)
    axes[0].plot(t, du, color="0.55", ls="--", lw=2.6, alpha=0.6, zorder=1, label=f"desired ({rule})")
    axes[1].plot(t, dv, color="0.55", ls="--", lw=2.6, alpha=0.6, zorder=1)
    for i, (method, (t, u, v, _)) in enumerate(lines.items()):
        style = dict(color=method_colour(method, i), lw=1.3, zorder=3 + i, marker=METHOD_MARKERS.get(method, "x"),
                     markevery=(i * 3, max(1, len(t) // 12)), ms=4, mfc="white")
        axes[0].plot(t, u, label=method, **style)
        axes[1].plot(t, v, **style)
    intended = [(kt, kf.intended_screen) for kt, kf in zip(kf_t, shot.keyframes) if kf.intended_screen is not None]
    if intended:
        axes[0].plot([k for k, _ in intended], [s[0] for _, s in intended], "kx", ms=7, label="intended (keyframes)")
        axes[1].plot([k for k, _ in intended], [s[1] for _, s in intended], "kx", ms=7)
    for ax, name in zip(axes, ("u (right)", "v (up)")):
        ax.axhspan(1.0, 1.6, color="0.85")
        ax.axhspan(-1.6, -1.0, color="0.85")
        ax.set_ylim(-1.3, 1.3)
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
    axes[1].set_xlabel("time (s)")
    axes[0].legend(loc="lower left", bbox_to_anchor=(0.0, 1.02), fontsize=7, ncol=6, frameon=False)
    fig.suptitle(title or f"Target screen position over time — {shot.shot_id}", fontsize=10, y=1.02)
    fig.tight_layout()
    return fig


def feasibility_figure(trajectories, limits: VehicleLimits | None = None, *, samples_per_s: float = 20.0,
                       title: str | None = None):
    """Speed, net acceleration, quadrotor yaw rate and gimbal pitch over time per method, with
    the vehicle limits (red) they were planned for (default: the first trajectory's shot's)."""
    trajs = _as_dict(trajectories)
    first = next(iter(trajs.values()))
    if limits is None:
        limits = first.shot.limits if first.shot is not None else VehicleLimits()
    fig = _figure(figsize=(7.5, 6.4), dpi=110)
    axes = fig.subplots(4, 1, sharex=True)
    for method, traj in trajs.items():
        n = max(2, int(traj.end_time * samples_per_s) + 1)
        s = traj.sample(traj.t[0] + np.linspace(0.0, traj.end_time, n))
        t = s.t - s.t[0]
        colour = method_colour(method, len(axes[0].lines))
        axes[0].plot(t, s.speed, color=colour, label=method, lw=1.2)
        axes[1].plot(t, np.linalg.norm(s.acceleration, axis=1), color=colour, lw=1.2)
        axes[2].plot(t, np.degrees(s.quad_yaw_rate), color=colour, lw=1.2)
        axes[3].plot(t, np.degrees(s.gimbal_pitch), color=colour, lw=1.2)
    red = dict(color="#b00", lw=1, ls=":")
    axes[0].axhline(limits.max_speed, **red)
    axes[1].axhline(limits.max_acceleration, **red)
    for sign in (1, -1):
        axes[2].axhline(sign * math.degrees(limits.max_yaw_rate), **red)
    axes[3].axhline(math.degrees(limits.gimbal_pitch_min), **red)
    axes[3].axhline(math.degrees(limits.gimbal_pitch_max), **red)
    labels = ("speed (m/s)", "acceleration (m/s²)", "yaw rate (°/s)", "gimbal pitch (°)")
    for ax, label in zip(axes, labels):
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    axes[0].plot([], [], **red, label="vehicle limit")
    axes[0].legend(loc="lower left", bbox_to_anchor=(0.0, 1.02), fontsize=7, ncol=5, frameon=False)
    fig.suptitle(title or "Feasibility: planned motion against the vehicle limits (red)", fontsize=10, y=1.01)
    fig.tight_layout()
    return fig


def scene_profile_figure(trajectories, scene, clearance_m: float, *, fps: float = 10.0, title: str | None = None):
    """Per trajectory over time: the camera's clearance to ``scene`` (m, exact distances; the
    planner's ``clearance_m`` dotted), its height above the ground below it (m), and the share
    of the target hidden by another object (the occlusion metric's threshold dotted) — the
    side view of a detour that a top-down map flattens (a climb over a roof looks like no
    change at all from above)."""
    from ..metrics import scene as scene_metrics

    trajs = _as_dict(trajectories)
    fig = _figure(figsize=(7.5, 5.4), dpi=110)
    axes = fig.subplots(3, 1, sharex=True)
    for method, traj in trajs.items():
        colour = method_colour(method, len(axes[0].lines))
        cl = scene_metrics.clearance(traj, scene, fps)
        t = cl.t - cl.t[0]
        axes[0].plot(t, cl.distance_m, color=colour, lw=1.2, label=method)
        axes[0].plot([cl.time_s - cl.t[0]], [cl.min_m], "o", color=colour, ms=4)
        pos = traj.resample(fps).position
        ground = np.asarray(scene.ground_height(pos[:, 0], pos[:, 2]), float)
        axes[1].plot(t, pos[:, 1] - np.where(np.isfinite(ground), ground, 0.0), color=colour, lw=1.2)
        if traj.shot is not None and traj.shot.has_targets:
            occ = scene_metrics.occlusion(traj, scene, fps)
            axes[2].plot(occ.t - occ.t[0], occ.hidden_fraction, color=colour, lw=1.2)
    dotted = dict(color="#b00", lw=1, ls=":")
    axes[0].axhline(clearance_m, **dotted)
    axes[0].axhline(0.0, color="k", lw=0.8)
    axes[2].axhline(scene_metrics.OCCLUDED_THRESHOLD, **dotted)
    axes[2].set_ylim(-0.02, 1.02)
    labels = ("clearance to the scene (m)", "height above ground (m)", "target hidden (share)")
    for ax, label in zip(axes, labels):
        ax.set_ylabel(label, fontsize=8)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    axes[0].plot([], [], **dotted, label=f"clearance_m = {clearance_m:g} m / occluded above {scene_metrics.OCCLUDED_THRESHOLD:g}")
    axes[0].legend(loc="lower left", bbox_to_anchor=(0.0, 1.02), fontsize=7, ncol=3, frameon=False)
    fig.suptitle(title or "The plans against the scene, over time", fontsize=10, y=1.01)
    fig.tight_layout()
    return fig


def identification_figure(identification, *, title: str | None = None, max_points: int = 20000):
    """Target identification of one shot in two views (top: from above, east right and
    north up; bottom: from the side, east against height): the box hits coloured by DBSCAN
    cluster (ground hits grey), the fitted cylinders (circles / rectangles, the assigned ones
    solid), and the keyframe cameras."""
    from matplotlib.patches import Circle, Rectangle

    ident = identification
    pts = np.asarray(ident.hits.points)
    ground = np.asarray(ident.ground, bool)
    rng = np.random.default_rng(0)
    keep = np.arange(len(pts)) if len(pts) <= max_points else np.sort(rng.choice(len(pts), max_points, replace=False))
    fig = _figure(figsize=(7.5, 7.0), dpi=110)
    top, side = fig.subplots(2, 1, gridspec_kw={"height_ratios": [3, 1.6]})
    labels = np.full(len(pts), -2)
    labels[~ground] = ident.labels
    palette = [c for i, c in enumerate(__import__("matplotlib").colormaps["tab10"].colors) if i != 7]  # no grey
    for ax, (a, b) in ((top, (2, 0)), (side, (2, 1))):
        sel = keep[labels[keep] == -2]
        ax.scatter(pts[sel, a], pts[sel, b], s=1, c="0.75", label="ground hits")
        sel = keep[labels[keep] == -1]
        ax.scatter(pts[sel, a], pts[sel, b], s=1, c="0.4", label="noise")
        for lab in sorted(set(labels[keep]) - {-2, -1}):
            sel = keep[labels[keep] == lab]
            ax.scatter(pts[sel, a], pts[sel, b], s=1, color=palette[lab % len(palette)])
    assigned = set(int(i) for i in ident.assigned if i >= 0)
    for j, cand in enumerate(ident.candidates):
        tgt = cand.target
        style = dict(fill=False, lw=1.8 if j in assigned else 0.8, ls="-" if j in assigned else "--", color="k")
        top.add_patch(Circle((tgt.center[2], tgt.center[0]), tgt.radius, **style))
        side.add_patch(Rectangle((tgt.center[2] - tgt.radius, tgt.center[1] - tgt.height / 2), 2 * tgt.radius, tgt.height, **style))
    cams = ident.shot.positions
    for ax, (a, b) in ((top, (2, 0)), (side, (2, 1))):
        ax.plot(cams[:, a], cams[:, b], "k^-", ms=5, lw=0.8, label="keyframe cameras")
    # frame the objects and cameras; ground hits may reach far beyond them
    focus = np.concatenate([pts[~ground], cams]) if np.any(~ground) else np.concatenate([pts, cams])
    lo, hi = focus.min(axis=0), focus.max(axis=0)
    pad = 0.08 * float(np.max(hi - lo)) + 5.0
    top.set_xlim(lo[2] - pad, hi[2] + pad)
    top.set_ylim(lo[0] - pad, hi[0] + pad)
    side.set_xlim(lo[2] - pad, hi[2] + pad)
    side.set_ylim(min(lo[1], 0.0) - 2.0, hi[1] + pad)
    top.set_aspect("equal", adjustable="box")
    top.set_xlabel("east (m)")
    top.set_ylabel("north (m)")
    side.set_xlabel("east (m)")
    side.set_ylabel("height (m)")
    top.legend(loc="best", fontsize=7, markerscale=2)
    fig.suptitle(title or f"Target identification — {ident.shot.shot_id}: {len(pts)} hits, "
                 f"{len(ident.candidates)} cylinders (solid: assigned)", fontsize=10)
    fig.tight_layout()
    return fig


def camera_path_figure(shot, *, title: str | None = None, arrow_m: float | None = None):
    """An imported shot's keyframe cameras: from above (east right, north up) with heading
    arrows, and height over keyframe index."""
    pos = shot.positions
    span = float(np.ptp(pos[:, [0, 2]], axis=0).max()) or 1.0
    arrow = arrow_m or 0.12 * span
    fig = _figure(figsize=(7.5, 4.0), dpi=110)
    ax, ax2 = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.4, 1]})
    ax.plot(pos[:, 2], pos[:, 0], "o-", color="#1f77b4", ms=4)
    for i, kf in enumerate(shot.keyframes):
        heading = kf.yaw
        ax.annotate("", xy=(kf.position[2] + arrow * math.sin(heading), kf.position[0] + arrow * math.cos(heading)),
                    xytext=(kf.position[2], kf.position[0]), arrowprops=dict(arrowstyle="->", lw=0.8))
        ax.text(kf.position[2], kf.position[0], f" {i}", fontsize=7)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax2.plot(range(len(pos)), pos[:, 1], "o-", color="#1f77b4", ms=4)
    ax2.set_xlabel("keyframe")
    ax2.set_ylabel("height (m)")
    ax2.grid(alpha=0.3)
    fig.suptitle(title or f"Camera path of {shot.shot_id}", fontsize=10)
    fig.tight_layout()
    return fig


def keyframe_maps_figure(scene, shots, *, columns: int = 4, max_shots: int | None = 12, width_px: int = 900,
                         margin_m: float = 40.0, title: str | None = None):
    """The keyframes of ``shots`` over ``scene`` from above, one shot per panel (a small
    multiple): camera positions joined in keyframe order with their view directions, the
    targets (yellow circles) and the shot id; at most ``max_shots`` panels (the first ones).

    The scene is rendered once (:func:`studykit.render.render_top_down`, ``width_px`` wide over
    all shots' footprint) and each panel shows its shot's part of it, square, with
    ``margin_m`` around. East is to the right, north up.
    """
    from matplotlib.patches import Circle

    from ..render import render_top_down

    shots = list(shots)
    if not shots:
        raise ShotError("keyframe_maps_figure: give at least one shot")
    shown = shots[:max_shots] if max_shots else shots

    def footprint(s):
        pts = [s.positions] + [np.array([kf.target.center]) for kf in s.keyframes if kf.target is not None]
        return np.concatenate(pts)

    def square(s):  # (east centre, north centre, half side) of a shot's panel
        pts = footprint(s)
        ec, nc = (pts[:, 2].min() + pts[:, 2].max()) / 2, (pts[:, 0].min() + pts[:, 0].max()) / 2
        return ec, nc, max(np.ptp(pts[:, 2]), np.ptp(pts[:, 0])) / 2 + margin_m

    squares = [square(s) for s in shown]
    extent = (min(e - h for e, _, h in squares), max(e + h for e, _, h in squares),
              min(n - h for _, n, h in squares), max(n + h for _, n, h in squares))
    image, ext = render_top_down(scene, extent, width_px)
    cols = min(columns, len(shown))
    rows = int(math.ceil(len(shown) / cols))
    fig = _figure(figsize=(2.3 * cols, 2.45 * rows + 0.4), dpi=110)
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
    for ax in axes:
        ax.axis("off")
    for ax, s, (ec, nc, half) in zip(axes, shown, squares):
        ax.axis("on")
        ax.imshow(image, extent=ext, interpolation="bilinear")
        kp = s.positions
        ax.plot(kp[:, 2], kp[:, 0], "-", color="white", lw=1.0, alpha=0.9)
        for i, kf in enumerate(s.keyframes):
            f = forward(kf.yaw, 0.0)
            ax.annotate("", xy=(kf.position[2] + f[2] * half * 0.35, kf.position[0] + f[0] * half * 0.35),
                        xytext=(kf.position[2], kf.position[0]),
                        arrowprops=dict(arrowstyle="-|>", lw=0.9, color="black", mutation_scale=7))
            ax.text(kf.position[2], kf.position[0], f" {i}", fontsize=6, color="black")
            if kf.target is not None:
                ax.add_patch(Circle((kf.target.center[2], kf.target.center[0]), max(kf.target.radius, half * 0.03),
                                    fill=False, ec="#ffd21f", lw=1.8))
        ax.plot(kp[:, 2], kp[:, 0], "o", ms=3.5, mfc="white", mec="black", mew=0.6, ls="none")
        ax.set_xlim(ec - half, ec + half)
        ax.set_ylim(nc - half, nc + half)
        ax.set_aspect("equal")
        ax.set_xticks([])
        ax.set_yticks([])
        ax.set_title(f"{s.shot_id} ({len(s.keyframes)} kf, {2 * half:.0f} m)", fontsize=7, pad=2)
    more = f"; the first {len(shown)} of {len(shots)} shots" if len(shown) < len(shots) else ""
    with_targets = any(kf.target is not None for s in shown for kf in s.keyframes)
    fig.suptitle(title or (f"Keyframes from above: position, view direction (arrow)"
                           f"{', target (yellow)' if with_targets else ' (targets are identified in step 2)'}{more}"),
                 fontsize=9)
    fig.tight_layout()
    return fig


def _screen_rect(box, width: int, height: int, **style):
    from matplotlib.patches import Rectangle

    u0, v0, u1, v1 = box
    x0, x1 = (u0 + 1) / 2 * width, (u1 + 1) / 2 * width
    y0, y1 = (1 - v1) / 2 * height, (1 - v0) / 2 * height
    return Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, **style)


def _cross(ax, uv, width: int, height: int) -> None:
    x, y = (uv[0] + 1) / 2 * width, (1 - uv[1]) / 2 * height
    ax.plot([x], [y], "+", color="#ff3c3c", ms=9, mew=1.5)


def keyframe_images_figure(images, shot, *, columns: int = 4, title: str | None = None):
    """The keyframe images (K, each (H, W, 3) uint8) of ``shot`` with each keyframe's target
    box (yellow), intended screen position (red cross) and description."""
    images = list(images)
    if len(images) != len(shot.keyframes):
        raise ShotError(f"keyframe_images_figure: {len(images)} images for {len(shot.keyframes)} keyframes")
    cols = min(columns, len(images))
    rows = int(math.ceil(len(images) / cols))
    h, w = images[0].shape[:2]
    fig = _figure(figsize=(2.6 * cols, 2.6 * h / w * rows + 0.5), dpi=110)
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False)).ravel()
    for ax in axes:
        ax.axis("off")
    for i, (ax, img, kf) in enumerate(zip(axes, images, shot.keyframes)):
        ax.imshow(img)
        if kf.target_box is not None:
            ax.add_patch(_screen_rect(kf.target_box, w, h, lw=1.2, color="#ffc828"))
        if kf.intended_screen is not None:
            _cross(ax, kf.intended_screen, w, h)
        ax.set_title(f"keyframe {i}", fontsize=7)
    fig.suptitle(title or f"{shot.shot_id}: {shot.metadata.get('description', '')}", fontsize=8)
    fig.tight_layout()
    return fig


def saliency_figure(images, saliency_maps, proposed, refined=None, *, title: str | None = None):
    """Per keyframe (one row each): the image with the saliency model's proposed box (cyan)
    and the refined box (yellow), and the saliency map."""
    images, maps = list(images), list(saliency_maps)
    n = len(images)
    if not (len(maps) == len(proposed) == n) or (refined is not None and len(refined) != n):
        raise ShotError("saliency_figure: give one saliency map and one box per image")
    h, w = images[0].shape[:2]
    fig = _figure(figsize=(6.0, 1.7 * n * h / w * 1.6 + 0.4), dpi=110)
    axes = fig.subplots(n, 2, squeeze=False)
    for i in range(n):
        a, b = axes[i]
        a.imshow(images[i])
        b.imshow(maps[i], cmap="magma")
        for ax in (a, b):
            ax.add_patch(_screen_rect(proposed[i], w, h, lw=1.2, color="#28d0ff"))
            if refined is not None and refined[i] is not None:
                ax.add_patch(_screen_rect(refined[i], w, h, lw=1.2, color="#ffc828"))
            ax.axis("off")
        a.set_title(f"keyframe {i}: proposed (cyan), refined (yellow)", fontsize=7)
        b.set_title("saliency", fontsize=7)
    fig.suptitle(title or "Step 1–2: saliency proposal and refinement", fontsize=9)
    fig.tight_layout()
    return fig
