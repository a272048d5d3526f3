"""Videos: a trajectory rendered frame by frame into an H.264 MP4, and side-by-side clips.

Frames are rendered in worker processes (:mod:`._parallel`) and stream in order straight into
the ffmpeg that ``imageio-ffmpeg`` ships (``write_frames``), so memory stays flat in the
clip's length. Every file is written to a
temporary name in the target folder and moved into place when complete.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path

import numpy as np

from .._atomic import atomic_path
from ..errors import RenderError
from ..scene import Scene
from ._camera import Camera, FrameInfo, _antialias_mode
from ._parallel import render_poses
from ._shade import Look

__all__ = ["iter_frames", "render_video", "read_video_frames", "side_by_side", "save_png", "write_video"]

_DEFAULT_FOV = math.radians(50.0)


def _atomic_path(path: Path, suffix: str):
    """A temporary path next to ``path`` that replaces it on success."""
    return atomic_path(path, suffix=suffix)


def save_png(image: np.ndarray, path) -> Path:
    """Write an (h, w, 3) uint8 image as PNG, atomically."""
    from PIL import Image

    path = Path(path)
    with _atomic_path(path, ".png") as tmp:
        Image.fromarray(np.asarray(image, np.uint8)).save(tmp, format="PNG")
    return path


def _fov_of(trajectory, fov_y):
    if fov_y is not None:
        return float(fov_y)
    shot = getattr(trajectory, "shot", None)
    return float(shot.fov_y) if shot is not None else _DEFAULT_FOV


def iter_frames(
    scene: Scene,
    trajectory,
    fps: float = 30.0,
    resolution: tuple[int, int] = (1280, 720),
    *,
    fov_y: float | None = None,
    overlays: Sequence = (),
    shadows: bool = True,
    antialias: int | str = 1,
    look: Look | None = None,
    samples=None,
    workers: int | None = 1,
) -> Iterator[np.ndarray]:
    """Frames (h, w, 3) uint8 of ``trajectory.resample(fps)``, one at a time, in order.

    ``fov_y`` defaults to the trajectory's shot's (else 50°). ``samples`` may be given
    instead of resampling (anything with ``position``, ``camera_yaw``, ``camera_pitch``).
    ``workers`` > 1 renders frames in that many processes (``None``: the machine's cores,
    see :func:`studykit.render.render_video`); overlays are drawn here, in frame order.
    """
    s = trajectory.resample(fps) if samples is None else samples
    fov = _fov_of(trajectory, fov_y)
    theta = getattr(s, "theta", None)
    times = getattr(s, "t", None)
    poses = [(np.asarray(s.position[i], float), float(s.camera_yaw[i]), float(s.camera_pitch[i]))
             for i in range(len(s.position))]
    options = dict(fov_y=fov, resolution=tuple(resolution), shadows=shadows, antialias=antialias,
                   look=look or Look())
    # bad options fail here, before any worker process starts
    if poses:
        Camera(*poses[0], fov, resolution)
    _antialias_mode(antialias)
    for i, img in enumerate(render_poses(scene, poses, options, workers)):
        if overlays:
            info = FrameInfo(
                camera=Camera(*poses[i], fov, resolution),
                index=i,
                time=None if times is None else float(times[i]),
                theta=None if theta is None else float(theta[i]),
                trajectory=trajectory,
                shot=getattr(trajectory, "shot", None),
            )
            for overlay in overlays:
                overlay(img, info)
        yield img


def write_video(frames: Iterable[np.ndarray], path, fps: float = 30.0, total: int | None = None,
                progress: bool = True, crf: int = 20, desc: str = "encode") -> Path:
    """Encode an iterable of equally sized (h, w, 3) uint8 frames as H.264 MP4 (atomic)."""
    import imageio_ffmpeg
    from tqdm.auto import tqdm

    path = Path(path)
    if path.suffix.lower() != ".mp4":
        raise RenderError(f"{path}: video files must end in .mp4")
    if not fps > 0:
        raise RenderError(f"fps must be > 0, got {fps}")
    it = iter(frames)
    try:
        first = next(it)
    except StopIteration:
        raise RenderError(f"{path}: no frames to encode") from None
    h, w = first.shape[:2]
    if first.ndim != 3 or first.shape[2] != 3 or first.dtype != np.uint8:
        raise RenderError(f"{path}: frames must be (h, w, 3) uint8, got {first.shape} {first.dtype}")
    if w % 2 or h % 2:
        raise RenderError(f"{path}: H.264 (yuv420p) needs an even width and height, got {w}x{h}")
    n = 0
    with _atomic_path(path, ".mp4") as tmp:
        writer = imageio_ffmpeg.write_frames(
            str(tmp),
            (w, h),
            fps=fps,
            codec="libx264",
            pix_fmt_in="rgb24",
            pix_fmt_out="yuv420p",
            macro_block_size=1,
            quality=None,
            output_params=["-crf", str(int(crf)), "-preset", "veryfast", "-movflags", "+faststart"],
            ffmpeg_log_level="error",
        )
        writer.send(None)
        # delay: the bar appears only for encodes longer than a second
        bar = tqdm(total=total, desc=desc, unit="frame", disable=not progress, leave=False, delay=1.0)
        try:
            frame = first
            while True:
                if frame.shape != first.shape:
                    raise RenderError(f"{path}: frame {n} has shape {frame.shape}, expected {first.shape}")
                writer.send(np.ascontiguousarray(frame))
                n += 1
                bar.update(1)
                try:
                    frame = next(it)
                except StopIteration:
                    break
        finally:
            bar.close()
            writer.close()
    return path


def render_video(
    scene: Scene,
    trajectory,
    path,
    fps: float = 30.0,
    resolution: tuple[int, int] = (1280, 720),
    *,
    fov_y: float | None = None,
    overlays: Sequence = (),
    shadows: bool = True,
    antialias: int | str = 1,
    look: Look | None = None,
    progress: bool = True,
    crf: int = 20,
    workers: int | None = None,
) -> Path:
    """Render ``trajectory`` resampled at ``fps`` into an H.264 MP4 at ``path``; returns it.

    Frames are rendered by ``workers`` processes (default ``None``: the machine's cores, or
    this process alone for a clip under about 5 frames of 720p, where starting processes
    costs more than it saves) and encoded in order; the result does not depend on
    ``workers``. ``antialias="adaptive"`` supersamples edges only (see
    :func:`~studykit.render.render_camera`). The clip plays at a constant ``fps``: frame
    ``i`` shows the trajectory at ``t0 + i / fps`` exactly.
    """
    samples = trajectory.resample(fps)
    frames = iter_frames(
        scene, trajectory, fps, resolution, fov_y=fov_y, overlays=overlays, shadows=shadows,
        antialias=antialias, look=look, samples=samples, workers=workers,
    )
    method = getattr(trajectory, "method", "trajectory")
    return write_video(frames, path, fps, total=len(samples.position), progress=progress, crf=crf,
                       desc=f"render {method}")


def read_video_frames(path) -> tuple[dict, Iterator[np.ndarray]]:
    """``(meta, frames)`` of a video: ffmpeg's metadata (``size``, ``fps``, ...) and an
    iterator of (h, w, 3) uint8 frames."""
    import imageio_ffmpeg

    path = Path(path)
    if not path.is_file():
        raise RenderError(f"{path}: no such video file")
    gen = imageio_ffmpeg.read_frames(str(path), pix_fmt="rgb24")
    try:
        meta = gen.__next__()
    except (RuntimeError, OSError, StopIteration) as exc:
        raise RenderError(f"{path}: cannot decode as video: {exc}") from None
    w, h = meta["size"]

    def frames() -> Iterator[np.ndarray]:
        try:
            for raw in gen:
                yield np.frombuffer(raw, np.uint8).reshape(h, w, 3)
        finally:
            gen.close()

    return meta, frames()


def _pad_to_longest(a: Iterator[np.ndarray], b: Iterator[np.ndarray]) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Pairs of frames until both inputs end; the one that ends first repeats its last
    frame. Lazy: nothing is held but the two last frames."""
    last_a = last_b = None
    done_a = done_b = False
    while True:
        if not done_a:
            try:
                last_a = next(a)
            except StopIteration:
                done_a = True
        if not done_b:
            try:
                last_b = next(b)
            except StopIteration:
                done_b = True
        if (done_a and done_b) or last_a is None or last_b is None:
            if last_a is None or last_b is None:
                raise RenderError(f"side_by_side: input {'a' if last_a is None else 'b'} has no frames")
            return
        yield last_a, last_b


