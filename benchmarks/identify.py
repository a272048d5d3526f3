"""Benchmark of target identification (paper §5): which 2D box leads to the right 3D target?

Shots are generated in procedural cities (:func:`studykit.scene.city`, several seeds). Every
keyframe frames one known landmark (tower, water tower, church, bridge, hill, old tree)
from a random direction 10–35° above it, at a size of 35–70 % of the image height, with
the landmark's centre at a random compositional point (centre or a rule-of-thirds
intersection, ± 0.05); keyframes are kept only when the camera is in free air, at least
70 % of sampled landmark vertices are unoccluded and the landmark's cylinder is fully inside
the image. Three ways of choosing each keyframe's 2D box are compared:

- ``center``: the paper's baseline, the central third of the image;
- ``saliency``: the salient box (spectral-residual saliency with centre prior, 50 % of the
  mass) of the rendered keyframe image, without refinement;
- ``refined``: a simulated user's refinement — the box around the landmark's visible pixels
  (id buffer), each edge moved by Gaussian noise of ``noise`` × the box size (seeded).

Each is run with both segmentations (``dbscan``: the paper's; ``dbscan+ids``: regrouped by
the scene's object ids, the default) and both assignment rules (``box``: centre-weighted
vote of the box's hits, the default; ``paper``: cylinder nearest the centre ray). Metrics per keyframe: *correct* when the assigned cylinder's cluster
consists mostly of hits on the landmark; *IoU* the exact volume IoU between the fitted
cylinder and the landmark's true bounding cylinder (``Scene.bounding_cylinder``), 0 when the
keyframe got no target or a wrong one. Targets (issue 4): refined boxes ≥ 95 % correct and
median IoU ≥ 0.7.

``python -m benchmarks identify [--shots N] [--seeds ...]`` prints the summary and
writes ``reports/bench/identify.csv`` (summary) and ``identify_keyframes.csv`` (per keyframe).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
import warnings

import numpy as np

from . import write_csv

__all__ = ["BenchShot", "frame_landmark", "make_shots", "run", "summarise", "table", "main"]

FOV_Y = math.radians(50.0)
_POINTS = [(0.0, 0.0), (-1 / 3, 1 / 3), (1 / 3, 1 / 3), (-1 / 3, -1 / 3), (1 / 3, -1 / 3)]
BOX_METHODS = ("center", "saliency", "refined")
RULES = ("box", "paper")
#: segmentation: DBSCAN alone (the paper) or DBSCAN regrouped by the scene's object ids
SEGMENTS = {"dbscan": False, "dbscan+ids": True}


@dataclasses.dataclass(frozen=True)
class BenchShot:
    """A generated shot with its ground truth: ``landmarks`` (K,) object ids and
    ``truth_boxes`` (K,) boxes around each landmark's visible pixels."""

    seed: int
    shot: object
    landmarks: tuple[int, ...]
    truth_boxes: tuple[tuple[float, float, float, float], ...]


def _aim(position, target, screen, fov_y, aspect, iterations: int = 8):
    """Yaw, pitch (rad) that put world point ``target`` at screen point ``screen``."""
    from studykit.geometry import project_world, yaw_pitch_from_direction

    yaw, pitch = (float(a) for a in yaw_pitch_from_direction(np.asarray(target) - np.asarray(position)))
    tx = math.tan(fov_y / 2) * aspect
    ty = math.tan(fov_y / 2)
    for _ in range(iterations):
        u, v, _ = project_world(np.asarray(target, float), position, yaw, pitch, fov_y, aspect)
        # d(u)/d(yaw) ≈ 1/tx and d(v)/d(pitch) ≈ −1/ty near the centre
        yaw += (float(u) - screen[0]) * math.atan(tx) * 0.9
        pitch -= (float(screen[1]) - float(v)) * math.atan(ty) * 0.9
    return yaw, pitch


def _free_air(scene, position) -> bool:
    """The camera is not inside or under geometry: a ray down from 2 km above hits nothing
    before reaching it, and it is at least 5 m above the ground."""
    top = np.array([[position[0], 2000.0, position[2]]])
    hit = scene.cast(top, np.array([[0.0, -1.0, 0.0]]))
    return bool(hit.distance[0] > 2000.0 - position[1] + 5.0)


def _visible_share(scene, position, landmark: int, rng, n: int = 150) -> float:
    verts = scene.object_vertices(landmark)
    pts = verts[rng.choice(len(verts), size=min(n, len(verts)), replace=False)]
    d = pts - position
    dist = np.linalg.norm(d, axis=1)
    hits = scene.cast(np.broadcast_to(position, d.shape).copy(), d / dist[:, None])
    ok = (hits.object_id == landmark) | (hits.distance >= dist - 0.5)
    return float(np.mean(ok))


