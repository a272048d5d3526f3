"""The example study's participants — SIMULATED, never real people.

The paper's study (§8.1) had 15 participants (3 professional, 6 hobby and 6 without photo or
video experience) design four free-form shots each in two virtual cities, four or more
keyframes per shot, each keyframe framing an object they found interesting, then box the
targets and state where on screen they wanted each one. This module generates session files
of that shape from a seed, so the toolkit can run a whole study without recruiting anyone:
``data/example-study/`` holds its output, and every file says ``"simulated": true``.

How a simulated participant designs a shot (all randomness from one ``numpy`` generator
seeded with ``seed`` and the participant and shot numbers, so any one shot can be regenerated
on its own):

1. Targets: one or two objects of the scene, drawn from its landmarks (tower, water tower,
   church, bridge) and its tallest buildings.
2. Camera path: per target two or three keyframes on an arc around it — azimuth sweeping
   30–100° in one direction, distance 1.6–3.5 times the distance at which it fills the view, 5–35° above it. One
   shot in three moves in close (1.0–1.3 times) at one keyframe, which makes
   methods without a framing term crop the target between keyframes (paper Figs. 1 and 6).
   A keyframe is rejected and redrawn when the camera is less than 8 m above the roofs or
   terrain below it, is more than 150 m outside the built-up area, or cannot see the
   target's centre.
3. Intent: per target the participant picks a desired screen position — the centre, the
   left or right third line, or a thirds intersection — which becomes each keyframe's
   ``intended_screen`` and a sentence of ``description``.
4. Keyframe framing: novice-like, off the rule: the target's centre is put at the intended
   position plus Gaussian noise whose size depends on experience (SD 0.05 screen units for
   professionals, 0.09 for hobbyists, 0.16 for people without experience), and the camera's
   yaw and pitch are solved exactly for that projection.
5. Target box: the box a participant draws around the target after refining the saliency
   proposal — the projected bounding box of the object's true cylinder, each edge moved by
   noise of SD 0.015 screen units, clipped to the screen.

The ground truth (scene object id and name per keyframe) goes into each shot's metadata as
``truth_object_ids`` / ``truth_object_names``, so target identification can be evaluated.

Run ``python -m studykit.datasets.example_study --out data/example-study`` to regenerate the folder.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..errors import ExampleStudyError, ShotError, StudykitWarning
from ..geometry import fov_x_from_fov_y, project_world, unproject, yaw_pitch_from_direction
from ..model import VehicleLimits
from ..shot import Keyframe, Shot, Target

__all__ = [
    "ExampleStudyError",
    "EXPERTISE",
    "FRAMING_NOISE",
    "INTENTS",
    "SimulatedParticipant",
    "participants",
    "aim",
    "design_shot",
    "generate",
    "write_study",
    "with_true_targets",
    "evaluate_identification",
    "BOX_METHODS",
    "main",
    "DEFAULT_SCENES",
    "DEFAULT_SEED",
]

DEFAULT_SEED = 2021
#: The paper's split of its 15 trajectory designers (§8.1), in participant order.
EXPERTISE = ("professional",) * 3 + ("hobby",) * 6 + ("none",) * 6
#: SD (screen units, [-1, 1] across the image) of where a keyframe puts its target relative
#: to the stated intent, by experience.
FRAMING_NOISE = {"professional": 0.05, "hobby": 0.09, "none": 0.16}
#: Desired screen positions a participant may state, with the words they use.
INTENTS = {
    "centre": ((0.0, 0.0), "in the centre of the image"),
    "left third": ((-1 / 3, 0.0), "on the left third line"),
    "right third": ((1 / 3, 0.0), "on the right third line"),
    "upper left": ((-1 / 3, 1 / 3), "on the upper-left thirds intersection"),
    "upper right": ((1 / 3, 1 / 3), "on the upper-right thirds intersection"),
    "lower left": ((-1 / 3, -1 / 3), "on the lower-left thirds intersection"),
    "lower right": ((1 / 3, -1 / 3), "on the lower-right thirds intersection"),
}
#: The two example scenes of the study (``data/scenes/<name>.json``).
DEFAULT_SCENES = ("riverside", "oldtown")

_BOX_NOISE = 0.015
_MIN_CLEARANCE_M = 8.0
_MARGIN_M = 150.0  # how far outside the built-up area a camera may be
_TARGET_KINDS = ("tower", "water_tower", "church", "bridge")
_N_TALL_BUILDINGS = 4



@dataclasses.dataclass(frozen=True)
class SimulatedParticipant:
    """One simulated trajectory designer: ``participant_id`` (``SIM-P01``…), ``expertise``
    (professional / hobby / none) and the framing noise SD that goes with it."""

    participant_id: str
    expertise: str
    framing_noise: float


def participants(n: int = 15) -> list[SimulatedParticipant]:
    """``n`` simulated participants with the paper's expertise mix (cycled when n > 15)."""
    if n < 1:
        raise ShotError(f"participants: n must be >= 1, got {n}")
    out = []
    for i in range(n):
        level = EXPERTISE[i % len(EXPERTISE)]
        out.append(SimulatedParticipant(f"SIM-P{i + 1:02d}", level, FRAMING_NOISE[level]))
    return out


