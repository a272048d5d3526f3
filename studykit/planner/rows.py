r"""Path constraints as one table of named rows ``(name, expression, lower, upper)``.

Every limit the planner keeps is one :class:`PathRow`. From the table come

* the NLP's bounds: a row whose expression *names* a part of the stage state or input
  (``"velocity_x"``, ``"snap_linear"``, ``"theta"``; see :mod:`.layout`) becomes simple bounds
  on those variables, any other row a constraint ``lower ≤ g(stage) ≤ upper`` of every stage
  (and of the last one when ``terminal``). With ``PlannerOptions.midpoint_limits`` (the
  re-solve after a violation between the stages) a ``hull`` row is also imposed at the three
  inner Bézier control points of each stage's motion (:meth:`~.stage.Stage.hull`: for a row
  convex in the state this makes it hold *everywhere* between the stages), a ``midpoint`` row
  at the stage's midpoint;
* the check *between* the stages after the solve (:meth:`RowTable.dense_violations`): every
  ``dense`` row evaluated on the exact motion between the stages against its bounds *without*
  the safety margin;
* the :class:`~studykit.errors.PlanningError` that names the row, its quantity and when it
  is exceeded.

Bounds are functions of a :class:`BoundContext` (the shot's limits, the options, the safety
margin, the path length), so that the NLP asks for the margin and the check does not.
``squared`` rows are imposed as ``g² ≤ upper²`` (smooth at zero, e.g. ``‖v‖²``) and checked
as ``g``. Another module adds rows by passing them to the problem instance (e.g. a scene's
``PathRow("clearance", lambda st: d(st.position) - clearance_m, 0, inf)``); see
:class:`studykit.planner.instance.ProblemInstance`.

The base table (all of :class:`~studykit.model.VehicleLimits`, Eq. 13 and Eq. 15)::

    speed            ‖ṙ‖               ≤ k v_max                    squared, hull
    acceleration     ‖a + g‖           ≤ k a_max                    squared, hull
    camera_yaw_step  Δ(ψ_q + ψ_g)      ∈ ±Δ_max   per stage (Eq. 13)
    pitch_step       Δφ_g              ∈ ±Δ_max   per stage
    altitude         y                 ≥ y_min + 10 m·margin        hull
    gimbal_yaw       ψ_g               ∈ ±k ψ_g,max                  hull
    gimbal_pitch     φ_g               ∈ [φ_min, φ_max] shrunk by margin·span/2   hull
    horizontal_velocity ẋ, ż           ∈ ±k v_max
    vertical_speed   ẏ                 ∈ ±k v_vert                  hull
    yaw_rate, gimbal_yaw_rate, gimbal_pitch_rate  ∈ ±k rate_max     hull
    thrust           a                 ∈ (0, g, 0) ± k a_max per axis
    angular_acceleration, jerk, angular_jerk       ∈ ±k …, ±j_max, ±j_ang,max   (hull, -, -)
    snap, angular_snap (inputs)        ∈ ±snap_max, ±snap_ang,max
    progress_acceleration v            ∈ ±v_θ,max                  (Eq. 15)
    progress θ ∈ [0, L],  progress_rate θ̇ ∈ [0, θ̇_max],  end_time T ∈ [T_min, T_max]

with ``k = 1 − PlannerOptions.limit_margin`` in the NLP and ``k = 1`` in the check.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from .. import model
from ..errors import PlanningError
from .layout import NU, NX, U, X

__all__ = ["BoundContext", "PathRow", "RowTable", "base_rows"]

inf = math.inf


@dataclasses.dataclass(frozen=True)
class BoundContext:
    """What row bounds depend on: ``limits`` (VehicleLimits), ``options`` (PlannerOptions),
    ``margin`` (the fraction by which limits are tightened; 0 for the check between stages)
    and ``length`` (the reference path's length L, m)."""

    limits: Any
    options: Any
    margin: float
    length: float

    @property
    def k(self) -> float:
        return 1.0 - self.margin


Bound = Callable[[BoundContext], Any]


@dataclasses.dataclass(frozen=True)
class PathRow:
    """One named row: ``lower ≤ expression ≤ upper``.

    ``expression``: the name of a part of the stage state or input (:data:`.layout.X`,
    :data:`.layout.U`), a tuple of such names, or a callable ``f(stage) -> CasADi expression``
    on a :class:`~studykit.planner.stage.Stage`. ``lower``/``upper``: numbers (or one per
    entry) or callables of a :class:`BoundContext`. ``quantity`` names what the row limits in
    messages (default: ``name``), ``unit`` its unit; ``scale(ctx)`` what a violation is
    measured relative to (default: the largest finite bound magnitude, at least 1e-9)."""

    name: str
    expression: str | tuple[str, ...] | Callable
    lower: Any = -inf
    upper: Any = inf
    squared: bool = False
    terminal: bool = True
    midpoint: bool = False
    hull: bool = False
    dense: bool = True
    quantity: str | None = None
    unit: str = ""
    scale: Bound | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise PlanningError(f"PathRow.name must be a non-empty string, got {self.name!r}")
        if not (callable(self.expression) or isinstance(self.expression, (str, tuple))):
            raise PlanningError(f"PathRow {self.name!r}: expression must be a layout part name or a callable, got {self.expression!r}")
        if self.is_box:
            for part in self.parts:
                if part not in X.names() and part not in U.names():
                    raise PlanningError(
                        f"PathRow {self.name!r}: {part!r} is not a part of the stage state or input; expected one of "
                        f"{sorted(set(X.names()) | set(U.names()))}"
                    )
            if self.squared:
                raise PlanningError(f"PathRow {self.name!r}: a simple bound cannot be squared")

    @property
    def is_box(self) -> bool:
        return not callable(self.expression)

    @property
    def parts(self) -> tuple[str, ...]:
        return (self.expression,) if isinstance(self.expression, str) else tuple(self.expression)

    @property
    def on_input(self) -> bool:
        return self.is_box and all(p in U.names() and p not in X.names() for p in self.parts)

    def indices(self) -> list[int]:
        layout = U if self.on_input else X
        return [i for p in self.parts for i in layout.indices(p)]

    def bounds(self, ctx: BoundContext, size: int) -> tuple[np.ndarray, np.ndarray]:
        """``(lower (size,), upper (size,))`` in the row's own units (not squared)."""

        def value(b):
            v = b(ctx) if callable(b) else b
            return np.broadcast_to(np.asarray(v, dtype=float), (size,)).copy()

        return value(self.lower), value(self.upper)

    def violation_scale(self, ctx: BoundContext, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        if self.scale is not None:
            return np.broadcast_to(np.asarray(self.scale(ctx), dtype=float), lo.shape)
        mags = np.where(np.isfinite(hi), np.abs(hi), 0.0)
        mags = np.maximum(mags, np.where(np.isfinite(lo), np.abs(lo), 0.0))
        return np.maximum(mags, 1e-9)


def _symmetric(get: Callable[[BoundContext], Any], margin: bool = True) -> tuple[Bound, Bound]:
    """``(lower, upper)`` = ``∓k·get(ctx)`` (``k = 1`` when ``margin`` is off)."""

    def upper(ctx):
        return (ctx.k if margin else 1.0) * np.asarray(get(ctx), dtype=float)

    return (lambda ctx: -upper(ctx)), upper


def _pitch_lower(ctx):
    lim = ctx.limits
    return lim.gimbal_pitch_min + ctx.margin * (lim.gimbal_pitch_max - lim.gimbal_pitch_min) / 2


def _pitch_upper(ctx):
    lim = ctx.limits
    return lim.gimbal_pitch_max - ctx.margin * (lim.gimbal_pitch_max - lim.gimbal_pitch_min) / 2


def _thrust(sign: float):
    def bound(ctx):
        a = ctx.k * ctx.limits.max_acceleration
        return np.array([0.0, model.GRAVITY, 0.0]) + sign * a

    return bound


def _progress_rate_max(ctx):
    o = ctx.options
    return o.progress_rate_max if o.progress_rate_max is not None else 1.5 * ctx.limits.max_speed


def base_rows() -> tuple[PathRow, ...]:
    """The planner's own rows (see the module docstring), in the order the NLP uses."""
    import casadi as ca

    def L(name):  # a vehicle limit by name
        return lambda ctx: getattr(ctx.limits, name)

    def step(ctx):
        return ctx.options.max_angle_change

    return (
        PathRow("speed", lambda st: ca.sumsqr(st.state("velocity")), upper=lambda c: c.k * c.limits.max_speed,
                squared=True, hull=True, unit="m/s"),
        PathRow("acceleration", lambda st: ca.sumsqr(st.acceleration), upper=lambda c: c.k * c.limits.max_acceleration,
                squared=True, hull=True, unit="m/s²"),
        PathRow("camera_yaw_step", lambda st: st.next_state[model.STATE.quad_yaw] + st.next_state[model.STATE.gimbal_yaw] - st.camera_yaw,
                lower=lambda c: -step(c), upper=step, terminal=False, dense=False, unit="rad"),
        PathRow("pitch_step", lambda st: st.next_state[model.STATE.gimbal_pitch] - st.camera_pitch,
                lower=lambda c: -step(c), upper=step, terminal=False, dense=False, unit="rad"),
        PathRow("altitude", "altitude", lower=lambda c: c.limits.min_altitude + 10.0 * c.margin, unit="m", hull=True,
                scale=lambda c: max(1.0, c.limits.min_altitude)),
        PathRow("gimbal_yaw", "gimbal_yaw", *_symmetric(L("gimbal_yaw_max")), unit="rad", hull=True,
                scale=lambda c: max(c.limits.gimbal_yaw_max, 1e-9)),
        PathRow("gimbal_pitch", "gimbal_pitch", _pitch_lower, _pitch_upper, unit="rad", hull=True,
                scale=lambda c: c.limits.gimbal_pitch_max - c.limits.gimbal_pitch_min),
        PathRow("horizontal_velocity", ("velocity_x", "velocity_z"), *_symmetric(L("max_speed")), dense=False, unit="m/s"),
        PathRow("vertical_speed", "vertical_speed", *_symmetric(L("max_vertical_speed")), hull=True, unit="m/s"),
        PathRow("yaw_rate", "quad_yaw_rate", *_symmetric(L("max_yaw_rate")), hull=True, unit="rad/s"),
        PathRow("gimbal_yaw_rate", "gimbal_yaw_rate", *_symmetric(L("max_gimbal_yaw_rate")), hull=True, unit="rad/s"),
        PathRow("gimbal_pitch_rate", "gimbal_pitch_rate", *_symmetric(L("max_gimbal_pitch_rate")), hull=True, unit="rad/s"),
        PathRow("thrust", "thrust", _thrust(-1.0), _thrust(1.0), dense=False, unit="m/s²"),
        PathRow("angular_acceleration", "angular_acceleration", *_symmetric(L("max_angular_acceleration")), hull=True,
                unit="rad/s²"),
        PathRow("jerk", "jerk_linear", *_symmetric(L("max_jerk"), margin=False), unit="m/s³"),
        PathRow("angular_jerk", "jerk_angular", *_symmetric(L("max_angular_jerk"), margin=False), unit="rad/s³"),
        PathRow("snap", "snap_linear", *_symmetric(L("max_snap"), margin=False), unit="m/s⁴"),
        PathRow("angular_snap", "snap_angular", *_symmetric(L("max_angular_snap"), margin=False), unit="rad/s⁴"),
        PathRow("progress_acceleration", "progress_acceleration",
                *_symmetric(lambda c: c.options.max_progress_acceleration, margin=False), dense=False, unit="m/s²"),
        PathRow("progress", "theta", 0.0, lambda c: c.length, dense=False, unit="m"),
        PathRow("progress_rate", "theta_rate", 0.0, _progress_rate_max, dense=False, unit="m/s"),
        PathRow("end_time", "end_time", lambda c: c.options.min_end_time, lambda c: c.options.max_end_time, dense=False, unit="s"),
    )


class RowTable:
    """A compiled table: which rows are simple bounds, which are stage constraints, and the
    order of the constraint rows (stage rows, then midpoint rows; terminal rows at X_N)."""

    def __init__(self, rows: Sequence[PathRow]):
        names = [r.name for r in rows]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise PlanningError(f"path rows must have distinct names; {dup} appear more than once")
        self.rows = tuple(rows)
        self.box = tuple(r for r in self.rows if r.is_box)
        self.path = tuple(r for r in self.rows if not r.is_box)
        self.hull = tuple(r for r in self.rows if r.hull)
        self.midpoint = tuple(r for r in self.rows if r.midpoint and not r.hull)
        self.terminal = tuple(r for r in self.path if r.terminal)
        self.dense = tuple(r for r in self.rows if r.dense)

    def __getitem__(self, name: str) -> PathRow:
        for r in self.rows:
            if r.name == name:
                return r
        raise KeyError(name)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(r.name for r in self.rows)

    # -- symbolic rows ---------------------------------------------------------------------
    @staticmethod
    def _expr(row: PathRow, stage):
        """The row's expression on ``stage`` (a box row reads the named variables)."""
        import casadi as ca

        if row.is_box:
            src = stage.u if row.on_input else ca.vertcat(stage.s, stage.x[model.N_STATE :])
            return ca.vertcat(*(src[i] for i in row.indices()))
        return ca.vec(row.expression(stage))

    def stage_rows(self, stage, between: bool) -> tuple[list, list[tuple[PathRow, int]]]:
        """Constraint expressions of one stage and, per entry, its ``(row, size)``: the path
        rows, then (``between``) every hull row at the stage's three inner control points and
        every other midpoint row at ``τ = Δt/2``."""
        exprs, layout = [], []

        def add(row, st):
            e = self._expr(row, st)
            exprs.append(e)
            layout.append((row, e.shape[0]))

        for row in self.path:
            add(row, stage)
        if between:
            for control in stage.hull() if self.hull else ():
                for row in self.hull:
                    add(row, control)
            mid = stage.at(0.5) if self.midpoint else None
            for row in self.midpoint:
                add(row, mid)
        return exprs, layout

    def terminal_rows(self, stage) -> tuple[list, list[tuple[PathRow, int]]]:
        exprs, layout = [], []
        for row in self.terminal:
            e = self._expr(row, stage)
            exprs.append(e)
            layout.append((row, e.shape[0]))
        return exprs, layout

    def dense_rows(self, stage) -> tuple[list, list[tuple[PathRow, int]]]:
        """State-only expressions of the ``dense`` constraint rows (for the check)."""
        exprs, layout = [], []
        for row in self.dense:
            if row.is_box or not row.terminal:
                continue  # box rows are read from the samples; input-dependent rows need u
            e = self._expr(row, stage)
            exprs.append(e)
            layout.append((row, e.shape[0]))
        return exprs, layout

    # -- numeric bounds --------------------------------------------------------------------
    @staticmethod
    def _nlp_bounds(row: PathRow, ctx: BoundContext, size: int) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = row.bounds(ctx, size)
        if row.squared:
            return np.full(size, -inf), np.where(np.isfinite(hi), np.sign(hi) * hi**2, inf)
        return lo, hi

    def variable_bounds(self, ctx: BoundContext) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(lo_x (NX,), hi_x, lo_u (NU,), hi_u)`` of one stage from the box rows."""
        lx, hx = np.full(NX, -inf), np.full(NX, inf)
        lu, hu = np.full(NU, -inf), np.full(NU, inf)
        for row in self.box:
            idx = row.indices()
            lo, hi = row.bounds(ctx, len(idx))
            if row.on_input:
                lu[idx], hu[idx] = lo, hi
            else:
                lx[idx], hx[idx] = lo, hi
        return lx, hx, lu, hu

    def constraint_bounds(self, ctx: BoundContext, layout: list[tuple[PathRow, int]]) -> tuple[list[float], list[float]]:
        lo, hi = [], []
        for row, size in layout:
            a, b = self._nlp_bounds(row, ctx, size)
            lo += list(a)
            hi += list(b)
        return lo, hi

    # -- the check between the stages -------------------------------------------------------
    def dense_violations(self, ctx: BoundContext, times, states, inputs, stage_times, expr_values=None, expr_layout=()) -> dict:
        """Worst violation per dense row on samples between the stages, relative to the row's
        scale, with bounds from ``ctx`` (margin 0 for the vehicle's own limits).

        ``states`` (M, NX) at ``times`` (M,); ``inputs`` (N, NU) at ``stage_times`` (N,);
        ``expr_values`` (M, n) the dense expression rows' values in ``expr_layout`` order.
        Returns ``{"rows": {name: (violation, time_s, peak value, bound)}, "worst_violation",
        "worst_quantity", "worst_time_s"}``; a violation ≤ 0 means the row holds."""
        out: dict[str, tuple[float, float, float, float]] = {}

        def record(row: PathRow, values: np.ndarray, at: np.ndarray) -> None:
            values = np.asarray(values, float).reshape(len(at), -1)
            lo, hi = row.bounds(ctx, values.shape[1])
            if row.squared:
                values = np.sqrt(np.maximum(values, 0.0))
            scale = row.violation_scale(ctx, lo, hi)
            with np.errstate(invalid="ignore"):
                over = np.where(np.isfinite(hi), (values - hi) / scale, -inf)
                under = np.where(np.isfinite(lo), (lo - values) / scale, -inf)
            v = np.maximum(over, under)
            flat = int(np.argmax(v))
            i, j = np.unravel_index(flat, v.shape)
            peak = float(np.abs(values[i, j])) if np.isfinite(hi[j]) and np.isfinite(lo[j]) else float(values[i, j])
            bound = float(hi[j]) if over[i, j] >= under[i, j] else float(lo[j])
            out[row.name] = (float(v[i, j]), float(at[i]), peak, bound)

        for row in self.dense:
            if row.is_box:
                if row.on_input:
                    record(row, inputs[:, row.indices()], stage_times)
                else:
                    record(row, states[:, row.indices()], times)
        col = 0
        for row, size in expr_layout:
            record(row, expr_values[:, col : col + size], times)
            col += size
        worst = max(out.items(), key=lambda kv: kv[1][0]) if out else ("", (-inf, math.nan, math.nan, math.nan))
        return {"rows": out, "worst_violation": worst[1][0], "worst_quantity": worst[0], "worst_time_s": worst[1][1]}

    def describe(self, name: str) -> str:
        row = self[name]
        return row.quantity or row.name.replace("_", " ")
