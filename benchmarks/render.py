"""Renderer benchmark (``python -m benchmarks render [--quick]``), reports/bench/render.csv.

Rows (wall clock and CPU time side by side, the machine is shared):
- frames per second at 1280x720 and 640x360, shadows on and off, and the adaptive
  anti-aliased frame; the ratio of a frame to casting its primary rays alone, in CPU time
  (target <= 1.5x) and wall time;
- where a frame's time goes (ray set-up, primary cast, shadow-ray gathering, occlusion test,
  shading kernel, adaptive edge pass) and the cost of the sRGB encoding against the gamma-2
  shortcut it replaced;
- a 300-frame 1280x720 clip with shadows rendered by 2 worker processes into an MP4 (target
  >= 5 fps wall) and its peak memory summed over the parent, the workers and ffmpeg (target
  <= 1.5 GB on the proportional set size, PSS, which counts a shared library once; the RSS
  sum, which counts open3d's and LLVM's ~300 MB of libraries once per process, beside it); a 30 s 1280x720 adaptive anti-aliased survey clip (900 frames, target <= 240 s);
  both in a fresh subprocess so that nothing else counts;
- frames bit for bit the same with 1 and 2 workers; a 100-frame clip in one process (workers=1) and
  with 2 workers (the speed-up);
- the 1-minute load average before and after.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import subprocess
import sys
import time

import numpy as np

__all__ = ["main"]

_TARGET_FPS_720_SHADOWS = 5.0
_TARGET_RATIO = 1.5
_TARGET_PEAK_MB = 1536.0
_TARGET_SURVEY_CLIP_S = 240.0

_CLIP_CHILD = r"""
import json, math, sys, tempfile, threading, time
from pathlib import Path
import psutil
from studykit.scene import example
from studykit.render import close_workers, linear_trajectory, method_label, render_video, thirds_grid

frames, scene_name, workers, antialias = int(sys.argv[1]), sys.argv[2], int(sys.argv[3]), sys.argv[4]
antialias = antialias if antialias == "adaptive" else int(antialias)
scene = example(scene_name)
fps = 30.0
traj = linear_trajectory([-330.0, 110.0, -260.0], [22.0, 0.0, 18.0], (frames - 1) / fps, math.radians(40),
                         math.radians(-18), yaw_rate=0.03, method="bench")
me = psutil.Process()
peak = {"total": 0.0, "parent": 0.0, "worker": 0.0, "pss_total": 0.0}
done = threading.Event()

def sample():
    # resident memory of this process and its children (render workers, ffmpeg), every 1 s
    # (reading a process's PSS walks its page tables: every 0.2 s cost the parent ~10 % of a
    # core; the workers' memory is flat after their first frame, so 1 s finds the same peak):
    # RSS counts the shared libraries (open3d, LLVM) once per process; PSS shares them out
    # between the processes mapping them, so its sum is the physical memory the clip takes
    while not done.is_set():
        try:
            procs = [me, *me.children(recursive=True)]
            info = [q.memory_full_info() for q in procs if q.is_running()]
        except psutil.Error:
            continue
        rss = [i.rss / 2**20 for i in info]
        peak["total"] = max(peak["total"], sum(rss))
        peak["pss_total"] = max(peak["pss_total"], sum(i.pss / 2**20 for i in info))
        peak["parent"] = max(peak["parent"], rss[0])
        peak["worker"] = max([peak["worker"], *rss[1:]])
        done.wait(1.0)

threading.Thread(target=sample, daemon=True).start()
cpu0 = time.process_time()
start = time.perf_counter()
with tempfile.TemporaryDirectory() as tmp:
    out = render_video(scene, traj, Path(tmp) / "bench.mp4", fps=fps, resolution=(1280, 720), antialias=antialias,
                       overlays=(thirds_grid(), method_label()), progress=False, workers=workers)
    size = out.stat().st_size
wall = time.perf_counter() - start
parent_cpu = time.process_time() - cpu0
close_workers()
done.set()
import resource
children_cpu = resource.getrusage(resource.RUSAGE_CHILDREN)
print(json.dumps({"frames": frames, "wall_s": wall, "mp4_bytes": size, "peak_total_mb": peak["total"],
                  "peak_pss_total_mb": peak["pss_total"],
                  "peak_parent_mb": peak["parent"], "peak_worker_mb": peak["worker"], "parent_cpu_s": parent_cpu,
                  "children_cpu_s": children_cpu.ru_utime + children_cpu.ru_stime}))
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


