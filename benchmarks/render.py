"""Renderer benchmark: frames per second at 1280x720 and 640x360 with shadows on and off,
the ratio of a frame's time to casting its primary rays alone, and the peak memory of a
300-frame 720p video render (in a fresh subprocess, so that nothing else counts).

Targets on the 2-core reference machine: >= 5 fps at 720p with shadows, frame time <= 1.5x
the primary cast, peak RSS <= 1.5 GB. ``python -m benchmarks render [--quick]``.
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time

import numpy as np

__all__ = ["main"]

_TARGET_FPS_720_SHADOWS = 5.0
_TARGET_RATIO = 1.5
_TARGET_PEAK_MB = 1536.0

_MEMORY_CHILD = r"""
import json, math, resource, sys, tempfile, time
from pathlib import Path
import psutil
from studykit.scene import example
from studykit.render import linear_trajectory, render_video, method_label, thirds_grid

frames, scene_name = int(sys.argv[1]), sys.argv[2]
scene = example(scene_name)
fps = 30.0
traj = linear_trajectory([-330.0, 110.0, -260.0], [22.0, 0.0, 18.0], (frames - 1) / fps, math.radians(40),
                         math.radians(-18), yaw_rate=0.03, method="bench")
proc = psutil.Process()
rss = {}
def probe(img, info):
    if info.index in (29, frames // 2, frames - 1):
        rss[info.index] = proc.memory_info().rss / 2**20
start = time.perf_counter()
with tempfile.TemporaryDirectory() as tmp:
    out = render_video(scene, traj, Path(tmp) / "bench.mp4", fps=fps, resolution=(1280, 720),
                       overlays=(thirds_grid(), method_label(), probe), progress=False)
    size = out.stat().st_size
wall = time.perf_counter() - start
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
print(json.dumps({"frames": frames, "peak_rss_mb": peak, "rss_mb_at": rss, "wall_s": wall, "mp4_bytes": size}))
"""


def _poses(n: int):
    """``n`` camera poses on an orbit around the city centre, looking in over the blocks."""
    out = []
    for k in range(n):
        a = 2 * math.pi * (k + 0.5) / n
        pos = np.array([330.0 * math.cos(a), 110.0, 330.0 * math.sin(a)])
        yaw = math.atan2(-pos[2], -pos[0])
        out.append((pos, yaw, math.radians(-18.0)))
    return out


def _time_frames(scene, poses, resolution, shadows: bool) -> tuple[float, float, float, float]:
    """Median seconds of a whole frame and of its primary-ray cast alone: wall clock, then
    CPU time of this process (all threads; less disturbed by other users of the machine)."""
    from studykit.render import Camera, render_camera

    frame, cast, frame_cpu, cast_cpu = [], [], [], []
    for pos, yaw, pitch in poses:
        cam = Camera(pos, yaw, pitch, math.radians(50.0), resolution)
        t0, c0 = time.perf_counter(), time.process_time()
        rays = cam.ray_buffer(1)
        scene.cast_raw(rays)
        cast.append(time.perf_counter() - t0)
        cast_cpu.append(time.process_time() - c0)
        t0, c0 = time.perf_counter(), time.process_time()
        render_camera(scene, cam, shadows=shadows)
        frame.append(time.perf_counter() - t0)
        frame_cpu.append(time.process_time() - c0)
    return tuple(float(np.median(x)) for x in (frame, cast, frame_cpu, cast_cpu))


def _memory(frames: int, scene_name: str) -> dict:
    proc = subprocess.run([sys.executable, "-c", _MEMORY_CHILD, str(frames), scene_name],
                          capture_output=True, text=True, timeout=3600)
    if proc.returncode != 0:
        from studykit.errors import RenderError

        raise RenderError(f"memory benchmark: the 300-frame render subprocess failed: {proc.stderr.strip()[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    import pandas as pd

    from benchmarks import write_csv
    from studykit.scene import example

    parser = argparse.ArgumentParser(prog="python -m benchmarks render", description=__doc__)
    parser.add_argument("--quick", action="store_true", help="fewer frames (a smoke run, not the reported numbers)")
    parser.add_argument("--scene", default="riverside")
    parser.add_argument("--frames", type=int, default=None, help="poses per setting (default 12; quick 3)")
    parser.add_argument("--memory-frames", type=int, default=None, help="video length (default 300; quick 30)")
    args = parser.parse_args(argv)
    n = args.frames or (3 if args.quick else 12)
    n_mem = args.memory_frames or (30 if args.quick else 300)

    import os

    load_before = os.getloadavg()[0]
    scene = example(args.scene)
    poses = _poses(n)
    _time_frames(scene, poses[:1], (320, 180), True)  # builds the BVH and warms the caches
    rows = []
    for res in ((1280, 720), (640, 360)):
        for shadows in (True, False):
            frame_s, cast_s, frame_cpu, cast_cpu = _time_frames(scene, poses, res, shadows)
            label = f"{res[0]}x{res[1]}"
            fps_target = _TARGET_FPS_720_SHADOWS if (res == (1280, 720) and shadows) else None
            rows.append(dict(metric="fps", resolution=label, shadows=shadows, value=1.0 / frame_s, unit="frames/s",
                             target=fps_target, meets=None if fps_target is None else 1.0 / frame_s >= fps_target))
            rows.append(dict(metric="frame_time", resolution=label, shadows=shadows, value=1000 * frame_s, unit="ms",
                             target=None, meets=None))
            rows.append(dict(metric="primary_cast_time", resolution=label, shadows=shadows, value=1000 * cast_s,
                             unit="ms", target=None, meets=None))
            ratio = frame_s / cast_s
            rows.append(dict(metric="frame_over_primary_cast", resolution=label, shadows=shadows, value=ratio,
                             unit="x", target=_TARGET_RATIO, meets=ratio <= _TARGET_RATIO))
            rows.append(dict(metric="frame_over_primary_cast_cpu", resolution=label, shadows=shadows,
                             value=frame_cpu / cast_cpu, unit="x", target=None, meets=None))
            # CPU time of all threads: on a shared machine it moves less than the wall clock
            rows.append(dict(metric="frame_cpu_time", resolution=label, shadows=shadows, value=1000 * frame_cpu,
                             unit="ms", target=None, meets=None))
            rows.append(dict(metric="primary_cast_cpu_time", resolution=label, shadows=shadows, value=1000 * cast_cpu,
                             unit="ms", target=None, meets=None))
            print(f"{label:>9} shadows={'on ' if shadows else 'off'}  {1 / frame_s:5.2f} fps  frame {1000 * frame_s:6.1f} ms"
                  f"  primary cast {1000 * cast_s:6.1f} ms  ratio {ratio:4.2f} (CPU time {1000 * frame_cpu:6.1f} /"
                  f" {1000 * cast_cpu:6.1f} ms = {frame_cpu / cast_cpu:4.2f})",
                  flush=True)
    mem = _memory(n_mem, args.scene)
    peak = mem["peak_rss_mb"]
    rows.append(dict(metric="video_peak_rss", resolution="1280x720", shadows=True, value=peak, unit="MB",
                     target=_TARGET_PEAK_MB, meets=peak <= _TARGET_PEAK_MB))
    for idx, rss in sorted(mem["rss_mb_at"].items(), key=lambda kv: int(kv[0])):
        rows.append(dict(metric=f"video_rss_at_frame_{int(idx) + 1}", resolution="1280x720", shadows=True, value=rss,
                         unit="MB", target=None, meets=None))
    rows.append(dict(metric="video_fps_with_encoding", resolution="1280x720", shadows=True,
                     value=mem["frames"] / mem["wall_s"], unit="frames/s", target=None, meets=None))
    print(f"video {mem['frames']} frames 1280x720: peak RSS {peak:.0f} MB, RSS at frames "
          f"{ {int(k) + 1: round(v) for k, v in mem['rss_mb_at'].items()} } MB, "
          f"{mem['frames'] / mem['wall_s']:.2f} fps including H.264 encoding")
    # the machine is shared: say how busy it was (2 cores; a load of 2 means both busy)
    for when, value in (("before", load_before), ("after", os.getloadavg()[0])):
        rows.append(dict(metric=f"load_average_1min_{when}", resolution="", shadows=None, value=value, unit="",
                         target=None, meets=None))
    table = pd.DataFrame(rows)
    table.insert(0, "scene", args.scene)
    table.insert(1, "poses", n)
    print(table.to_string(index=False, float_format=lambda x: f"{x:.2f}"))
    path = write_csv(table, "render")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