def side_by_side(a, b, out, fps: float | None = None, gap_px: int = 8, labels: Sequence[str] | None = None,
                 progress: bool = True) -> Path:
    """Two clips next to each other in one MP4; the shorter is padded with its last frame.

    ``a`` and ``b`` are MP4 paths or iterables of (h, w, 3) uint8 frames (give ``fps`` when
    both are iterables), consumed lazily so memory stays flat. Clip ``b`` is scaled to
    ``a``'s height if they differ. ``labels`` writes a small caption on each half.
    """
    import cv2

    frames_a, n_a, fps_a = _source(a)
    frames_b, n_b, fps_b = _source(b)
    rate = fps or fps_a or fps_b
    if rate is None:
        raise RenderError("side_by_side: give fps when both inputs are frame sequences")
    total = max(n_a, n_b) if n_a is not None and n_b is not None else None

    def compose() -> Iterator[np.ndarray]:
        for fa, fb in _pad_to_longest(frames_a, frames_b):
            ha, wa = fa.shape[:2]
            if fb.shape[0] != ha:
                fb = cv2.resize(fb, (int(round(fb.shape[1] * ha / fb.shape[0])), ha), interpolation=cv2.INTER_AREA)
            wb = fb.shape[1]
            width = wa + gap_px + wb
            width += width % 2
            canvas = np.zeros((ha + ha % 2, width, 3), np.uint8)
            canvas[:ha, :wa] = fa
            canvas[:ha, wa + gap_px : wa + gap_px + wb] = fb
            if labels:
                for text, x0 in zip(labels, (0, wa + gap_px)):
                    scale = max(0.4, ha / 800.0)
                    cv2.putText(canvas, str(text), (x0 + 10, ha - 12), cv2.FONT_HERSHEY_SIMPLEX, scale,
                                (255, 255, 255), max(1, ha // 400), cv2.LINE_AA)
            yield canvas

    return write_video(compose(), out, rate, total=total, progress=progress, desc="side by side")


def _source(x) -> tuple[Iterator[np.ndarray], int | None, float | None]:
    """Frames, frame count (None when unknown) and fps of a video path or frame iterable."""
    if isinstance(x, (str, os.PathLike)):
        meta, frames = read_video_frames(x)
        return frames, _count_frames(Path(x)), float(meta.get("fps") or 0) or None
    n = len(x) if hasattr(x, "__len__") else None
    return iter(x), n, None


def _count_frames(path: Path) -> int:
    import imageio_ffmpeg

    try:
        n, _ = imageio_ffmpeg.count_frames_and_secs(str(path))
    except (RuntimeError, OSError) as exc:
        raise RenderError(f"{path}: cannot count frames: {exc}") from None
    return int(n)