def _clock(fn):
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - t0, time.process_time() - c0


def _time_frames(scene, poses, resolution, shadows: bool, antialias=1, one_thread: bool = False):
    """Medians of a whole frame and of its primary-ray cast alone (ray set-up included in
    both): wall seconds, then CPU seconds of this process (all threads). ``one_thread``: the
    shading kernels and open3d's casts (the frame's and the reference's) on one thread, as in
    a frame worker; otherwise both on every core."""
    import numba
    import open3d as o3d

    from studykit.render import Camera, render_camera
    from studykit.render import _shade as S

    threads = numba.get_num_threads()
    if one_thread:
        numba.set_num_threads(1)
        S.set_cast_threads(1)
    n_cast = 1 if one_thread else 0

    def reference(cam):
        rays = cam.ray_buffer(1)
        ans = scene.raycaster.cast_rays(o3d.core.Tensor.from_numpy(rays), nthreads=n_cast)
        return {k: v.numpy() for k, v in ans.items()}

    try:
        return _time_frames_on(scene, poses, resolution, shadows, antialias, reference, Camera, render_camera)
    finally:
        numba.set_num_threads(threads)
        S.set_cast_threads(0)


def _time_frames_on(scene, poses, resolution, shadows, antialias, reference, Camera, render_camera):
    frame, cast, frame_cpu, cast_cpu = [], [], [], []
    for pos, yaw, pitch in poses:
        cam = Camera(pos, yaw, pitch, math.radians(50.0), resolution)
        _, w, c = _clock(lambda: reference(cam))
        cast.append(w)
        cast_cpu.append(c)
        _, w, c = _clock(lambda: render_camera(scene, cam, shadows=shadows, antialias=antialias))
        frame.append(w)
        frame_cpu.append(c)
    return tuple(float(np.median(x)) for x in (frame, cast, frame_cpu, cast_cpu))


def _profile(scene, poses, resolution=(1280, 720)) -> dict[str, float]:
    """Median CPU ms of each step of a frame (the steps of render_camera / trace, timed one
    by one, on one thread as in a frame worker), the shadow rays cast, the edge pixels of the
    adaptive pass and the sRGB cost."""
    import numba

    from studykit.render import _shade as S

    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    S.set_cast_threads(1)
    try:
        return _profile_steps(scene, poses, resolution)
    finally:
        numba.set_num_threads(threads)
        S.set_cast_threads(0)


