"""A collision-free reference path: via-points where the chord-length spline between two
keyframes comes closer to the scene than the clearance.

For each keyframe segment whose piece of the spline passes closer than ``clearance_m`` (plus
a small ``pad_m`` for the distance grid's interpolation error) to the scene, a shortest path
through free space is searched on the distance grid between the two keyframes (Dijkstra on
the 26-connected free nodes of a sub-box around the segment, each step costing its length
plus a term that keeps the path away from the walls), shortcut to the fewest corners whose
straight connections stay free, and those corners become via-points of the reference. The
spline through keyframes and via-points is global, so the check repeats over every segment
until the whole path is clear (or a segment cannot be cleared: :class:`PlanningError`
naming the segment and the obstacle). The keyframes stay knots and are never moved here;
keyframes that are themselves too close are :func:`check_keyframes`' business.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np

from ..errors import PlanningError, ShotError, StudykitWarning
from ..scene import distance as sd
from ..shot import Shot
from . import reference

__all__ = ["KeyframeClearance", "check_keyframes", "push_out", "collision_free_via", "path_clearance", "path_samples"]

# Sampling of the reference when checking it (m of path per sample).
_CHECK_STEP_M = 0.5
# How many rounds of "check every segment, route the bad ones" before giving up.
_MAX_ROUNDS = 4
# Nodes of the search sub-box above which the search runs on every second grid node.
_MAX_SEARCH_NODES = 120_000


@dataclasses.dataclass(frozen=True)
class KeyframeClearance:
    """One keyframe's exact clearance: ``index``, signed ``distance_m`` (negative inside),
    the nearest ``object_name`` and the ``point`` on it."""

    index: int
    distance_m: float
    object_name: str
    point: np.ndarray


def _keyframe_clearances(shot: Shot, scene) -> list[KeyframeClearance]:
    near = sd.nearest(scene, shot.positions)
    names = near.object_names(scene)
    return [KeyframeClearance(i, float(near.distance[i]), names[i], near.point[i]) for i in range(len(shot.keyframes))]


def check_keyframes(shot: Shot, scene, clearance_m: float) -> list[KeyframeClearance]:
    """Every keyframe's exact clearance; raises :class:`ShotError` naming the first keyframe
    that lies inside geometry or closer than ``clearance_m`` (its object and distance)."""
    out = _keyframe_clearances(shot, scene)
    for k in out:
        if k.distance_m < clearance_m:
            where = "lies inside" if k.distance_m < 0 else f"is {k.distance_m:.2f} m from"
            raise ShotError(
                f"shot {shot.shot_id!r}: keyframe {k.index} field position {np.round(shot.keyframes[k.index].position, 1).tolist()} "
                f"{where} scene object {k.object_name!r} (clearance PlannerOptions.clearance_m = {clearance_m:g} m); move the "
                f"keyframe, or plan with PlannerOptions(push_out_keyframes=True) to move it out (with a warning)"
            )
    return out


def push_out(shot: Shot, scene, clearance_m: float, extra_m: float = 0.5, pad_m: float = 0.0,
             below_m: float | None = None) -> Shot:
    """``shot`` with every keyframe closer than ``below_m`` (default ``clearance_m``) moved
    straight away from its nearest scene point until it is ``clearance_m + pad_m + extra_m``
    clear (a warning per keyframe names how far it moved and its new clearance); targets and
    angles stay. Pass the route search's ``pad_m`` (:func:`collision_free_via`): a keyframe left
    inside that pad would make its own neighbourhood of the reference look blocked to the
    search. Raises :class:`ShotError` when a keyframe cannot be freed in 8 steps."""
    goal_m = clearance_m + pad_m + extra_m
    below_m = clearance_m if below_m is None else float(below_m)
    positions = shot.positions.copy()
    moved = []
    for k in _keyframe_clearances(shot, scene):
        if k.distance_m >= below_m:
            continue
        p = positions[k.index].copy()
        for _ in range(8):
            near = sd.nearest(scene, p)
            d = float(near.distance[0])
            if d >= goal_m - extra_m * 0.5:
                break
            away = p - near.point[0]
            n = np.linalg.norm(away)
            away = np.array([0.0, 1.0, 0.0]) if n < 1e-6 else away / n
            if d < 0:
                away = -away  # inside: the nearest surface point is the way out
            p = p + away * (goal_m - d)
        else:
            raise ShotError(f"shot {shot.shot_id!r}: keyframe {k.index} could not be moved out of {k.object_name!r} to {goal_m:g} m")
        positions[k.index] = p
        moved.append((k, float(np.linalg.norm(p - shot.positions[k.index])), d))
    if not moved:
        return shot
    for k, dist, now_m in moved:
        warnings.warn(
            f"shot {shot.shot_id!r}: keyframe {k.index} was {k.distance_m:.2f} m from {k.object_name!r} (clearance "
            f"{clearance_m:g} m) and was moved {dist:.2f} m away from it, to {now_m:.2f} m from the scene "
            f"(PlannerOptions.push_out_keyframes)",
            StudykitWarning,
            stacklevel=3,
        )
    kfs = tuple(kf.replace(position=positions[i]) if i in {m[0].index for m in moved} else kf for i, kf in enumerate(shot.keyframes))
    return shot.replace(keyframes=kfs)


def path_samples(shot: Shot, via=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Dense samples of the reference (every 0.5 m of path): points (M, 3), their θ (M,),
    the keyframe segment of each."""
    r = reference.route(shot, via)
    spline = reference.path_spline(shot, r)
    theta = np.linspace(0.0, r.length, max(int(r.length / _CHECK_STEP_M), 2 * len(r.points)) + 1)
    seg = np.clip(np.searchsorted(r.keyframe_knots, theta, side="right") - 1, 0, len(shot.keyframes) - 2)
    return spline(theta), theta, seg


