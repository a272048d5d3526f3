"""Benchmark of target identification (paper §5) on the boxes people draw (issue 14).

Shots are generated in procedural cities (:func:`studykit.scene.city`) the library's tests and
tuning never used (seeds 100–103 by default; the earlier benchmark used 0–3). Every keyframe
frames one known landmark (tower, water tower, church, bridge, hill, old tree) from a random
direction 10–35° above it, at a size of 35–70 % of the image height, with the landmark's
centre on a random rule-of-thirds intersection (± 0.05); keyframes are kept only when the
camera is in free air, at least 70 % of sampled landmark vertices are unoccluded and the
landmark's cylinder is fully inside the image.

Each user box is the bounding box of the landmark's *visible* pixels (object-id render,
:func:`studykit.render.render_ids`), each edge then moved uniformly within ± 10 % of the box
size (``--jitter``, seeded) — what a person draws around what they see. Optional reference
boxes (``--boxes center saliency``): the paper's central third, and the salient box of the
rendered image.

Each box set is identified in the scene as it is (``ids``: per-triangle object ids and the
object table) and in an id-less view of the same mesh (``no-ids``: what a photogrammetry mesh
gives — no ids, no object kinds, ground found geometrically), with both assignment rules
(``box``, default; ``paper``: nearest to the centre ray) and each cylinder ``extent``
(``hits``: the paper's cylinder around the box hits; ``auto``: the whole object with ids, the
cylinder completed from every keyframe and extra views without; see
:mod:`studykit.identify.extent`). Ray spacing is the same in both scenes (the city's default).

Per keyframe: *IoU* = exact volume IoU between the assigned cylinder and the landmark's true
bounding cylinder (``Scene.bounding_cylinder``), 0 when the keyframe got no target;
*correct* = IoU ≥ 0.5 (the assignment found the landmark and its extent). Targets (issue 14):
visible boxes ≥ 95 % correct with ids, ≥ 90 % without, median IoU ≥ 0.8.

``python -m benchmarks identify [--shots N] [--seeds ...] [--tag T]`` prints the summary and
writes ``reports/bench/identify<T>.csv`` (summary, with wall/CPU time and load) and
``identify<T>_keyframes.csv`` (per keyframe). The seeds 100–103 were also used to develop the
completion without ids; ``--seeds 200 201 202 203 --tag _seeds200`` and ``300…303 --tag
_seeds300`` are the held-out checks.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import time
import warnings

import numpy as np

from . import write_csv

__all__ = ["BenchShot", "IdlessScene", "frame_landmark", "make_shots", "run", "summarise", "table", "main"]

FOV_Y = math.radians(50.0)
CENTRE = (0.0, 0.0)
THIRDS = ((-1 / 3, 1 / 3), (1 / 3, 1 / 3), (-1 / 3, -1 / 3), (1 / 3, -1 / 3))
SEEDS = (100, 101, 102, 103)
BOX_METHODS = ("visible", "center", "saliency")
RULES = ("box", "paper")
EXTENTS = ("hits", "auto")
SCENES = ("ids", "no-ids")
#: correct = IoU with the true cylinder at least this (issue 14)
CORRECT_IOU = 0.5


@dataclasses.dataclass(frozen=True)
class BenchShot:
    """A generated shot with its ground truth: ``landmarks`` (K,) object ids and
    ``truth_boxes`` (K,) boxes around each landmark's visible pixels."""

    seed: int
    shot: object
    landmarks: tuple[int, ...]
    truth_boxes: tuple[tuple[float, float, float, float], ...]


class IdlessScene:
    """The same mesh without object ids or object table (a photogrammetry mesh's view):
    ``cast`` reports object id −1 everywhere; ``vertices`` stay for the scene scale."""

    def __init__(self, scene):
        self._scene = scene
        self.vertices = scene.vertices
        self.name = f"{scene.name} (no ids)"

    def cast(self, origins, directions):
        hits = self._scene.cast(origins, directions)
        return dataclasses.replace(hits, object_id=np.full(len(hits.distance), -1, dtype=int))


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


def frame_landmark(scene, landmark: int, rng, resolution, attempts: int = 40, points=(CENTRE, *THIRDS)):
    """A keyframe framing ``landmark`` with its centre near one of ``points`` (screen
    coordinates; see the module docstring) and the screen box around its visible pixels, or
    None after ``attempts`` rejected random placements."""
    from studykit.geometry import forward
    from studykit.identify import pixel_box_to_screen, projected_box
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
        point = points[rng.integers(len(points))]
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
        truth = pixel_box_to_screen(cols.min(), rows.min(), cols.max() - cols.min() + 1, rows.max() - rows.min() + 1, resolution)
        return kf, truth
    return None


def make_shots(n_shots: int = 24, seeds=SEEDS, resolution=(320, 180), keyframes: int = 3, seed: int = 7, points=THIRDS):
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
            got = frame_landmark(scene, lm, rng, resolution, points=points)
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


def _boxes(bs: BenchShot, scene, method: str, rng, jitter: float):
    from studykit.identify import center_box, jitter_box, propose_box
    from studykit.render import render_frame

    shot = bs.shot
    if method == "center":
        return [center_box()] * len(shot.keyframes)
    if method == "visible":
        return [jitter_box(b, jitter, rng, distribution="uniform") for b in bs.truth_boxes]
    out = []
    for kf in shot.keyframes:
        img = render_frame(scene, kf.position, kf.yaw, kf.pitch, shot.fov_y, shot.resolution)
        out.append(propose_box(img, "spectral", share=0.5))
    return out


