"""Reference functions of progress θ: the chord-length path spline and the framing references.

They describe what a shot asks for, independent of who flies it: the planner optimises
against them and :mod:`studykit.metrics` measures any trajectory (planned, flown, imported)
against them. Everything here is NumPy; :class:`PiecewiseCubic` also evaluates inside CasADi expressions
(with exact derivatives) from *padded parameter vectors*, so that one built solver serves
every shot with up to ``capacity`` keyframes.

* ``r_d(θ)`` (3,): cubic spline (natural end conditions) through the keyframe positions with
  chord-length knots ``θ_j = Σ_{i<j} ‖p_{i+1} − p_i‖``, ``θ ∈ [0, L]``. A :class:`Route` may
  add *via-points* between two keyframes (e.g. around an obstacle): the spline then passes
  through keyframes and via-points on the chord-length knots of all of them, the keyframes
  stay knots, and the other references are interpolated over the keyframes' knots on that
  route (:attr:`Route.keyframe_knots`).
* ``f_t(θ)`` (5,) = ``[p_t, r_t, h_t]``: the keyframes' targets, shape-preserving (PCHIP)
  interpolation on the same knots — no overshoot between two keyframes on the same target.
* ``v_d(θ)`` (3,): the snapped camera-to-target view directions of the keyframes (paper
  Eq. 1–2, with correction 1 of docs/design.md §3: camera *to* target), PCHIP-interpolated; the
  cost normalises it.
* ``ang``: the keyframes' unwrapped camera yaw and pitch, PCHIP-interpolated.
* ``lookat``: the points where the keyframes' centre rays hit the scene, PCHIP-interpolated.

Every keyframe reference takes ``knots`` (K,), the progress of each keyframe; the default is
:func:`chord_knots` of the keyframe positions (no via-points).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
from scipy.interpolate import CubicSpline, PchipInterpolator

from .. import geometry
from ..errors import PlanningError, ShotError
from ..shot import Shot
from . import composition

__all__ = [
    "PiecewiseCubic",
    "Route",
    "route",
    "chord_knots",
    "path_spline",
    "target_spline",
    "keyframe_directions",
    "direction_spline",
    "angle_spline",
    "lookat_points",
    "lookat_spline",
    "capacity_for",
    "RayCast",
    "total_length",
    "path_length",
]

#: ``(origins (K, 3), directions (K, 3)) -> hit points (K, 3)``, NaN rows for misses.
RayCast = Callable[[np.ndarray, np.ndarray], np.ndarray]

# A padded segment starts here, so a progress value inside [0, L] never selects it.
_PAD_START = 1e9


@dataclasses.dataclass(frozen=True, eq=False)
class PiecewiseCubic:
    """``C¹`` piecewise cubic with ``breaks`` (K,) and ``coeffs`` (4, K-1, C) in SciPy's
    ``PPoly`` layout: on segment ``i``, ``f(x) = Σ_m coeffs[m, i] (x - breaks[i])^(3-m)``.

    Outside ``[breaks[0], breaks[-1]]`` the end segments extrapolate.
    """

    breaks: np.ndarray
    coeffs: np.ndarray

    @classmethod
    def from_ppoly(cls, pp) -> "PiecewiseCubic":
        c = np.asarray(pp.c, dtype=float)
        if c.ndim == 2:
            c = c[:, :, None]
        if c.shape[0] < 4:  # low-order pieces (e.g. linear PCHIP through two points)
            c = np.concatenate([np.zeros((4 - c.shape[0],) + c.shape[1:]), c], axis=0)
        return cls(np.asarray(pp.x, dtype=float), c)

    @property
    def n_channels(self) -> int:
        return self.coeffs.shape[2]

    @property
    def n_segments(self) -> int:
        return self.coeffs.shape[1]

    def __call__(self, x, nu: int = 0) -> np.ndarray:
        """Values (or the ``nu``-th derivative) at ``x`` (M,) -> (M, C)."""
        x = np.atleast_1d(np.asarray(x, dtype=float))
        i = np.clip(np.searchsorted(self.breaks, x, side="right") - 1, 0, self.n_segments - 1)
        tau = (x - self.breaks[i])[:, None]
        c = self.coeffs[:, i, :]  # (4, M, C)
        a3, a2, a1, a0 = c[0], c[1], c[2], c[3]
        if nu == 0:
            return ((a3 * tau + a2) * tau + a1) * tau + a0
        if nu == 1:
            return (3 * a3 * tau + 2 * a2) * tau + a1
        if nu == 2:
            return 6 * a3 * tau + 2 * a2
        if nu == 3:
            return 6 * a3 + 0 * tau
        return np.zeros_like(tau * a0)

    def stack(self, other: "PiecewiseCubic") -> "PiecewiseCubic":
        """Channels of both on the same breaks."""
        if not np.array_equal(self.breaks, other.breaks):
            raise PlanningError("internal: references on different knots cannot be stacked")
        return PiecewiseCubic(self.breaks, np.concatenate([self.coeffs, other.coeffs], axis=2))

    def refine(self, breaks) -> "PiecewiseCubic":
        """The same function on ``breaks`` (a superset of :attr:`breaks`, same ends): each
        piece re-expanded about the new break points (Taylor shift of the cubic), so that it
        can be stacked with a spline on more knots."""
        new = np.asarray(breaks, dtype=float)
        if np.array_equal(new, self.breaks):
            return self
        if not (np.isclose(new[0], self.breaks[0]) and np.isclose(new[-1], self.breaks[-1])) or not np.all(
            np.isin(self.breaks, new)
        ):
            raise PlanningError("internal: refine needs a superset of the breaks with the same ends")
        x0 = new[:-1]
        i = np.clip(np.searchsorted(self.breaks, x0, side="right") - 1, 0, self.n_segments - 1)
        d = (x0 - self.breaks[i])[:, None]
        a3, a2, a1, a0 = (self.coeffs[m, i, :] for m in range(4))
        coeffs = np.stack([a3, 3 * a3 * d + a2, (3 * a3 * d + 2 * a2) * d + a1, ((a3 * d + a2) * d + a1) * d + a0])
        return PiecewiseCubic(new, coeffs)

    # -- padded parameter form for CasADi -------------------------------------------------
    def padded(self, capacity: int) -> tuple[np.ndarray, np.ndarray]:
        """``(starts (capacity-1,), coeffs (4, capacity-1, C))``: segment starts and
        coefficients padded with never-selected copies of the last segment."""
        s = self.n_segments
        if s > capacity - 1:
            raise PlanningError(f"internal: {s + 1} keyframes exceed the solver capacity {capacity}")
        starts = np.full(capacity - 1, _PAD_START)
        starts[:s] = self.breaks[:-1]
        coeffs = np.repeat(self.coeffs[:, -1:, :], capacity - 1, axis=1)
        coeffs[:, :s, :] = self.coeffs
        return starts, coeffs

    @staticmethod
    def casadi_eval(x, starts, coeffs, n_channels: int, nu: int = 0):
        """Evaluate a padded piecewise cubic at CasADi scalar ``x``.

        ``starts``: (S,) CasADi/NumPy vector of segment starts; ``coeffs``: flattened
        (4·S·C,) in C order of shape (4, S, C). Returns a (C, 1) expression. The segment is
        selected by step functions (zero derivative), so derivatives flow only through the
        local coordinate: exact inside each segment.
        """
        import casadi as ca

        S = starts.shape[0]

        def c(m, i):
            base = (m * S + i) * n_channels
            return coeffs[base : base + n_channels]

        start = starts[0]
        sel = [c(m, 0) for m in range(4)]
        for i in range(1, S):
            h = x >= starts[i]
            start = start + h * (starts[i] - starts[i - 1])
            for m in range(4):
                sel[m] = sel[m] + h * (c(m, i) - c(m, i - 1))
        tau = x - start
        a3, a2, a1, a0 = sel
        if nu == 0:
            out = ((a3 * tau + a2) * tau + a1) * tau + a0
        elif nu == 1:
            out = (3 * a3 * tau + 2 * a2) * tau + a1
        else:
            raise PlanningError("internal: casadi_eval supports nu in (0, 1)")
        return ca.reshape(out, n_channels, 1)


def capacity_for(n_keyframes: int) -> int:
    """Smallest solver capacity (2, 4, 8, 16, ...) that holds ``n_keyframes``.

    Every spline evaluation in the problem costs one step per padded segment, so small shots
    get small problems; powers of two keep the number of distinct builds low."""
    cap = 2
    while cap < n_keyframes:
        cap *= 2
    return cap


def chord_knots(positions) -> np.ndarray:
    """Chord-length knots (K,) m of keyframe positions (K, 3); the last is the length L."""
    p = np.asarray(positions, dtype=float)
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])


@dataclasses.dataclass(frozen=True, eq=False)
class Route:
    """The points the reference path passes through: ``points`` (M, 3) m — the keyframes and
    any via-points between them, in order — their chord-length ``knots`` (M,) m and
    ``keyframe_index`` (K,), where each keyframe sits in ``points``."""

    points: np.ndarray
    knots: np.ndarray
    keyframe_index: np.ndarray

    @property
    def keyframe_knots(self) -> np.ndarray:
        """Progress θ (K,) m of each keyframe on this route."""
        return self.knots[self.keyframe_index]

    @property
    def length(self) -> float:
        return float(self.knots[-1])


def route(shot: Shot, via=None) -> Route:
    """The :class:`Route` of ``shot``: its keyframes, with ``via`` — a mapping ``{j: points
    (n_j, 3)}`` of extra points the path passes between keyframe ``j`` and ``j + 1`` — in
    between. Without via-points the knots are :func:`chord_knots` of the keyframes."""
    kf = np.asarray(shot.positions, dtype=float)
    via = {} if via is None else dict(via)
    K = len(kf)
    bad = [j for j in via if not isinstance(j, (int, np.integer)) or not 0 <= int(j) < K - 1]
    if bad:
        raise PlanningError(f"shot {shot.shot_id!r}: via-points given for segment(s) {bad}; segments are 0..{K - 2}")
    points, index = [kf[0]], [0]
    for j in range(K - 1):
        extra = np.asarray(via.get(j, np.zeros((0, 3))), dtype=float).reshape(-1, 3)
        if not np.all(np.isfinite(extra)):
            raise PlanningError(f"shot {shot.shot_id!r}: via-points of segment {j} must be finite")
        points.extend(extra)
        points.append(kf[j + 1])
        index.append(len(points) - 1)
    pts = np.asarray(points)
    knots = chord_knots(pts)
    if np.any(np.diff(knots) <= 1e-9):
        raise PlanningError(f"shot {shot.shot_id!r}: two consecutive route points coincide (keyframes or via-points)")
    return Route(points=pts, knots=knots, keyframe_index=np.asarray(index))


def path_spline(shot: Shot, route_: Route | None = None) -> PiecewiseCubic:
    """``r_d(θ)`` (3 channels): natural cubic spline through the keyframe positions (and the
    via-points of ``route_``, when given) on their chord-length knots."""
    r = route_ if route_ is not None else route(shot)
    return PiecewiseCubic.from_ppoly(CubicSpline(r.knots, r.points, axis=0, bc_type="natural"))


def _pchip(knots: np.ndarray, values: np.ndarray) -> PiecewiseCubic:
    return PiecewiseCubic.from_ppoly(PchipInterpolator(knots, values, axis=0))


def _knots(shot: Shot, knots) -> np.ndarray:
    if knots is None:
        return chord_knots(shot.positions)
    k = np.asarray(knots, dtype=float)
    if k.shape != (len(shot.keyframes),) or np.any(np.diff(k) <= 0):
        raise PlanningError(f"shot {shot.shot_id!r}: keyframe knots must be {len(shot.keyframes)} increasing numbers, got {k.tolist()}")
    return k


def _require_targets(shot: Shot, method: str) -> None:
    missing = [i for i, kf in enumerate(shot.keyframes) if kf.target is None]
    if missing:
        raise ShotError(
            f"shot {shot.shot_id!r}: method {method!r} needs a target on every keyframe; keyframe(s) "
            f"{missing} field target is empty (run target identification, or plan with method='ang')"
        )


def target_spline(shot: Shot, size_scales=None, knots=None) -> PiecewiseCubic:
    """``f_t(θ) = [p_t, r_t, h_t]`` (5 channels) through the keyframes' targets.

    ``size_scales`` (K,), optional: factors on each keyframe's target radius and height (the
    planner shrinks targets that cannot be framed whole from their keyframe)."""
    _require_targets(shot, "ours")
    knots = _knots(shot, knots)
    values = np.stack([kf.target.vector for kf in shot.keyframes])
    if size_scales is not None:
        scales = np.asarray(size_scales, float)
        if scales.shape != (len(shot.keyframes),) or not np.all((scales > 0) & np.isfinite(scales)):
            raise PlanningError(
                f"target_spline: size_scales must be {len(shot.keyframes)} positive numbers, got {scales.tolist()}"
            )
        values[:, 3:5] *= scales[:, None]
    return _pchip(knots, values)


def keyframe_directions(shot: Shot, rule: str = "thirds") -> np.ndarray:
    """Snapped unit camera-to-target directions (K, 3) in each keyframe's view frame.

    ``m_j = R(ψ_j, φ_j) (p_t,j − r_d,j) / ‖·‖`` (Eq. 1 with correction 1: camera to target),
    then snapped by the composition ``rule`` (Eq. 2).
    """
    _require_targets(shot, "ours")
    out = []
    for i, kf in enumerate(shot.keyframes):
        d = geometry.world_to_view(kf.target.center, kf.position, kf.yaw, kf.pitch)
        n = np.linalg.norm(d)
        if n < 1e-9:
            raise ShotError(f"shot {shot.shot_id!r}: keyframe {i} field position lies at its target's centre")
        try:
            out.append(composition.desired_direction(d / n, rule, shot.fov_y, shot.aspect))
        except ShotError as exc:
            raise ShotError(f"shot {shot.shot_id!r}: keyframe {i} field yaw/pitch: {exc}") from None
    return np.stack(out)


def direction_spline(shot: Shot, rule: str = "thirds", knots=None) -> PiecewiseCubic:
    """``v_d(θ)`` (3 channels): interpolated snapped view directions (not normalised)."""
    return _pchip(_knots(shot, knots), keyframe_directions(shot, rule))


def angle_spline(shot: Shot, knots=None) -> PiecewiseCubic:
    """Keyframe camera yaw (unwrapped) and pitch (2 channels, rad) over θ (the ANG baseline)."""
    yaw = geometry.unwrap_angles([kf.yaw for kf in shot.keyframes])
    pitch = np.array([kf.pitch for kf in shot.keyframes])
    return _pchip(_knots(shot, knots), np.stack([yaw, pitch], axis=1))


def lookat_points(shot: Shot, ray_cast: RayCast | None, default_distance: float) -> np.ndarray:
    """Where the keyframes' centre rays hit the scene (K, 3); a point ``default_distance`` m
    along the ray where it hits nothing, or when ``ray_cast`` is None."""
    origins = shot.positions
    dirs = np.stack([geometry.forward(kf.yaw, kf.pitch) for kf in shot.keyframes])
    fallback = origins + default_distance * dirs
    if ray_cast is None:
        return fallback
    try:
        hits = np.asarray(ray_cast(origins.copy(), dirs.copy()), dtype=float)
    except Exception as exc:  # a user-supplied callable: say which one failed and why
        raise PlanningError(f"shot {shot.shot_id!r}: ray_cast failed on the keyframe centre rays: {exc}") from exc
    if hits.shape != origins.shape:
        raise PlanningError(
            f"shot {shot.shot_id!r}: ray_cast must return points of shape {origins.shape}, got {hits.shape}"
        )
    miss = ~np.all(np.isfinite(hits), axis=1)
    # a hit (almost) at the camera would make the look-at direction undefined
    near = np.linalg.norm(hits - origins, axis=1) < 1e-3
    bad = miss | np.where(miss, False, near)
    return np.where(bad[:, None], fallback, hits)


def lookat_spline(shot: Shot, ray_cast: RayCast | None, default_distance: float, knots=None) -> PiecewiseCubic:
    """Look-at points ``ℓ(θ)`` (3 channels) of the LOOK-AT baseline."""
    return _pchip(_knots(shot, knots), lookat_points(shot, ray_cast, default_distance))


def total_length(shot: Shot) -> float:
    """Chord length L (m) of the keyframe path."""
    return float(chord_knots(shot.positions)[-1])


def path_length(spline: PiecewiseCubic, n: int = 400) -> float:
    """Arc length (m) of a path spline, by dense sampling."""
    x = np.linspace(spline.breaks[0], spline.breaks[-1], n)
    return float(np.sum(np.linalg.norm(np.diff(spline(x), axis=0), axis=1)))