def path_clearance(shot: Shot, grid: "sd.DistanceGrid", via=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(points (M, 3), grid distance (M,) m, segment (M,))`` along the reference."""
    pts, _, seg = path_samples(shot, via)
    return pts, grid(pts), seg


def _search(grid, start: np.ndarray, goal: np.ndarray, free_m: float, box_margin_m: float) -> np.ndarray | None:
    """Grid path (n, 3) m from ``start`` to ``goal`` through nodes at least ``free_m`` clear,
    within the segment's box grown by ``box_margin_m``; None when there is none."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    res = grid.spacing_m
    lo = np.maximum(np.minimum(start, goal) - box_margin_m, grid.lo)
    hi = np.minimum(np.maximum(start, goal) + box_margin_m, grid.hi)
    i0 = np.ceil((lo - grid.origin) / res).astype(int)
    i1 = np.floor((hi - grid.origin) / res).astype(int)
    stride = 1
    while np.prod((i1 - i0) // stride + 1) > _MAX_SEARCH_NODES:
        stride += 1
    axes = [np.arange(i0[a], i1[a] + 1, stride) for a in range(3)]
    sub = grid.values[np.ix_(*axes)]
    shape = sub.shape
    free = sub >= free_m
    coords = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1) * res + grid.origin

    def node_of(p):
        idx = np.rint(((p - grid.origin) / res - i0) / stride).astype(int)
        return np.clip(idx, 0, np.array(shape) - 1)

    s_idx, g_idx = node_of(start), node_of(goal)
    free[tuple(s_idx)] = free[tuple(g_idx)] = True  # the keyframes themselves are checked elsewhere
    flat = np.arange(free.size).reshape(shape)
    rows, cols, w = [], [], []
    step = res * stride
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            for dz in (-1, 0, 1):
                if (dx, dy, dz) <= (0, 0, 0):
                    continue  # each undirected edge once
                a = tuple(slice(max(0, -d), n - max(0, d)) for d, n in zip((dx, dy, dz), shape))
                b = tuple(slice(max(0, d), n - max(0, -d)) for d, n in zip((dx, dy, dz), shape))
                both = free[a] & free[b]
                length = step * np.sqrt(dx * dx + dy * dy + dz * dz)
                # near walls a step costs more: keeps the path in the middle of free space
                near = 1.0 + 2.0 * free_m / np.maximum(np.minimum(sub[a], sub[b]), free_m)
                rows.append(flat[a][both])
                cols.append(flat[b][both])
                w.append((length * near)[both])
    n = free.size
    graph = coo_matrix((np.concatenate(w), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)).tocsr()
    s, g = int(flat[tuple(s_idx)]), int(flat[tuple(g_idx)])
    dist, pred = dijkstra(graph, directed=False, indices=s, return_predecessors=True)
    if not np.isfinite(dist[g]):
        return None
    path = [g]
    while path[-1] != s:
        path.append(int(pred[path[-1]]))
    pts = coords.reshape(-1, 3)[path[::-1]]
    pts[0], pts[-1] = start, goal
    return pts


def _line_free(grid, a: np.ndarray, b: np.ndarray, free_m: float) -> bool:
    n = max(int(np.linalg.norm(b - a) / (grid.spacing_m / 2)), 2)
    t = np.linspace(0.0, 1.0, n + 1)[:, None]
    return bool(np.all(grid(a + t * (b - a)) >= free_m))


def _shortcut(grid, path: np.ndarray, free_m: float) -> np.ndarray:
    """The corners of ``path`` left after joining each kept point to the farthest later one
    it sees in free space (start and goal included)."""
    keep = [0]
    i = 0
    while i < len(path) - 1:
        j = len(path) - 1
        while j > i + 1 and not _line_free(grid, path[i], path[j], free_m):
            j -= 1
        keep.append(j)
        i = j
    return path[keep]


def collision_free_via(shot: Shot, scene, grid: "sd.DistanceGrid", clearance_m: float, pad_m: float = 0.5,
                       search_margin_m: float = 60.0) -> dict[int, np.ndarray]:
    """Via-points ``{segment j: points (n, 3)}`` that keep the reference spline at least
    ``clearance_m + pad_m`` (grid distance) from the scene; empty when the plain chord-length
    spline is clear. Raises :class:`PlanningError` naming the segment and the obstacle when
    no free route joins two keyframes inside the search box."""
    free_m = clearance_m + pad_m
    search_m = free_m + pad_m  # search a little further out, so the spline's bulges stay clear
    via: dict[int, np.ndarray] = {}
    for _ in range(_MAX_ROUNDS):
        pts, d, seg = path_clearance(shot, grid, via or None)
        bad = sorted({int(s) for s in seg[d < free_m]})
        if not bad:
            return via
        for j in bad:
            a, b = shot.positions[j], shot.positions[j + 1]
            raw = _search(grid, a, b, search_m, search_margin_m)
            if raw is None:
                k = int(np.argmin(np.where(seg == j, d, np.inf)))
                near = sd.nearest(scene, pts[k])
                raise PlanningError(
                    f"shot {shot.shot_id!r}: no collision-free route between keyframes {j} and {j + 1} (segment {j}): the "
                    f"reference passes {float(near.distance[0]):.1f} m from scene object {near.object_names(scene)[0]!r} at "
                    f"{np.round(pts[k], 1).tolist()} and no path through free space at least {free_m:g} m from the scene "
                    f"exists within {search_margin_m:g} m of the segment; move a keyframe, or lower PlannerOptions.clearance_m"
                )
            corners = _shortcut(grid, raw, search_m)
            if j in via and len(corners) - 2 <= len(via[j]):
                # the shortcut corners were not enough (the spline bulges between them): add
                # the midpoints of the raw path between the corners as well
                idx = np.linspace(0, len(raw) - 1, min(len(raw), 2 * len(via[j]) + 3)).round().astype(int)
                corners = raw[np.unique(idx)]
            via[j] = corners[1:-1]
    pts, d, seg = path_clearance(shot, grid, via or None)
    if np.all(d >= free_m):
        return via
    k = int(np.argmin(d))
    near = sd.nearest(scene, pts[k])
    raise PlanningError(
        f"shot {shot.shot_id!r}: the reference between keyframes {int(seg[k])} and {int(seg[k]) + 1} (segment {int(seg[k])}) "
        f"still passes {float(near.distance[0]):.1f} m from scene object {near.object_names(scene)[0]!r} after "
        f"{_MAX_ROUNDS} rounds of routing around it (clearance {clearance_m:g} m); move a keyframe"
    )