def _evaluate(bs: BenchShot, scene, view, boxes, spacing: float, labels: dict) -> list[dict]:
    from studykit.errors import IdentifyError
    from studykit.identify import cylinder_iou, identify

    t0 = time.perf_counter()
    error = ""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = identify(bs.shot, view, boxes, assign=labels["rule"], extent=labels["extent"], spacing=spacing, on_missing="warn")
        targets = [kf.target for kf in res.shot.keyframes]
    except IdentifyError as exc:
        targets = [None] * len(boxes)
        error = str(exc)
    seconds = time.perf_counter() - t0
    rows = []
    for i, (lm, tgt) in enumerate(zip(bs.landmarks, targets)):
        truth = scene.bounding_cylinder(lm)
        iou = cylinder_iou(tgt, truth) if tgt is not None else 0.0
        rows.append(
            {
                "shot": bs.shot.shot_id,
                "city_seed": bs.seed,
                "keyframe": i,
                "landmark": scene.object(lm).name,
                **labels,
                "correct": bool(iou >= CORRECT_IOU),
                "iou": iou,
                "object_right": bool(tgt is not None and tgt.object_id == lm),
                "radius_ratio": tgt.radius / truth.radius if tgt is not None else math.nan,
                "height_ratio": tgt.height / truth.height if tgt is not None else math.nan,
                "seconds_per_shot": seconds,
                "error": error,
            }
        )
    return rows


def run(n_shots: int = 24, seeds=SEEDS, resolution=(320, 180), jitter: float = 0.1, seed: int = 7,
        box_methods=("visible",), rules=RULES, extents=EXTENTS, scenes=SCENES, progress: bool = True):
    """Run the benchmark; returns the per-keyframe table (pandas DataFrame)."""
    import pandas as pd
    from tqdm import tqdm

    from studykit.identify import default_spacing

    shots, cities = make_shots(n_shots, seeds, resolution, seed=seed)
    rng = np.random.default_rng(seed + 1)
    views = {s: {"ids": c, "no-ids": IdlessScene(c)} for s, c in cities.items()}
    spacing = {s: default_spacing(c) for s, c in cities.items()}
    rows = []
    bar = tqdm(total=len(shots) * len(box_methods), desc="identify bench", disable=not progress)
    for bs in shots:
        city = cities[bs.seed]
        for method in box_methods:
            boxes = _boxes(bs, city, method, rng, jitter)
            for kind in scenes:
                for rule in rules:
                    for extent in extents:
                        labels = {"boxes": method, "scene": kind, "rule": rule, "extent": extent}
                        rows.extend(_evaluate(bs, city, views[bs.seed][kind], boxes, spacing[bs.seed], labels))
            bar.update(1)
    bar.close()
    return pd.DataFrame(rows)


def summarise(details):
    """Summary per box method, scene kind, rule and extent: keyframes, share correct
    (IoU ≥ 0.5), median/mean IoU, share with the right object."""
    g = details.groupby(["boxes", "scene", "rule", "extent"], sort=False)
    return g.agg(
        keyframes=("correct", "size"),
        correct=("correct", "mean"),
        median_iou=("iou", "median"),
        mean_iou=("iou", "mean"),
        object_right=("object_right", "mean"),
        median_radius_ratio=("radius_ratio", "median"),
        median_height_ratio=("height_ratio", "median"),
        failed_shots=("error", lambda s: int((s != "").sum())),
        seconds_per_shot=("seconds_per_shot", "mean"),
    ).reset_index()


def table(n_shots: int = 24, **kw):
    """``(summary, details)`` DataFrames — the notebook's entry point."""
    details = run(n_shots, **kw)
    return summarise(details), details


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks identify", description=__doc__.split("\n\n")[0])
    parser.add_argument("--shots", type=int, default=24, help="number of shots (default 24)")
    parser.add_argument("--seeds", type=int, nargs="+", default=list(SEEDS), help="city seeds (default 100-103)")
    parser.add_argument("--jitter", type=float, default=0.1, help="box edge jitter, share of the box size (uniform ±)")
    parser.add_argument("--width", type=int, default=320, help="keyframe image width px (height = 9/16)")
    parser.add_argument("--boxes", nargs="+", default=["visible"], choices=BOX_METHODS, help="box sets (default visible)")
    parser.add_argument("--extents", nargs="+", default=list(EXTENTS), help=f"cylinder extents (default {list(EXTENTS)})")
    parser.add_argument("--tag", default="", help="suffix of the CSV names (identify<tag>.csv), e.g. for other seeds")
    args = parser.parse_args(argv)
    import pandas as pd

    res = (args.width, args.width * 9 // 16)
    wall0, cpu0 = time.perf_counter(), time.process_time()
    summary, details = table(args.shots, seeds=tuple(args.seeds), resolution=res, jitter=args.jitter,
                             box_methods=tuple(args.boxes), extents=tuple(args.extents))
    summary["wall_s_total"] = time.perf_counter() - wall0
    summary["cpu_s_total"] = time.process_time() - cpu0
    summary["load_1min"] = os.getloadavg()[0]
    with pd.option_context("display.width", 200, "display.max_columns", 30):
        print(summary.to_string(index=False, float_format=lambda x: f"{x:.3f}"))
        print("\nper landmark (visible boxes, box rule, auto extent: the defaults):")
        sel = details[(details.boxes == "visible") & (details.rule == "box") & (details.extent == details.extent.iloc[-1])]
        print(sel.groupby(["scene", "landmark"]).agg(n=("correct", "size"), correct=("correct", "mean"),
                                                     median_iou=("iou", "median")).to_string(float_format=lambda x: f"{x:.3f}"))
    summary.insert(0, "city_seeds", " ".join(str(x) for x in args.seeds))
    write_csv(summary, f"identify{args.tag}")
    write_csv(details, f"identify{args.tag}_keyframes")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