def aim(camera, point, screen_uv, fov_y: float, aspect: float) -> tuple[float, float]:
    """Yaw and pitch (rad) of a zero-roll camera at ``camera`` (3,) that projects ``point``
    (3,) exactly to ``screen_uv`` (u, v).

    In the view frame the point lies along ``d_v = unproject(u, v)``. The world direction is
    ``d = d_v,x f + d_v,y up + d_v,z right``; its vertical part ``d_v,x sin p + d_v,y cos p``
    fixes the pitch ``p``, and its heading minus the in-plane angle of ``d_v`` the yaw.
    """
    d = np.asarray(point, float) - np.asarray(camera, float)
    d = d / np.linalg.norm(d)
    dv = unproject(screen_uv[0], screen_uv[1], fov_y, aspect)
    amp = math.hypot(dv[0], dv[1])
    if abs(d[1]) > amp:
        raise ShotError(f"aim: no pitch puts the point at screen ({float(screen_uv[0]):.3f}, {float(screen_uv[1]):.3f}) (target too steep)")
    beta = math.atan2(dv[1], dv[0])
    pitch = math.asin(d[1] / amp) - beta
    heading, _ = yaw_pitch_from_direction(d)
    horizontal = dv[0] * math.cos(pitch) - dv[1] * math.sin(pitch)
    yaw = float(heading) - math.atan2(dv[2], horizontal)
    return float((yaw + math.pi) % (2 * math.pi) - math.pi), float(pitch)


def _cylinder_points(target: Target, n: int = 24) -> np.ndarray:
    a = np.linspace(0, 2 * math.pi, n, endpoint=False)
    ring = np.stack([np.cos(a), np.zeros_like(a), np.sin(a)], axis=1) * target.radius
    return np.concatenate([target.bottom + ring, target.top + ring, target.center[None]])


def _box(target: Target, camera, yaw, pitch, fov_y, aspect, rng) -> tuple[float, float, float, float] | None:
    u, v, depth = project_world(_cylinder_points(target), camera, yaw, pitch, fov_y, aspect)
    if np.any(depth <= 0.5):
        return None
    box = np.array([u.min(), v.min(), u.max(), v.max()]) + rng.normal(0.0, _BOX_NOISE, 4)
    box = np.clip(box, -1.0, 1.0)
    if box[2] - box[0] < 0.02 or box[3] - box[1] < 0.02:
        return None
    return tuple(float(x) for x in box)