def frame_landmark(scene, landmark: int, rng, resolution, attempts: int = 40):
    """A keyframe framing ``landmark`` (see the module docstring) and the screen box around
    its visible pixels, or None after ``attempts`` rejected random placements."""
    from studykit.geometry import forward
    from studykit.identify import projected_box
    from studykit.render import cylinder_box_points, render_ids
    from studykit.shot import Keyframe

    cyl = scene.bounding_cylinder(landmark)
    aspect = resolution[0] / resolution[1]
    for _ in range(attempts):
        share = rng.uniform(0.35, 0.7)
        extent = max(cyl.height, 2.0 * cyl.radius / aspect)
        dist = extent / (2.0 * math.tan(share * FOV_Y / 2.0)) + cyl.radius
        elev = math.radians(rng.uniform(10.0, 35.0))
        azim = rng.uniform(0.0, 2.0 * math.pi)
        f = forward(azim, -elev)
        pos = cyl.center - dist * f
        if not _free_air(scene, pos):
            continue
        point = _POINTS[rng.integers(len(_POINTS))]
        screen = (point[0] + rng.uniform(-0.05, 0.05), point[1] + rng.uniform(-0.05, 0.05))
        yaw, pitch = _aim(pos, cyl.center, screen, FOV_Y, aspect)
        if not math.radians(-89.0) <= pitch <= math.radians(29.0):
            continue
        kf = Keyframe(position=pos, yaw=yaw, pitch=pitch)
        box = projected_box(cylinder_box_points(cyl), kf, FOV_Y, aspect)
        if box is None or min(box) < -0.97 or max(box) > 0.97:
            continue
        if _visible_share(scene, pos, landmark, rng) < 0.7:
            continue
        ids = render_ids(scene, pos, yaw, pitch, FOV_Y, resolution)
        rows, cols = np.nonzero(ids == landmark)
        if len(rows) < 30:
            continue
        from studykit.identify import pixel_box_to_screen

        truth = pixel_box_to_screen(cols.min(), rows.min(), cols.max() - cols.min() + 1, rows.max() - rows.min() + 1, resolution)
        return kf, truth
    return None


