"""Benchmark shots placed in the example scenes, for scene-aware planning (issue 12):
``data/benchmarks-scene/*.json``.

Two kinds, half of the shots each, alternating between the example scenes (``riverside``,
``oldtown``), all randomness from one ``numpy`` generator seeded with ``seed`` and the shot
number:

* ``through`` — the straight line between the two keyframes runs *through* a building (the
  "obstacle"): a building at least 15 m tall is drawn, the keyframes sit on opposite sides
  of it, 25–60 m from its centre, below its roof (40–80 % of its height); the camera frames a
  landmark (or the tallest building) in sight from both keyframes;
* ``occluded`` — both keyframes see the target, but along the straight line between them the
  target is hidden behind another object from part of the path: a target is drawn from the
  landmarks and tall buildings, keyframes on an arc 60–140 m around it, 8–30 m above the
  ground, sweeping 40–120°; the shot is kept when at least one of 15 points of the straight
  line between them sees more than half of the target hidden.

Every keyframe is at least ``clearance_m + 2`` m from the scene (exact distances), sees its
target with at most 20 % of the cylinder's samples hidden
(:func:`studykit.metrics.scene.keyframe_occlusion`), and looks at the target's centre. The
target is the object's bounding cylinder (``metadata["truth_object_ids"]`` as in the example
study, so :func:`studykit.datasets.example_study.with_true_targets` applies).

Run ``python -m studykit.datasets.scene_shots --out data/benchmarks-scene`` to regenerate.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ..errors import StudykitError
from ..geometry import yaw_pitch_from_direction
from ..metrics.scene import keyframe_occlusion
from ..scene import distance as sd
from ..scene import example
from ..shot import Keyframe, Shot
from ._shot_files import load_shots, write_shots

__all__ = ["KINDS", "SCENES", "DEFAULT_SEED", "generate", "write", "load", "default_directory", "main"]

KINDS = ("through", "occluded")
SCENES = ("riverside", "oldtown")
DEFAULT_SEED = 12
_CLEARANCE_M = 4.0
_TARGET_KINDS = ("tower", "water_tower", "church", "bridge")


def default_directory() -> Path:
    return Path(__file__).resolve().parents[2] / "data" / "benchmarks-scene"


def _targets(scene) -> list[int]:
    ids = [oid for oid in scene.landmarks() if scene.object(oid).kind in _TARGET_KINDS]
    buildings = scene.object_ids("building")
    tall = sorted(buildings, key=lambda o: -float(np.ptp(scene.object_vertices(o)[:, 1])))[:8]
    return ids + tall


def _keyframe(scene, position, oid) -> Keyframe | None:
    """A keyframe at ``position`` looking at the object's cylinder centre, or None when it is
    too close to the scene or does not see the target."""
    if sd.signed_distance(scene, position)[0] < _CLEARANCE_M + 2.0:
        return None
    target = scene.bounding_cylinder(oid)
    yaw, pitch = yaw_pitch_from_direction(target.center - position)
    if not np.radians(-85) <= pitch <= np.radians(25):
        return None
    kf = Keyframe(position=position, yaw=float(yaw), pitch=float(pitch), target=target)
    probe = Shot(keyframes=(kf, kf.replace(position=np.asarray(position) + [0.0, 1.0, 0.0])), shot_id="probe")
    if keyframe_occlusion(probe, scene)[0] > 0.2:
        return None
    return kf


def _through(scene, rng, ids) -> tuple[list, list[int]] | None:
    buildings = [o for o in scene.object_ids("building") if np.ptp(scene.object_vertices(o)[:, 1]) >= 15.0]
    obstacle = int(rng.choice(buildings))
    lo, hi = scene.bounding_box(obstacle)
    centre = (lo + hi) / 2
    a = rng.uniform(0, 2 * np.pi)
    dist = rng.uniform(25.0, 60.0, 2)
    y = lo[1] + rng.uniform(0.4, 0.8) * (hi[1] - lo[1])
    p0 = np.array([centre[0] + dist[0] * np.cos(a), y, centre[2] + dist[0] * np.sin(a)])
    p1 = np.array([centre[0] - dist[1] * np.cos(a), y, centre[2] - dist[1] * np.sin(a)])
    line = p0 + np.linspace(0, 1, 41)[:, None] * (p1 - p0)
    if sd.signed_distance(scene, line).min() >= 0:
        return None
    oid = int(rng.choice([i for i in ids if i != obstacle]))
    kfs = [_keyframe(scene, p, oid) for p in (p0, p1)]
    return (kfs, [oid, oid]) if all(k is not None for k in kfs) else None


def _occluded(scene, rng, ids) -> tuple[list, list[int]] | None:
    oid = int(rng.choice(ids))
    target = scene.bounding_cylinder(oid)
    r = rng.uniform(60.0, 140.0)
    a0 = rng.uniform(0, 2 * np.pi)
    sweep = np.radians(rng.uniform(40.0, 120.0)) * rng.choice([-1.0, 1.0])
    pts = []
    for a in (a0, a0 + sweep):
        xz = target.center[[0, 2]] + r * np.array([np.cos(a), np.sin(a)])
        ground = scene.ground_height(xz[0], xz[1])
        ground = 0.0 if not np.isfinite(ground) else float(ground)
        pts.append(np.array([xz[0], ground + rng.uniform(8.0, 30.0), xz[1]]))
    kfs = [_keyframe(scene, p, oid) for p in pts]
    if any(k is None for k in kfs):
        return None
    from ..metrics.scene import hidden_fraction

    line = pts[0] + np.linspace(0, 1, 15)[:, None] * (pts[1] - pts[0])
    hidden = hidden_fraction(scene, line, np.tile(target.vector, (len(line), 1)))
    return (kfs, [oid, oid]) if hidden.max() > 0.5 else None


def _one(index: int, seed: int, scenes: dict, max_tries: int = 600) -> Shot:
    kind = KINDS[index % 2]
    name = SCENES[(index // 2) % 2]
    scene = scenes[name]
    rng = np.random.default_rng([seed, index])
    ids = _targets(scene)
    for _ in range(max_tries):
        got = (_through if kind == "through" else _occluded)(scene, rng, ids)
        if got is None:
            continue
        kfs, truth = got
        return Shot(
            keyframes=tuple(kfs),
            shot_id=f"scene-{index:02d}-{kind}-{name}",
            scene=name,
            participant="synthetic",
            metadata={
                "generator": "studykit.datasets.scene_shots",
                "seed": int(seed),
                "kind": kind,
                "truth_object_ids": truth,
                "truth_object_names": [scene.object(o).name for o in truth],
            },
        )
    raise StudykitError(f"scene_shots: no {kind!r} shot in scene {name!r} after {max_tries} attempts (seed {seed}, shot {index})")


def generate(n: int = 12, seed: int = DEFAULT_SEED) -> list[Shot]:
    """``n`` shots (see the module docstring), alternating kind and scene."""
    scenes = {name: example(name) for name in SCENES}
    return [_one(i, seed, scenes) for i in range(n)]


def write(shots: list[Shot], directory: Path | str) -> list[Path]:
    """Each shot as ``<shot_id>.json`` (atomic); returns the paths."""
    return write_shots(shots, directory)


def load(directory: Path | str | None = None) -> list[Shot]:
    """The shots of ``directory`` (default ``data/benchmarks-scene``), sorted by file name."""
    directory = Path(directory) if directory is not None else default_directory()
    return load_shots(directory, "scene-*.json", "studykit.datasets.scene_shots")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m studykit.datasets.scene_shots", description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(default_directory()))
    parser.add_argument("--n", type=int, default=12)
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED)
    args = parser.parse_args(argv)
    paths = write(generate(args.n, args.seed), args.out)
    print(f"wrote {len(paths)} shots to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