def _candidates(scene) -> list[tuple[int, Target]]:
    """Landmarks plus the tallest buildings, as (object id, bounding cylinder)."""
    picked = [oid for oid in scene.landmarks() if scene.object(oid).kind in _TARGET_KINDS]
    buildings = [oid for oid in scene.object_ids("building")]
    heights = {oid: float(np.ptp(scene.object_vertices(oid)[:, 1])) for oid in buildings}
    picked += sorted(buildings, key=lambda o: (-heights[o], o))[:_N_TALL_BUILDINGS]
    if not picked:
        raise ExampleStudyError(f"scene {scene.name!r} has no landmarks or buildings to film")
    return [(oid, scene.bounding_cylinder(oid)) for oid in picked]


def _footprint(scene) -> tuple[np.ndarray, np.ndarray]:
    """Where cameras may be: the built-up area (a generated city's ``extent_m``: north
    min/max, east min/max) plus ``_MARGIN_M`` around it, else the scene's bounds; heights
    from the scene's bounds."""
    lo, hi = (np.array(b, float) for b in scene.bounds)
    built = scene.metadata.get("extent_m")
    if built is not None:
        n0, n1, e0, e1 = (float(x) for x in built)
        lo[[0, 2]] = n0 - _MARGIN_M, e0 - _MARGIN_M
        hi[[0, 2]] = n1 + _MARGIN_M, e1 + _MARGIN_M
    return lo, hi