def make_shots(n_shots: int = 24, seeds=(0, 1, 2, 3), resolution=(320, 180), keyframes: int = 3, seed: int = 7):
    """``n_shots`` :class:`BenchShot` s spread over the cities of ``seeds``; each shot has
    ``keyframes`` keyframes framing one or two landmarks (deterministic in ``seed``)."""
    from studykit.scene import city
    from studykit.shot import Shot

    rng = np.random.default_rng(seed)
    scenes = {s: city(s) for s in seeds}
    out = []
    j = 0
    while len(out) < n_shots:
        s = seeds[j % len(seeds)]
        j += 1
        scene = scenes[s]
        marks = list(scene.landmarks())
        chosen = rng.choice(marks, size=2, replace=False)
        plan = [int(chosen[0])] * (keyframes - keyframes // 2) + [int(chosen[1])] * (keyframes // 2)
        if rng.random() < 0.3:
            plan = [int(chosen[0])] * keyframes
        kfs, truths = [], []
        for lm in plan:
            got = frame_landmark(scene, lm, rng, resolution)
            if got is None:
                break
            kfs.append(got[0])
            truths.append(got[1])
        if len(kfs) != len(plan):
            continue
        shot = Shot(keyframes=tuple(kfs), scene=f"city-{s}", fov_y=FOV_Y, resolution=resolution, shot_id=f"bench-{len(out):02d}")
        out.append(BenchShot(seed=s, shot=shot, landmarks=tuple(plan), truth_boxes=tuple(truths)))
        if j > 50 * n_shots:
            raise RuntimeError("identify bench: could not place enough keyframes; the city parameters changed?")
    return out, scenes


def _boxes(bs: BenchShot, scene, method: str, rng, noise: float):
    from studykit.identify import center_box, jitter_box, propose_box
    from studykit.render import render_frame

    shot = bs.shot
    if method == "center":
        return [center_box()] * len(shot.keyframes)
    if method == "refined":
        return [jitter_box(b, noise, rng) for b in bs.truth_boxes]
    out = []
    for kf in shot.keyframes:
        img = render_frame(scene, kf.position, kf.yaw, kf.pitch, shot.fov_y, shot.resolution)
        out.append(propose_box(img, "spectral", share=0.5))
    return out


def _evaluate(bs: BenchShot, scene, boxes, method: str, segment: str, split: bool, rule: str) -> list[dict]:
    from studykit.errors import IdentifyError
    from studykit.identify import cylinder_iou, identify

    t0 = time.perf_counter()
    error = ""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = identify(bs.shot, scene, boxes, assign=rule, object_ids=split, on_missing="warn")
        targets = [kf.target for kf in res.shot.keyframes]
        shares = res.report()["object_share"].tolist()
    except IdentifyError as exc:
        targets = [None] * len(boxes)
        shares = [math.nan] * len(boxes)
        error = str(exc)
    seconds = time.perf_counter() - t0
    rows = []
    for i, (lm, tgt) in enumerate(zip(bs.landmarks, targets)):
        truth = scene.bounding_cylinder(lm)
        correct = tgt is not None and tgt.object_id == lm
        rows.append(
            {
                "shot": bs.shot.shot_id,
                "city_seed": bs.seed,
                "keyframe": i,
                "landmark": scene.object(lm).name,
                "box_method": method,
                "segment": segment,
                "rule": rule,
                "correct": bool(correct),
                "iou": cylinder_iou(tgt, truth) if correct else 0.0,
                "iou_any": cylinder_iou(tgt, truth) if tgt is not None else 0.0,
                "assigned": scene.object(tgt.object_id).name if tgt is not None and tgt.object_id is not None else "",
                "object_share": shares[i],
                "seconds_per_shot": seconds,
                "error": error,
            }
        )
    return rows


def run(n_shots: int = 24, seeds=(0, 1, 2, 3), resolution=(320, 180), noise: float = 0.1, seed: int = 7, progress: bool = True):
    """Run the benchmark; returns the per-keyframe table (pandas DataFrame)."""
    import pandas as pd
    from tqdm import tqdm

    shots, scenes = make_shots(n_shots, seeds, resolution, seed=seed)
    rng = np.random.default_rng(seed + 1)
    rows = []
    bar = tqdm(total=len(shots) * len(BOX_METHODS), desc="identify bench", disable=not progress)
    for bs in shots:
        scene = scenes[bs.seed]
        for method in BOX_METHODS:
            boxes = _boxes(bs, scene, method, rng, noise)
            for segment, split in SEGMENTS.items():
                for rule in RULES:
                    rows.extend(_evaluate(bs, scene, boxes, method, segment, split, rule))
            bar.update(1)
    bar.close()
    return pd.DataFrame(rows)


def summarise(details):
    """Summary per box method and rule: keyframes, accuracy, median/mean IoU."""
    g = details.groupby(["box_method", "segment", "rule"], sort=False)
    out = g.agg(
        keyframes=("correct", "size"),
        accuracy=("correct", "mean"),
        median_iou=("iou", "median"),
        mean_iou=("iou", "mean"),
        median_iou_correct=("iou", lambda s: float(np.median(s[details.loc[s.index, "correct"]])) if details.loc[s.index, "correct"].any() else math.nan),
        failed_shots=("error", lambda s: int((s != "").sum())),
        seconds_per_shot=("seconds_per_shot", "mean"),
    ).reset_index()
    return out


def table(n_shots: int = 24, **kw):
    """``(summary, details)`` DataFrames — the notebook's entry point."""
    details = run(n_shots, **kw)
    return summarise(details), details


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks identify", description=__doc__.split("\n\n")[0])
    parser.add_argument("--shots", type=int, default=24, help="number of shots (default 24)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3], help="city seeds")
    parser.add_argument("--noise", type=float, default=0.1, help="refinement noise, share of the box size")
    parser.add_argument("--width", type=int, default=320, help="keyframe image width px (height = 9/16)")
    args = parser.parse_args(argv)
    import pandas as pd

    res = (args.width, args.width * 9 // 16)
    summary, details = table(args.shots, seeds=tuple(args.seeds), resolution=res, noise=args.noise)
    with pd.option_context("display.width", 160, "display.max_columns", 20):
        print(summary.to_string(index=False, float_format=lambda x: f"{x:.3f}"))
        print("\nper landmark (refined boxes, dbscan+ids, box rule: the defaults):")
        sel = details[(details.box_method == "refined") & (details.rule == "box") & (details.segment == "dbscan+ids")]
        print(sel.groupby("landmark").agg(n=("correct", "size"), accuracy=("correct", "mean"), median_iou=("iou", "median")).to_string(float_format=lambda x: f"{x:.3f}"))
    write_csv(summary, "identify")
    write_csv(details, "identify_keyframes")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