def _profile_steps(scene, poses, resolution) -> dict[str, float]:
    from studykit.render import ADAPTIVE_OFFSETS, Camera, Look
    from studykit.render._camera import ADAPTIVE_CONTRAST
    from studykit.render import _kernels as K
    from studykit.render import _shade as S

    look = Look()
    steps: dict[str, list[float]] = {}

    def add(name, seconds):
        steps.setdefault(name, []).append(1000.0 * seconds)

    def share(name, value):
        steps.setdefault(name, []).append(value)

    w, h = resolution
    for pos, yaw, pitch in poses:
        cam = Camera(pos, yaw, pitch, math.radians(50.0), resolution)
        rays, _, c = _clock(lambda: cam._scratch_rays(1))
        add("ray_setup_ms", c)
        ans, _, c = _clock(lambda: S.cast(scene, rays))
        add("primary_cast_ms", c)
        tab = S._tables(scene)
        t, prim, nrm, uvs = ans["t_hit"], ans["primitive_ids"].view(np.int32), ans["primitive_normals"], ans["primitive_uvs"]
        n = len(t)
        sun = look.sun_direction.astype(np.float32)
        buf, idx, lit = np.empty((n, 6), np.float32), np.empty(n, np.int32), np.empty(n, np.uint8)
        tfar = tab.height_m / float(sun[1]) + 1.0
        k, _, c = _clock(lambda: K.shadow_rays(rays, t, prim, nrm, sun, w, buf, idx, lit))
        add("shadow_gather_ms", c)
        blocked, _, c = _clock(lambda: S.occluded(scene, buf[:k], look.shadow_bias_m, tfar))
        add("occlusion_test_checker_ms", c)
        K.apply_occlusion(lit, idx[:k], blocked, 3)
        k2, _, c = _clock(lambda: K.shadow_rays_between(rays, t, prim, tab.object, nrm, sun, w, buf, idx, lit))
        add("shadow_between_gather_ms", c)
        blocked2, _, c = _clock(lambda: S.occluded(scene, buf[:k2], look.shadow_bias_m, tfar))
        add("occlusion_test_between_ms", c)
        K.apply_occlusion(lit, idx[:k2], blocked2, 3)
        share("shadow_rays_per_pixel", (k + k2) / n)
        p = S._params(look, cam.fov_y / h, True, tab)
        a = tab.atlas
        out, ids, codes = np.empty((n, 3), np.uint8), np.empty(n, np.int32), lit.copy()
        # the shading pass also settles the shadow codes to 0/1 and writes the object ids
        _, _, c = _clock(lambda: K.shade(rays, t, prim, nrm, uvs, lit, p, tab.color, tab.material, tab.object,
                                         a.triangle_texture, a.triangle_uv, a.density, a.factors, a.texels, a.levels,
                                         a.n_levels, out, S._NO_LIN, ids))
        add("shading_kernel_ms", c)
        lin = np.empty((n, 3), np.float32)
        K.shade(rays, t, prim, nrm, uvs, codes, p, tab.color, tab.material, tab.object, a.triangle_texture,
                a.triangle_uv, a.density, a.factors, a.texels, a.levels, a.n_levels, S._NO_U8, lin, ids)
        pixels = np.empty(n, np.int64)
        m, _, c = _clock(lambda: K.find_edges(h, w, ids, prim, t, nrm, lit, lin, ADAPTIVE_CONTRAST, pixels))
        add("adaptive_find_edges_ms", c)
        share("adaptive_edge_pixel_share", m / n)
        f, up, right = (g(cam.yaw, cam.pitch) for g in (_geom().forward, _geom().up, _geom().right))
        ty = math.tan(cam.fov_y / 2)
        sub = np.empty((m * len(ADAPTIVE_OFFSETS), 6), np.float32)
        K.subsample_rays(pixels[:m], w, h, ADAPTIVE_OFFSETS, cam.position, f, up, right, cam.aspect * ty, ty, sub)
        centre = S.Trace(S._NO_U8, lin, ids, t, nrm, lit, prim)
        _, _, c = _clock(lambda: S.trace(scene, sub, look, True, cam.fov_y / h, True, linear=True, scratch="_aa",
                                         centres=(centre, pixels[:m], len(ADAPTIVE_OFFSETS), w)))
        add("adaptive_subsamples_ms", c)
        enc = np.empty((n, 3), np.uint8)
        _, _, c = _clock(lambda: K.encode(lin, enc))
        add("srgb_encode_lut_ms", c)
        import numexpr as ne

        # the shortcut the renderer used before: gamma 2 (a square root), fused by numexpr
        half, scale = np.float32(0.5), np.float32(255.0)
        _, _, c = _clock(lambda: ne.evaluate("sqrt(lin) * scale + half", out=np.empty((n, 3), np.float32),
                                             local_dict=dict(lin=lin, scale=scale, half=half)))
        add("gamma2_sqrt_numexpr_ms", c)
    return {name: float(np.median(v)) for name, v in steps.items()}


def _geom():
    from studykit import geometry

    return geometry