def _clear_above(scene, camera: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    """Camera inside the city's footprint and at least the clearance above whatever is below."""
    if not (lo[0] <= camera[0] <= hi[0] and lo[2] <= camera[2] <= hi[2]):
        return False
    top = max(hi[1], camera[1]) + 10.0
    below = scene.cast([[camera[0], top, camera[2]]], [[0.0, -1.0, 0.0]]).point[0]
    ground_y = below[1] if np.isfinite(below[1]) else lo[1]
    return camera[1] >= ground_y + _MIN_CLEARANCE_M


def _sees(scene, camera: np.ndarray, oid: int, target: Target) -> bool:
    d = target.center - camera
    hits = scene.cast([camera], [d])
    return int(hits.object_id[0]) == oid or hits.distance[0] >= np.linalg.norm(d) - target.radius


def design_shot(
    scene,
    participant: SimulatedParticipant,
    shot_number: int,
    seed: int = DEFAULT_SEED,
    *,
    fov_y: float = math.radians(50.0),
    resolution: tuple[int, int] = (1280, 720),
    limits: VehicleLimits | None = None,
    max_tries: int = 200,
) -> Shot:
    """One simulated shot of ``participant`` (shot ``shot_number``, from 1) in ``scene``.

    Deterministic in (``seed``, participant number, ``shot_number``, scene); see the module
    docstring for the design rules. Raises :class:`ExampleStudyError` when no valid shot
    was found in ``max_tries`` attempts.
    """
    limits = limits or VehicleLimits()
    pnum = int(participant.participant_id.rsplit("P", 1)[-1])
    rng = np.random.default_rng([seed, pnum, shot_number])
    aspect = resolution[0] / resolution[1]
    half_fov = min(fov_y, float(fov_x_from_fov_y(fov_y, aspect))) / 2
    candidates = _candidates(scene)
    lo, hi = _footprint(scene)
    for _ in range(max_tries):
        n_targets = 1 if rng.random() < 0.5 else 2
        order = rng.permutation(len(candidates))[:n_targets]
        close_kf = rng.random() < 1 / 3
        keyframes: list[Keyframe] = []
        truth: list[tuple[int, str]] = []
        ok = True
        azimuth = rng.uniform(0, 2 * math.pi)
        for ti, ci in enumerate(order):
            oid, target = candidates[int(ci)]
            name = scene.object(oid).name
            kind = scene.object(oid).kind
            label = f"the tall building ({name})" if kind == "building" else f"the {name.replace('_', ' ')}"
            intent_key = list(INTENTS)[int(rng.integers(len(INTENTS)))]
            intent, words = INTENTS[intent_key]
            n_kf = int(rng.integers(2, 4))
            if n_targets == 1:
                n_kf = max(n_kf, 4)
            sweep = math.radians(rng.uniform(30, 100)) * (1 if rng.random() < 0.5 else -1)
            if ti > 0:  # the next target is filmed from roughly the side we arrive from
                prev = keyframes[-1].position
                azimuth = math.atan2(prev[2] - target.center[2], prev[0] - target.center[0])
            size = max(target.radius, target.height / 2, 6.0)
            fit = size / math.tan(half_fov)  # distance at which the target just fills the view
            close_at = int(rng.integers(n_kf)) if (close_kf and ti == 0) else -1
            for k in range(n_kf):
                for _attempt in range(30):
                    a = azimuth + sweep * k / max(n_kf - 1, 1) + rng.normal(0, 0.05)
                    factor = rng.uniform(1.0, 1.3) if k == close_at else rng.uniform(1.6, 3.5)
                    dist = max(factor * fit, 1.5 * size + 10.0)
                    elev = math.radians(rng.uniform(5, 35))
                    horiz = dist * math.cos(elev)
                    cam = target.center + np.array([horiz * math.cos(a), dist * math.sin(elev), horiz * math.sin(a)])
                    uv = np.clip(np.array(intent) + rng.normal(0.0, participant.framing_noise, 2), -0.8, 0.8)
                    if not (_clear_above(scene, cam, lo, hi) and _sees(scene, cam, oid, target)):
                        continue
                    if keyframes and np.linalg.norm(cam - keyframes[-1].position) < 10.0:
                        continue
                    try:
                        yaw, pitch = aim(cam, target.center, uv, fov_y, aspect)
                    except ShotError:
                        continue
                    if not limits.gimbal_pitch_min + 0.02 <= pitch <= limits.gimbal_pitch_max - 0.02:
                        continue
                    box = _box(target, cam, yaw, pitch, fov_y, aspect, rng)
                    if box is None:
                        continue
                    keyframes.append(
                        Keyframe(
                            position=cam,
                            yaw=yaw,
                            pitch=pitch,
                            target_box=box,
                            intended_screen=tuple(float(x) for x in intent),
                            description=f"{label} {words}",
                        )
                    )
                    truth.append((oid, name))
                    break
                else:
                    ok = False
                    break
            if not ok:
                break
        if ok and len(keyframes) >= 4:
            shot_id = f"{participant.participant_id}-S{shot_number}"
            said = list(dict.fromkeys(kf.description for kf in keyframes))
            description = "; then ".join(said)
            return Shot(
                keyframes=tuple(keyframes),
                scene=scene.name,
                fov_y=fov_y,
                resolution=resolution,
                limits=limits,
                participant=participant.participant_id,
                shot_id=shot_id,
                metadata={
                    "description": description[:1].upper() + description[1:],
                    "simulated": True,
                    "generator": "studykit.datasets.example_study",
                    "seed": int(seed),
                    "close_approach": bool(close_kf),
                    "truth_object_ids": [int(o) for o, _ in truth],
                    "truth_object_names": [n for _, n in truth],
                },
            )
    raise ExampleStudyError(
        f"{participant.participant_id} shot {shot_number} in scene {scene.name!r}: no valid shot in "
        f"{max_tries} attempts (keyframes kept colliding with buildings or losing sight of the target)"
    )


def with_true_targets(shot: Shot, scene) -> Shot:
    """``shot`` with each keyframe's target set to the true bounding cylinder of the object
    it frames (``metadata["truth_object_ids"]``): planning without the identification step,
    for benchmarks and for checking identification against the truth."""
    ids = shot.metadata.get("truth_object_ids")
    if not isinstance(ids, (list, tuple)) or len(ids) != len(shot.keyframes):
        raise ShotError(
            f"shot {shot.shot_id!r}: metadata['truth_object_ids'] must list one scene object id per keyframe "
            f"({len(shot.keyframes)}), got {ids!r}; only simulated example shots carry it"
        )
    cylinders = {int(oid): scene.bounding_cylinder(int(oid)) for oid in set(ids)}
    return shot.replace(keyframes=tuple(kf.replace(target=cylinders[int(oid)]) for kf, oid in zip(shot.keyframes, ids)))


#: How the 2D box of a keyframe is chosen in :func:`evaluate_identification`.
BOX_METHODS = ("center", "saliency", "refined")


def _evaluate_shot(shot: Shot, scene_ref: str, box_methods: Sequence[str], assign_rules: Sequence[str],
                   resolution: tuple[int, int], saliency_model: str) -> list[dict]:
    """Worker side of :func:`evaluate_identification` for one shot."""
    import warnings

    from .. import identify, render
    from ..batch import load_scene_ref

    scene = load_scene_ref(scene_ref)
    truth = [int(o) for o in shot.metadata["truth_object_ids"]]
    boxes: dict[str, object] = {"center": "center", "refined": None}
    if "saliency" in box_methods:
        images = [render.render_frame(scene, kf.position, kf.yaw, kf.pitch, shot.fov_y, resolution, shadows=False)
                  for kf in shot.keyframes]
        boxes["saliency"] = [identify.propose_box(img, saliency_model) for img in images]
    rows = []
    for method in box_methods:
        # the rays and clusters of a box once for every rule (identify_rules)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", StudykitWarning)
            by_rule = (identify.identify_rules(shot, scene, boxes[method], assign_rules=tuple(assign_rules), on_missing="warn")
                       if assign_rules else {})
        for rule in assign_rules:
            result = by_rule[rule]
            for i, (kf, oid) in enumerate(zip(result.shot.keyframes, truth)):
                j = int(result.assigned[i])
                correct = j >= 0 and result.candidates[j].object_id == oid
                iou = identify.cylinder_iou(kf.target, scene.bounding_cylinder(oid)) if correct else 0.0
                rows.append({"shot_id": shot.shot_id, "keyframe": i, "box": method, "assign": rule,
                             "true_object": scene.object(oid).name, "correct": bool(correct), "iou": float(iou)})
    return rows


def evaluate_identification(
    table,
    *,
    box_methods: Sequence[str] = BOX_METHODS,
    assign_rules: Sequence[str] = ("box", "paper"),
    resolution: tuple[int, int] = (320, 180),
    saliency_model: str = "spectral",
    executor=None,
    cache=None,
    progress: bool = True,
):
    """Target identification of the study's shots against the truth, per keyframe.

    Box methods: ``center`` — the paper's baseline, the image's central box; ``saliency`` —
    the salient box of the keyframe image rendered at ``resolution`` (no refinement);
    ``refined`` — the participant's box from the session file (the simulated refinement).
    Each is run with every rule of ``assign_rules`` (:func:`studykit.identify.identify`),
    one batch job per shot (``executor``, ``cache`` as in :func:`studykit.batch.run`).
    Returns one row per shot, keyframe, box method and rule: ``correct`` (the assigned
    cylinder's cluster lies mostly on the true object) and ``iou`` (volume IoU of the fitted
    and the true bounding cylinder; 0 when the keyframe got no target or a wrong one).
    """
    import pandas as pd

    from .. import batch

    unknown = [m for m in box_methods if m not in BOX_METHODS]
    if unknown:
        raise ShotError(f"evaluate_identification: unknown box methods {unknown}; expected some of {list(BOX_METHODS)}")
    jobs = []
    for r in table.itertuples():
        kwargs = {"shot": r.shot, "scene_ref": r.scene, "box_methods": tuple(box_methods),
                  "assign_rules": tuple(assign_rules), "resolution": tuple(resolution), "saliency_model": saliency_model}
        jobs.append(batch.Job(r.shot_id, _evaluate_shot, kwargs,
                              inputs={**kwargs, "scene_ref": batch.scene_inputs(r.scene)},
                              code=("studykit.identify", "studykit.render", "studykit.scene")))
    result = batch.run(jobs, executor, cache=cache, progress=progress, desc="evaluating identification")
    return pd.DataFrame([row for rows in result.values().values() for row in rows])


def generate(
    scenes: Sequence[str] = DEFAULT_SCENES,
    n_participants: int = 15,
    shots_per_participant: int = 4,
    seed: int = DEFAULT_SEED,
    progress: bool = True,
) -> list[tuple[SimulatedParticipant, list[Shot]]]:
    """Every simulated participant with their shots: shots are split evenly over ``scenes``
    in order (the paper: four shots in two cities, two in each)."""
    from tqdm.auto import tqdm

    from .. import scene as scene_mod

    if shots_per_participant < 1:
        raise ShotError(f"generate: shots_per_participant must be >= 1, got {shots_per_participant}")
    loaded = {name: scene_mod.example(name) for name in scenes}
    out = []
    people = participants(n_participants)
    with tqdm(total=len(people) * shots_per_participant, desc="simulating participants", unit="shot", disable=not progress) as bar:
        for person in people:
            shots = []
            for s in range(1, shots_per_participant + 1):
                name = scenes[(s - 1) * len(scenes) // shots_per_participant]
                shots.append(design_shot(loaded[name], person, s, seed))
                bar.update(1)
            out.append((person, shots))
    return out


def write_study(out_dir: str | Path, study, seed: int = DEFAULT_SEED) -> list[Path]:
    """Write the study into ``out_dir`` with :mod:`studykit.io`: one session file per
    participant and scene (``SIM-P01_riverside.session.json``), each marked simulated, plus a
    README saying the participants are simulated. Returns the session paths."""
    from .. import io

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for person, shots in study:
        for scene_name in sorted({s.scene for s in shots}, key=[s.scene for s in shots].index):
            session = io.Session(
                participant=person.participant_id,
                expertise=person.expertise,
                scene=scene_name,
                shots=tuple(s for s in shots if s.scene == scene_name),
                tool="studykit.datasets.example_study (SIMULATED participant)",
                notes=f"simulated {person.expertise} participant, framing noise SD {person.framing_noise} screen units",
                metadata={"simulated": True, "generator": "studykit.datasets.example_study", "seed": int(seed)},
            )
            path = out / f"{person.participant_id}_{scene_name}.session.json"
            io.save_session(session, path)
            paths.append(path)
    _write_readme(out, study, seed)
    return paths


def _write_readme(out: Path, study, seed: int) -> None:
    from .._atomic import atomic_open as atomic_write

    scenes = sorted({shot.scene for _, shots in study for shot in shots})
    n_shots = sum(len(shots) for _, shots in study)
    lines = [
        "# Example study — SIMULATED participants",
        "",
        "These session files were generated by `studykit.datasets.example_study` (seed "
        f"{seed}); they are not real participants. {len(study)} simulated trajectory designers "
        f"({', '.join(f'{sum(p.expertise == e for p, _ in study)} {e}' for e in ('professional', 'hobby', 'none'))}) "
        f"designed {n_shots} shots in the scenes {', '.join(scenes)}.",
        "",
        "Regenerate with:",
        "",
        f"    python -m studykit.datasets.example_study --out {out.as_posix()} --seed {seed}",
        "",
        "The rules by which a simulated participant designs a shot are in the module docstring of",
        "`studykit/datasets/example_study.py`. Each shot's metadata holds the scene object each keyframe",
        "frames (`truth_object_ids`, `truth_object_names`), for evaluating target identification.",
        "",
    ]
    with atomic_write(out / "README.md") as fh:
        fh.write("\n".join(lines))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m studykit.datasets.example_study", description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="data/example-study", help="output folder (default: data/example-study)")
    parser.add_argument("--seed", type=int, default=DEFAULT_SEED)
    parser.add_argument("--participants", type=int, default=15)
    parser.add_argument("--shots", type=int, default=4, help="shots per participant")
    parser.add_argument("--scenes", nargs="+", default=list(DEFAULT_SCENES))
    args = parser.parse_args(argv)
    study = generate(args.scenes, args.participants, args.shots, args.seed)
    paths = write_study(args.out, study, args.seed)
    print(f"wrote {len(paths)} simulated session files to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
