r"""The planning methods as objects in one registry.

A method is one class: its reference channels over θ (beyond the path ``r_d``), how it builds
them for a shot, its orientation cost terms and their weights, and the camera orientation its
initial guess flies with. :func:`register` adds a class; :func:`methods` lists the registered
names (what the CLI, colour maps and the analysis take), :func:`get` returns one::

    ours     w_f c_f / σ_f² + w_v c_v / σ_v²      framing Eq. 3 + visibility Eq. 11 (corrected)
    ours-cf  w_f c_f / σ_f²                       framing only (the paper's ablation)
    ang      w_a ((ψ_q+ψ_g − ψ_ref(θ))² + (φ_g − φ_ref(θ))²) / σ_a²   keyframe angles (unwrapped)
    lookat   w_l c_f(ℓ(θ), centre) / σ_f²          forward axis towards interpolated ray hits

Methods with the same ``structure`` (and so the same channels and cost expressions) share one
built problem: LOOK-AT is the framing term with the look-at point as target and the image
centre as desired direction, so it shares ``ours-cf``'s.

Adding a fifth method is one class in one file::

    @register
    class Orbit(Method):
        name = "orbit-look"
        channels = ("px", "py", "pz")
        def reference(self, inst): ...            # PiecewiseCubic of `channels` on inst.keyframe_theta
        def terms(self): return (CostTerm("orientation", ..., lambda o: ..., running=True),)
        def orientation(self, ref, positions): ... # (yaw, pitch) for the initial guess
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ..errors import PlannerArgumentError
from ..framing import reference
from . import terms
from .costs import CostTerm

__all__ = ["Method", "register", "unregister", "get", "methods", "METHODS", "Ours", "OursCF", "Ang", "LookAt"]

_REGISTRY: dict[str, "Method"] = {}


class Method:
    """Base class of a planning method (see the module docstring).

    Class attributes: ``name`` (the public name), ``channels`` (reference channel names after
    ``rx, ry, rz``), ``structure`` (problems are shared between methods of equal structure;
    default: ``name``), ``needs_targets`` (every keyframe must have a target) and
    ``fits_targets`` (targets that cannot be framed whole are shrunk for this method)."""

    name: ClassVar[str] = ""
    channels: ClassVar[tuple[str, ...]] = ()
    structure: ClassVar[str | None] = None
    needs_targets: ClassVar[bool] = True
    fits_targets: ClassVar[bool] = False

    @property
    def problem_structure(self) -> str:
        return self.structure or self.name

    def reference(self, inst) -> reference.PiecewiseCubic:
        """The method's channels over θ on the keyframes' knots ``inst.keyframe_theta``
        (``inst`` is the :class:`~studykit.planner.instance.ProblemInstance`)."""
        raise PlannerArgumentError(f"method {self.name!r} does not define its reference channels")

    def terms(self) -> tuple[CostTerm, ...]:
        """The method's own cost terms (the orientation terms)."""
        return ()

    def weights(self, options) -> dict[str, float]:
        """Weights of :meth:`terms` by term name (default: each term's own weight)."""
        return {t.name: t.weight_value(options) for t in self.terms()}

    def orientation(self, ref: dict[str, np.ndarray], positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Camera yaw and pitch (rad, (M,) each) the orientation term asks for, given the
        reference channels ``ref`` (name -> (M,)) at the guess's progress and the camera
        ``positions`` (M, 3)."""
        raise PlannerArgumentError(f"method {self.name!r} does not define its initial orientation")

    def guess_orientation(self, inst, ref: dict[str, np.ndarray], positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Camera yaw and pitch (rad, (M,) each) of the initial guess at ``positions`` (M, 3)
        (``inst``: the :class:`~studykit.planner.instance.ProblemInstance`); default
        :meth:`orientation`. A method whose orientation terms pull apart overrides it."""
        return self.orientation(ref, positions)

    def __repr__(self) -> str:
        return f"<method {self.name!r}>"


def register(cls: type[Method]) -> type[Method]:
    """Class decorator: add a :class:`Method` subclass to the registry under ``cls.name``."""
    if not (isinstance(cls, type) and issubclass(cls, Method)):
        raise PlannerArgumentError(f"register: expected a Method subclass, got {cls!r}")
    if not isinstance(cls.name, str) or not cls.name:
        raise PlannerArgumentError(f"register: {cls.__name__}.name must be a non-empty string")
    _REGISTRY[cls.name] = cls()
    return cls


def unregister(name: str) -> None:
    """Remove a method from the registry (for tests and plug-ins)."""
    _REGISTRY.pop(name, None)


def methods() -> tuple[str, ...]:
    """Names of the registered methods, in registration order."""
    return tuple(_REGISTRY)


def get(method) -> Method:
    """The registered :class:`Method` named ``method`` (or ``method`` itself when it is one);
    raises :class:`~studykit.errors.PlannerArgumentError` naming the choices otherwise."""
    if isinstance(method, Method):
        return method
    if not isinstance(method, str):
        raise PlannerArgumentError(f"plan: method must be a string, one of {list(methods())}, got {type(method).__name__}")
    try:
        return _REGISTRY[method]
    except KeyError:
        raise PlannerArgumentError(f"plan: method must be one of {list(methods())}, got {method!r}") from None


def _view_towards(ref: dict[str, np.ndarray], positions: np.ndarray, view: np.ndarray):
    target = np.stack([ref["px"], ref["py"], ref["pz"]], axis=1)
    d = target - positions
    d = np.where(np.linalg.norm(d, axis=1, keepdims=True) < 1e-6, [[1.0, 0.0, 0.0]], d)
    return terms.view_yaw_pitch_for_direction(d, view)


def _framing(st):
    pv = terms.target_in_view(st.ref("px", "py", "pz"), st.position, st.camera_yaw, st.camera_pitch)
    return terms.framing_cost(pv, st.ref("vx", "vy", "vz"))


def _visibility(st):
    pv = terms.target_in_view(st.ref("px", "py", "pz"), st.position, st.camera_yaw, st.camera_pitch)
    return terms.visibility_cost(pv, st.ref("radius"), st.ref("height"), st.camera_pitch, st.normals)


@register
class Ours(Method):
    """The paper's method: framing (Eq. 3) and visibility (Eq. 11, corrected)."""

    name = "ours"
    channels = ("px", "py", "pz", "radius", "height", "vx", "vy", "vz")
    fits_targets = True

    def reference(self, inst):
        targets = reference.target_spline(inst.shot, inst.target_scales, knots=inst.keyframe_theta)
        return targets.stack(reference.direction_spline(inst.shot, inst.options.rule, knots=inst.keyframe_theta))

    def terms(self):
        return (
            CostTerm("orientation", _framing, lambda o: o.w_framing / o.framing_scale_rad**2, running=True),
            CostTerm("visibility", _visibility, lambda o: o.w_visibility / o.visibility_scale**2, running=True),
        )

    def orientation(self, ref, positions):
        return _view_towards(ref, positions, np.stack([ref["vx"], ref["vy"], ref["vz"]], axis=1))

    def guess_orientation(self, inst, ref, positions):
        """The orientation that puts the target's centre on its screen point, turned (at the
        stages where that crops the target) to the least weighted framing + visibility cost of
        the stage: a large target framed on a third often does not fit there, and starting
        IPOPT from the crop cost it twice the iterations on the example study."""
        yaw, pitch = self.orientation(ref, positions)
        o = inst.options
        weights = (o.w_framing / o.framing_scale_rad**2, o.w_visibility / o.visibility_scale**2)
        lim = inst.shot.limits
        half = (0.5 * inst.shot.fov_x, 0.5 * inst.shot.fov_y)
        return _least_cost_orientation(ref, positions, yaw, pitch, inst.normals, weights, half, (lim.gimbal_pitch_min, lim.gimbal_pitch_max))


def _stage_costs(ref, positions, yaw, pitch, normals, weights):
    """Weighted framing + visibility cost (M, G) of yaw/pitch candidates (M, G) at ``positions`` (M, 3)."""
    from .. import geometry

    target = np.stack([ref["px"], ref["py"], ref["pz"]], axis=1)[:, None, :]
    view = np.stack([ref["vx"], ref["vy"], ref["vz"]], axis=1)[:, None, :]
    pv = geometry.world_to_view(np.broadcast_to(target, yaw.shape + (3,)), positions[:, None, :], yaw, pitch)
    cf = terms.framing_cost(pv, np.broadcast_to(view, pv.shape))
    cv = terms.visibility_cost(pv, ref["radius"][:, None], ref["height"][:, None], pitch, normals)
    return weights[0] * cf + weights[1] * cv


_TURN_GAIN = 0.1  # a stage's turn is kept when it leaves at most this share of the stage's cost


def _least_cost_orientation(ref, positions, yaw, pitch, normals, weights, half, pitch_range, n: int = 9, rounds: int = 4):
    """``(yaw, pitch)`` (M,) minimising :func:`_stage_costs` per stage: from the given
    orientation, an ``n`` × ``n`` grid of turns within the half fields of view ``half``
    (yaw, pitch) rad, shrunk around the best each round; stages without a crop keep theirs."""
    yaw, pitch = np.array(yaw, float), np.array(pitch, float)
    lo, hi = pitch_range
    crop = _stage_costs(ref, positions, yaw[:, None], pitch[:, None], normals, (0.0, weights[1]))[:, 0]
    todo = np.flatnonzero(crop > 0.0)
    if not len(todo):
        return yaw, pitch
    sub = {k: v[todo] for k, v in ref.items()}
    pos, y, p = positions[todo], yaw[todo], pitch[todo]
    best = first = _stage_costs(sub, pos, y[:, None], p[:, None], normals, weights)[:, 0]
    step = np.array(half, float)
    grid = np.linspace(-1.0, 1.0, n)
    dy, dp = (g.ravel() for g in np.meshgrid(grid, grid, indexing="ij"))
    for _ in range(rounds):
        cy = y[:, None] + step[0] * dy[None, :]
        cp = np.clip(p[:, None] + step[1] * dp[None, :], lo, hi)
        cost = _stage_costs(sub, pos, cy, cp, normals, weights)
        k = np.argmin(cost, axis=1)
        rows = np.arange(len(todo))
        better = cost[rows, k] < best
        y = np.where(better, cy[rows, k], y)
        p = np.where(better, cp[rows, k], p)
        best = np.minimum(best, cost[rows, k])
        step = step * 2.0 / (n - 1)
    # where no turn removes most of the cost the target does not fit from there: the path
    # itself has to move, and a partial turn only points the solver at another local optimum
    keep = best <= _TURN_GAIN * first
    yaw[todo[keep]], pitch[todo[keep]] = y[keep], p[keep]
    return yaw, pitch


@register
class OursCF(Method):
    """The paper's ablation: the framing term alone."""

    name = "ours-cf"
    structure = "framing"
    channels = ("px", "py", "pz", "vx", "vy", "vz")

    def reference(self, inst):
        targets = reference.target_spline(inst.shot, knots=inst.keyframe_theta)
        centres = reference.PiecewiseCubic(targets.breaks, targets.coeffs[:, :, 0:3])
        return centres.stack(reference.direction_spline(inst.shot, inst.options.rule, knots=inst.keyframe_theta))

    def terms(self):
        return (CostTerm("orientation", _framing, lambda o: o.w_framing / o.framing_scale_rad**2, running=True),)

    def orientation(self, ref, positions):
        return _view_towards(ref, positions, np.stack([ref["vx"], ref["vy"], ref["vz"]], axis=1))


@register
class Ang(Method):
    """Baseline: track the keyframes' camera yaw and pitch, interpolated over θ."""

    name = "ang"
    channels = ("yaw", "pitch")
    needs_targets = False

    def reference(self, inst):
        return reference.angle_spline(inst.shot, knots=inst.keyframe_theta)

    def terms(self):
        def angles(st):
            return (st.camera_yaw - st.ref("yaw")) ** 2 + (st.camera_pitch - st.ref("pitch")) ** 2

        return (CostTerm("orientation", angles, lambda o: o.w_angle / o.angle_scale_rad**2, running=True),)

    def orientation(self, ref, positions):
        return ref["yaw"], ref["pitch"]


@register
class LookAt(OursCF):
    """Baseline: the camera's forward axis towards the points where the keyframes' centre rays
    hit the scene (``ray_cast``), interpolated over θ: ours-cf's problem with the look-at
    point as target and the image centre as the desired direction."""

    name = "lookat"
    needs_targets = False

    def reference(self, inst):
        look = reference.lookat_spline(inst.shot, inst.ray_cast, inst.options.lookat_default_distance, knots=inst.keyframe_theta)
        centre = np.zeros((4, look.n_segments, 3))
        centre[3, :, 0] = 1.0  # the constant view direction (1, 0, 0): the image centre
        return look.stack(reference.PiecewiseCubic(look.breaks, centre))

    def weights(self, options):
        return {"orientation": options.w_lookat / options.framing_scale_rad**2}

    def orientation(self, ref, positions):
        return _view_towards(ref, positions, np.tile([1.0, 0.0, 0.0], (len(positions), 1)))


#: The built-in methods (the registry may hold more; :func:`methods` lists them all).
METHODS = methods()
