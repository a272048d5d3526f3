"""Benchmark shots for the planner: seeded, documented, reproducible (``data/benchmarks/``).

Regenerate with::

    python -m studykit.datasets.planner_shots --out data/benchmarks --n 24 --seed 2021

Each shot lives in an *analytic* scene — vertical cylinders standing on the ground plane
``y = 0`` — stored in ``shot.metadata["scene_cylinders"]``, so :func:`scene_of` rebuilds an
exact ray caster for LOOK-AT without any mesh. Shot ``i`` draws from its own generator
``numpy.random.default_rng([seed, i])``, so one shot can be regenerated alone.

Four kinds of shot, cycled:

``flyby``
    a straight pass close by target A (the close approach of the paper's Fig. 1): two
    keyframes on A before and after it, a third on target B standing beyond A;
``transition``
    two keyframes on A, then two on B, with the path bending between them;
``orbit``
    three keyframes on an arc around A (the chords cut inside the circle, so the camera comes
    closer to A between keyframes than at them), a fourth on B;
``overflight``
    a low start framing A, a keyframe high above and beside A looking down, an end on B.

Every keyframe frames its target like a novice: the target centre sits at a random screen
point at least 0.1 away from the centre and the rule-of-thirds points (off-rule). A shot is
kept only when

1. every keyframe sees its whole target (dense surface sampling), both with the user's own
   framing and with the rule-of-thirds framing inside a safe frame of 0.08;
2. along the reference spline the camera stays 5 m above the ground and clear of every
   cylinder (4 m from its surface unless 5 m above its top);
3. along the spline the interpolated target f_t(θ) fits in the frame when centred, with a
   0.15 safe frame — so full visibility is reachable near the path;
4. for the close-approach kinds (flyby, orbit, overflight): the ANG reference (spline
   position, interpolated keyframe angles) crops the target somewhere between keyframes.

``metadata["ang_reference_crops"]`` records check 4 for every shot.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from pathlib import Path

import numpy as np

from .. import geometry
from ..errors import PlanningError
from ..framing import composition
from ..framing.reference import angle_spline, chord_knots, path_spline, target_spline
from ..planner import terms
from ..shot import Keyframe, Shot, Target
from ._shot_files import load_shots, write_shots

__all__ = ["KINDS", "CylinderScene", "scene_of", "generate", "write", "load", "default_directory", "main"]

KINDS = ("flyby", "transition", "orbit", "overflight")
GENERATOR = "studykit.datasets.planner_shots/1"
_FOV_Y = math.radians(50.0)
_RES = (1280, 720)
_ASPECT = _RES[0] / _RES[1]


@dataclasses.dataclass(frozen=True)
class CylinderScene:
    """Vertical cylinders on the ground plane ``y = ground_y``; exact ray casting."""

    cylinders: tuple[Target, ...]
    ground_y: float = 0.0

    def ray_cast(self, origins, directions) -> np.ndarray:
        """First hits (K, 3) of rays (K, 3)+(K, 3); NaN rows where a ray hits nothing."""
        o = np.atleast_2d(np.asarray(origins, float))
        d = np.atleast_2d(np.asarray(directions, float))
        d = d / np.linalg.norm(d, axis=1, keepdims=True)
        best = np.full(len(o), np.inf)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (self.ground_y - o[:, 1]) / d[:, 1]
            best = np.where((t > 1e-9) & np.isfinite(t), np.minimum(best, t), best)
            for c in self.cylinders:
                best = np.minimum(best, _ray_cylinder(o, d, c))
        hits = np.full_like(o, np.nan)
        hit = np.isfinite(best)
        hits[hit] = o[hit] + best[hit, None] * d[hit]
        return hits


def _ray_cylinder(o: np.ndarray, d: np.ndarray, c: Target) -> np.ndarray:
    """Distance along each ray to a capped vertical cylinder (inf for a miss)."""
    out = np.full(len(o), np.inf)
    ox, oz = o[:, 0] - c.center[0], o[:, 2] - c.center[2]
    dx, dz = d[:, 0], d[:, 2]
    y0, y1 = c.center[1] - c.height / 2, c.center[1] + c.height / 2
    a = dx**2 + dz**2
    b = 2 * (ox * dx + oz * dz)
    cc = ox**2 + oz**2 - c.radius**2
    disc = b**2 - 4 * a * cc
    with np.errstate(divide="ignore", invalid="ignore"):
        sq = np.sqrt(np.where(disc >= 0, disc, np.nan))
        for t in ((-b - sq) / (2 * a), (-b + sq) / (2 * a)):
            y = o[:, 1] + t * d[:, 1]
            ok = np.isfinite(t) & (t > 1e-9) & (y >= y0) & (y <= y1)
            out = np.where(ok, np.minimum(out, t), out)
        for ycap in (y0, y1):
            t = (ycap - o[:, 1]) / d[:, 1]
            px, pz = ox + t * dx, oz + t * dz
            ok = np.isfinite(t) & (t > 1e-9) & (px**2 + pz**2 <= c.radius**2)
            out = np.where(ok, np.minimum(out, t), out)
    return out


def scene_of(shot: Shot) -> CylinderScene:
    """The analytic scene stored with a benchmark shot."""
    cyl = shot.metadata.get("scene_cylinders")
    if not cyl:
        raise PlanningError(f"shot {shot.shot_id!r}: metadata has no 'scene_cylinders' (not a benchmark shot)")
    return CylinderScene(tuple(Target.from_dict(c) for c in cyl))


# -- geometric checks ---------------------------------------------------------------------

def _fully_visible(target_vec, cam, yaw, pitch, margin: float) -> bool:
    from ..metrics import cylinder_surface_points

    pts = cylinder_surface_points(target_vec[0:3], target_vec[3], target_vec[4], n_around=48, n_height=7)
    u, v, depth = geometry.project_world(pts, cam, yaw, pitch, _FOV_Y, _ASPECT)
    lim = 1.0 - margin
    with np.errstate(invalid="ignore"):
        return bool(np.all((depth > 0) & (np.abs(u) <= lim) & (np.abs(v) <= lim)))


def _off_rule_point(rng) -> tuple[float, float]:
    pts = np.vstack([composition.candidates("thirds"), [[0.0, 0.0]]])
    while True:
        uv = np.array([rng.uniform(-0.55, 0.55), rng.uniform(-0.45, 0.45)])
        if np.min(np.linalg.norm(pts - uv, axis=1)) >= 0.1:
            return float(uv[0]), float(uv[1])


def _frame(rng, position, target: Target, limits) -> Keyframe | None:
    """A keyframe at ``position`` that frames ``target`` off-rule, or None if it cannot."""
    u, v = _off_rule_point(rng)
    view = geometry.unproject(u, v, _FOV_Y, _ASPECT)
    yaw, pitch = terms.view_yaw_pitch_for_direction(target.center - position, view)
    yaw, pitch = float(geometry.wrap_angle(yaw)), float(pitch)
    if not limits.gimbal_pitch_min + 0.02 <= pitch <= limits.gimbal_pitch_max - 0.02:
        return None
    if not _fully_visible(target.vector, position, yaw, pitch, 0.0):
        return None
    snapped = composition.desired_screen(np.array([u, v]), "thirds", fov_y=_FOV_Y, aspect=_ASPECT)
    sv = geometry.unproject(snapped[0], snapped[1], _FOV_Y, _ASPECT)
    syaw, spitch = terms.view_yaw_pitch_for_direction(target.center - position, sv)
    if not limits.gimbal_pitch_min <= spitch <= limits.gimbal_pitch_max:
        return None
    if not _fully_visible(target.vector, position, float(syaw), float(spitch), 0.08):
        return None
    return Keyframe(
        position=position, yaw=yaw, pitch=pitch, target=target,
        intended_screen=(float(snapped[0]), float(snapped[1])),
    )


def _path_checks(shot: Shot, cylinders: list[Target]) -> tuple[bool, bool]:
    """(checks 2 and 3 pass, ANG reference crops somewhere)."""
    path = path_spline(shot)
    ft = target_spline(shot)
    ang = angle_spline(shot)
    L = chord_knots(shot.positions)[-1]
    th = np.linspace(0.0, L, 240)
    pos, tv, angs = path(th), ft(th), ang(th)
    if np.min(pos[:, 1]) < 5.0:
        return False, False
    for c in cylinders:
        horiz = np.hypot(pos[:, 0] - c.center[0], pos[:, 2] - c.center[2])
        low = pos[:, 1] < c.center[1] + c.height / 2 + 5.0
        if np.any(low & (horiz < c.radius + 4.0)):
            return False, False
    lim = shot.limits
    crops = False
    for i in range(len(th)):
        d = tv[i, 0:3] - pos[i]
        yaw, pitch = geometry.yaw_pitch_from_direction(d)
        pitch = float(np.clip(pitch, lim.gimbal_pitch_min, lim.gimbal_pitch_max))
        if not _fully_visible(tv[i], pos[i], float(yaw), pitch, 0.15):
            return False, False
        if not crops and not _fully_visible(tv[i], pos[i], angs[i, 0], angs[i, 1], 0.0):
            crops = True
    return True, crops


# -- shot kinds ---------------------------------------------------------------------------

def _cyl(rng, xz, radius_range=(4.0, 10.0), height_range=(15.0, 45.0), name=None) -> Target:
    r = rng.uniform(*radius_range)
    h = rng.uniform(*height_range)
    return Target(center=[xz[0], h / 2, xz[1]], radius=r, height=h, name=name)


def _unit(a: float) -> np.ndarray:
    return np.array([math.cos(a), 0.0, math.sin(a)])


def _layout(kind: str, rng):
    """(keyframe positions, keyframe target indices, targets) of one candidate shot."""
    A = _cyl(rng, (0.0, 0.0), name="A")
    heading = rng.uniform(-math.pi, math.pi)
    t_hat, n_hat = _unit(heading), _unit(heading + math.pi / 2)
    up = np.array([0.0, 1.0, 0.0])
    base = np.array([0.0, 0.0, 0.0])
    if kind == "flyby":
        dc = rng.uniform(2.2, 3.6) * A.radius + rng.uniform(8.0, 16.0)
        y = rng.uniform(0.5, 1.2) * A.height + 4.0
        d0, d1 = rng.uniform(45.0, 80.0), rng.uniform(30.0, 60.0)
        p0 = base + dc * n_hat - d0 * t_hat + y * up
        p1 = base + dc * n_hat + d1 * t_hat + (y + rng.uniform(-4, 8)) * up
        # B stands beyond A, away from the path: the pan from A to B stays on that side
        bx = base - rng.uniform(45.0, 80.0) * n_hat + rng.uniform(10.0, 60.0) * t_hat
        B = _cyl(rng, (bx[0], bx[2]), height_range=(15.0, 35.0), name="B")
        p2 = p1 + rng.uniform(25.0, 40.0) * t_hat + rng.uniform(-10.0, 5.0) * n_hat + rng.uniform(-3, 6) * up
        return [p0, p1, p2], [0, 0, 1], [A, B]
    if kind == "transition":
        bxz = base + rng.uniform(80.0, 130.0) * t_hat + rng.uniform(-30.0, 30.0) * n_hat
        B = _cyl(rng, (bxz[0], bxz[2]), name="B")
        side = rng.choice([-1.0, 1.0])
        y = rng.uniform(15.0, 45.0)
        p0 = base - rng.uniform(40.0, 70.0) * t_hat + side * rng.uniform(15.0, 40.0) * n_hat + y * up
        p1 = base + rng.uniform(5.0, 25.0) * t_hat + side * (A.radius + rng.uniform(30.0, 45.0)) * n_hat + (y + rng.uniform(-5, 10)) * up
        p2 = bxz - rng.uniform(30.0, 55.0) * t_hat + side * rng.uniform(35.0, 55.0) * n_hat + (y + rng.uniform(-5, 10)) * up
        p3 = bxz + rng.uniform(0.0, 20.0) * t_hat + side * (B.radius + rng.uniform(35.0, 55.0)) * n_hat + rng.uniform(15.0, 45.0) * up
        return [p0, p1, p2, p3], [0, 0, 1, 1], [A, B]
    if kind == "orbit":
        R = rng.uniform(2.5, 4.0) * A.radius + rng.uniform(22.0, 35.0)
        a0 = heading
        steps = rng.uniform(math.radians(55), math.radians(85), size=2) * rng.choice([-1.0, 1.0])
        angles = [a0, a0 + steps[0], a0 + steps[0] + steps[1]]
        ys = rng.uniform(0.6, 1.3) * A.height + rng.uniform(3.0, 12.0, size=3)
        ps = [base + R * _unit(a) + ys[i] * up for i, a in enumerate(angles)]
        out_dir = _unit(angles[-1])
        bxz = ps[-1] + rng.uniform(40.0, 70.0) * out_dir + rng.uniform(-30, 30) * _unit(angles[-1] + math.pi / 2)
        B = _cyl(rng, (bxz[0], bxz[2]), name="B")
        p3 = ps[-1] + rng.uniform(15.0, 30.0) * _unit(angles[-1] + math.copysign(math.pi / 2, steps[0])) + rng.uniform(-3, 6) * up
        return ps + [p3], [0, 0, 0, 1], [A, B]
    # overflight
    p0 = base - rng.uniform(60.0, 90.0) * t_hat + rng.uniform(-15.0, 15.0) * n_hat + (A.height * 0.5 + rng.uniform(5, 15)) * up
    p1 = base + rng.uniform(-10.0, 10.0) * t_hat + rng.uniform(1.6, 2.6) * A.radius * n_hat * rng.choice([-1.0, 1.0]) + (A.height + rng.uniform(35.0, 55.0)) * up
    bxz = base + rng.uniform(80.0, 120.0) * t_hat + rng.uniform(-25.0, 25.0) * n_hat
    B = _cyl(rng, (bxz[0], bxz[2]), name="B")
    p2 = bxz - rng.uniform(45.0, 70.0) * t_hat + rng.uniform(-20.0, 20.0) * n_hat + rng.uniform(20.0, 40.0) * up
    return [p0, p1, p2], [0, 0, 1], [A, B]


def _distractors(rng, shot_positions: np.ndarray, targets: list[Target], n: int) -> list[Target]:
    lo, hi = shot_positions.min(axis=0) - 60.0, shot_positions.max(axis=0) + 60.0
    out: list[Target] = []
    tries = 0
    while len(out) < n and tries < 200:
        tries += 1
        xz = (rng.uniform(lo[0], hi[0]), rng.uniform(lo[2], hi[2]))
        c = _cyl(rng, xz, radius_range=(3.0, 9.0), height_range=(8.0, 35.0), name=f"D{len(out)}")
        others = targets + out
        if any(np.hypot(*(c.center - o.center)[[0, 2]]) < c.radius + o.radius + 10.0 for o in others):
            continue
        if np.min(np.hypot(shot_positions[:, 0] - c.center[0], shot_positions[:, 2] - c.center[2])) < c.radius + 25.0:
            continue
        out.append(c)
    return out


def _one(index: int, seed: int, max_tries: int = 400) -> Shot:
    kind = KINDS[index % len(KINDS)]
    rng = np.random.default_rng([seed, index])
    for attempt in range(max_tries):
        positions, which, targets = _layout(kind, rng)
        shot_limits = Shot(keyframes=(Keyframe([0, 10, 0], 0, 0), Keyframe([1, 10, 0], 0, 0))).limits
        kfs = []
        for p, t in zip(positions, which):
            kf = _frame(rng, np.asarray(p, float), targets[t], shot_limits)
            if kf is None:
                break
            kfs.append(kf)
        if len(kfs) != len(positions):
            continue
        distractors = _distractors(rng, np.asarray(positions), targets, int(rng.integers(2, 5)))
        cylinders = targets + distractors
        shot = Shot(
            keyframes=tuple(kfs),
            scene="analytic-cylinders",
            fov_y=_FOV_Y,
            resolution=_RES,
            shot_id=f"bench-{index:02d}-{kind}",
            participant="synthetic-novice",
            metadata={
                "kind": kind,
                "seed": seed,
                "index": index,
                "generator": GENERATOR,
                "attempt": attempt,
                "scene_cylinders": [c.to_dict() for c in cylinders],
            },
        )
        ok, crops = _path_checks(shot, cylinders)
        if not ok or (kind != "transition" and not crops):
            continue
        meta = dict(shot.metadata)
        meta["ang_reference_crops"] = bool(crops)
        return shot.replace(metadata=meta)
    raise PlanningError(f"benchmarks: no valid {kind!r} shot for index {index} after {max_tries} tries (seed {seed})")


def generate(n: int = 24, seed: int = 2021) -> list[Shot]:
    """``n`` benchmark shots (the kinds cycle), deterministic for a seed."""
    if not isinstance(n, int) or n < 1:
        raise PlanningError(f"benchmarks.generate: n must be a positive integer, got {n!r}")
    from tqdm import tqdm

    return [_one(i, seed) for i in tqdm(range(n), desc="benchmark shots", leave=False)]


def default_directory() -> Path:
    """``data/benchmarks`` of the repository."""
    return Path(__file__).resolve().parents[2] / "data" / "benchmarks"


def write(shots: list[Shot], directory: Path | str) -> list[Path]:
    """Write each shot as ``<shot_id>.json`` (atomic); returns the paths."""
    return write_shots(shots, directory)


def load(directory: Path | str | None = None) -> list[Shot]:
    """All benchmark shots in ``directory`` (default :func:`default_directory`), by name."""
    directory = Path(directory) if directory is not None else default_directory()
    return load_shots(directory, "*.json", "studykit.datasets.planner_shots")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m studykit.datasets.planner_shots", description="Generate the planner's benchmark shots.")
    parser.add_argument("--out", type=Path, default=default_directory(), help="output folder (default: data/benchmarks)")
    parser.add_argument("--n", type=int, default=24, help="number of shots (default 24)")
    parser.add_argument("--seed", type=int, default=2021, help="random seed (default 2021)")
    args = parser.parse_args(argv)
    shots = generate(args.n, args.seed)
    for old in Path(args.out).glob("bench-*.json") if Path(args.out).exists() else []:
        old.unlink()
    paths = write(shots, args.out)
    crops = sum(bool(s.metadata.get("ang_reference_crops")) for s in shots)
    print(f"wrote {len(paths)} shots to {args.out} ({crops} where the ANG reference crops the target)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