def _clip(frames: int, scene_name: str, workers: int, antialias: str) -> dict:
    proc = subprocess.run([sys.executable, "-c", _CLIP_CHILD, str(frames), scene_name, str(workers), antialias],
                          capture_output=True, text=True, timeout=7200)
    if proc.returncode != 0:
        from studykit.errors import RenderError

        raise RenderError(f"clip benchmark: the render subprocess failed: {proc.stderr.strip()[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _identical_with_workers(scene, n: int) -> tuple[bool, str]:
    from studykit.render import close_workers, iter_frames, linear_trajectory

    traj = linear_trajectory([-330.0, 110.0, -260.0], [22.0, 0.0, 18.0], (n - 1) / 30.0, math.radians(40),
                             math.radians(-18), yaw_rate=0.03)
    digests = []
    for workers in (1, 2):
        h = hashlib.sha256()
        for img in iter_frames(scene, traj, 30.0, (1280, 720), antialias="adaptive", workers=workers):
            h.update(img.tobytes())
        digests.append(h.hexdigest())
    close_workers()
    return digests[0] == digests[1], digests[0][:16]


def main(argv=None) -> int:
    import pandas as pd

    from benchmarks import write_csv
    from studykit.scene import example

    parser = argparse.ArgumentParser(prog="python -m benchmarks render", description=__doc__)
    parser.add_argument("--quick", action="store_true", help="fewer frames (a smoke run, not the reported numbers)")
    parser.add_argument("--scene", default="riverside")
    parser.add_argument("--frames", type=int, default=None, help="poses per setting (default 8; quick 2)")
    parser.add_argument("--clip-frames", type=int, default=None, help="plain clip length (default 300; quick 30)")
    parser.add_argument("--survey-frames", type=int, default=None,
                        help="anti-aliased survey clip length (default 900 = 30 s at 30 fps; quick 30)")
    parser.add_argument("--speedup-frames", type=int, default=None,
                        help="clip length of the 1- vs 2-worker speed-up (default 100; quick 16)")
    args = parser.parse_args(argv)
    n = args.frames or (2 if args.quick else 8)
    n_clip = args.clip_frames or (30 if args.quick else 300)
    n_survey = args.survey_frames or (30 if args.quick else 900)
    n_speedup = args.speedup_frames or (16 if args.quick else 100)

    rows = []

    def row(metric, value, unit, resolution="1280x720", shadows=True, target=None, meets=None, **extra):
        rows.append(dict(metric=metric, resolution=resolution, shadows=shadows, value=value, unit=unit, target=target,
                         meets=meets, **extra))

    load_before = os.getloadavg()[0]
    scene = example(args.scene)
    poses = _poses(n)
    _time_frames(scene, poses[:1], (320, 180), True, "adaptive")  # BVH, tables, kernels
    for res in ((1280, 720), (640, 360)):
        for shadows, aa in ((True, 1), (False, 1), (True, "adaptive")):
            frame_s, cast_s, frame_cpu, cast_cpu = _time_frames(scene, poses, res, shadows, aa)
            label = f"{res[0]}x{res[1]}"
            tag = "" if aa == 1 else "_adaptive_aa"
            ratio_cpu, ratio_wall = frame_cpu / cast_cpu, frame_s / cast_s
            plain720 = res == (1280, 720) and shadows and aa == 1
            row(f"fps_one_process{tag}", 1.0 / frame_s, "frames/s", label, shadows)
            row(f"frame_time{tag}", 1000 * frame_s, "ms", label, shadows)
            row(f"frame_cpu_time{tag}", 1000 * frame_cpu, "ms", label, shadows)
            row(f"primary_cast_time{tag}", 1000 * cast_s, "ms", label, shadows)
            row(f"primary_cast_cpu_time{tag}", 1000 * cast_cpu, "ms", label, shadows)
            row(f"frame_over_primary_cast_cpu{tag}", ratio_cpu, "x", label, shadows,
                _TARGET_RATIO if plain720 else None, (ratio_cpu <= _TARGET_RATIO) if plain720 else None)
            row(f"frame_over_primary_cast_wall{tag}", ratio_wall, "x", label, shadows)
            print(f"{label:>9} shadows={'on ' if shadows else 'off'} aa={aa!s:8} {1 / frame_s:5.2f} fps  frame "
                  f"{1000 * frame_s:6.1f} ms wall / {1000 * frame_cpu:6.1f} ms CPU;  primary cast {1000 * cast_s:6.1f} / "
                  f"{1000 * cast_cpu:6.1f} ms;  ratio CPU {ratio_cpu:4.2f}  wall {ratio_wall:4.2f}", flush=True)
    # as in a frame worker: kernels and casts on one thread (no thread wake-ups or spinning)
    for aa in (1, "adaptive"):
        frame_s, cast_s, frame_cpu, cast_cpu = _time_frames(scene, poses, (1280, 720), True, aa, one_thread=True)
        tag = "_1thread" if aa == 1 else "_adaptive_aa_1thread"
        ratio_cpu = frame_cpu / cast_cpu
        row(f"frame_cpu_time{tag}", 1000 * frame_cpu, "ms")
        row(f"primary_cast_cpu_time{tag}", 1000 * cast_cpu, "ms")
        row(f"frame_over_primary_cast_cpu{tag}", ratio_cpu, "x", target=_TARGET_RATIO if aa == 1 else None,
            meets=(ratio_cpu <= _TARGET_RATIO) if aa == 1 else None)
        print(f" 1280x720 shadows=on  aa={aa!s:8} one thread: frame {1000 * frame_cpu:6.1f} ms CPU; primary cast "
              f"{1000 * cast_cpu:6.1f} ms CPU; ratio {ratio_cpu:4.2f}", flush=True)
    prof = _profile(scene, poses[: max(2, n // 2)])
    for name, value in prof.items():
        unit = "ms" if name.endswith("_ms") else "share"
        row(f"profile_{name[:-3] if unit == 'ms' else name}", value, unit)
    print("where a 720p frame's CPU time goes (median ms):",
          {k: round(v, 1) if k.endswith("_ms") else round(v, 3) for k, v in prof.items()}, flush=True)
    same, digest = _identical_with_workers(scene, 4 if args.quick else 8)
    row("frames_identical_1_vs_2_workers", float(same), "bool", target=1.0, meets=same, sha256_prefix=digest)
    print(f"frames with 1 and 2 workers identical: {same}", flush=True)

    clip = _clip(n_clip, args.scene, 2, "1")
    fps = clip["frames"] / clip["wall_s"]
    row("clip_fps_2_workers_with_encoding", fps, "frames/s", target=_TARGET_FPS_720_SHADOWS,
        meets=fps >= _TARGET_FPS_720_SHADOWS, frames=clip["frames"])
    row("clip_cpu_time_per_frame", 1000 * (clip["parent_cpu_s"] + clip["children_cpu_s"]) / clip["frames"], "ms",
        frames=clip["frames"])
    row("clip_peak_pss_total", clip["peak_pss_total_mb"], "MB", target=_TARGET_PEAK_MB,
        meets=clip["peak_pss_total_mb"] <= _TARGET_PEAK_MB, frames=clip["frames"])
    row("clip_peak_rss_total", clip["peak_total_mb"], "MB", frames=clip["frames"])
    row("clip_peak_rss_parent", clip["peak_parent_mb"], "MB", frames=clip["frames"])
    row("clip_peak_rss_one_worker", clip["peak_worker_mb"], "MB", frames=clip["frames"])
    print(f"clip {clip['frames']} frames 1280x720 shadows, 2 workers: {fps:.2f} fps with encoding, CPU "
          f"{clip['parent_cpu_s'] + clip['children_cpu_s']:.0f} s, peak memory of parent+workers+ffmpeg: PSS "
          f"{clip['peak_pss_total_mb']:.0f} MB, RSS {clip['peak_total_mb']:.0f} MB", flush=True)
    # the 2-worker speed-up over workers=1 (this process alone, its kernels and casts on every
    # core), on a shorter clip; the 2 workers start their pool in it
    fps_by_workers = {}
    for workers, name in ((1, "1_process"), (2, "2_workers")):
        sp = _clip(n_speedup, args.scene, workers, "1")
        fps_by_workers[workers] = sp["frames"] / sp["wall_s"]
        row(f"speedup_clip_fps_{name}", fps_by_workers[workers], "frames/s", frames=sp["frames"])
        row(f"speedup_clip_cpu_time_per_frame_{name}", 1000 * (sp["parent_cpu_s"] + sp["children_cpu_s"]) / sp["frames"],
            "ms", frames=sp["frames"])
    row("speedup_2_workers_over_1_process", fps_by_workers[2] / fps_by_workers[1], "x", frames=n_speedup)
    print(f"clip {n_speedup} frames: 1 process {fps_by_workers[1]:.2f} fps, 2 workers {fps_by_workers[2]:.2f} fps "
          f"(speed-up {fps_by_workers[2] / fps_by_workers[1]:.2f}x)", flush=True)
    survey = _clip(n_survey, args.scene, 2, "adaptive")
    target = _TARGET_SURVEY_CLIP_S * n_survey / 900.0
    row("survey_clip_adaptive_aa_wall", survey["wall_s"], "s", target=target, meets=survey["wall_s"] <= target,
        frames=survey["frames"])
    row("survey_clip_cpu_time", survey["parent_cpu_s"] + survey["children_cpu_s"], "s", frames=survey["frames"])
    row("survey_clip_peak_pss_total", survey["peak_pss_total_mb"], "MB", frames=survey["frames"])
    row("survey_clip_peak_rss_total", survey["peak_total_mb"], "MB", frames=survey["frames"])
    print(f"survey clip {survey['frames']} frames adaptive AA, 2 workers: {survey['wall_s']:.0f} s wall "
          f"(CPU {survey['parent_cpu_s'] + survey['children_cpu_s']:.0f} s), peak RSS {survey['peak_total_mb']:.0f} MB",
          flush=True)
    # the machine is shared: say how busy it was (2 cores; a load of 2 means both busy)
    for when, value in (("before", load_before), ("after", os.getloadavg()[0])):
        row(f"load_average_1min_{when}", value, "", "", None)
    row("cores", float(os.cpu_count() or 0), "", "", None)
    table = pd.DataFrame(rows)
    table.insert(0, "scene", args.scene)
    table.insert(1, "poses", n)
    print(table.to_string(index=False, float_format=lambda x: f"{x:.2f}"))
    path = write_csv(table, "render")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
