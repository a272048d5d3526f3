r"""Cost terms as declarations: ``(name, expression, weight)`` summed over the stages (Eq. 16).

A :class:`CostTerm` is an unweighted expression of one :class:`~studykit.planner.stage.Stage`
and a weight computed from the options at solve time (a parameter of the built problem, so a
new weight never rebuilds it). ``running`` terms — what the viewer sees: path deviation,
framing, visibility — are weighted by each stage's share of the flight's time
(``PlannerOptions.running_cost = "time"``: ``ρ = T / T_ref``) or by 1 per stage (``"stage"``,
Eq. 12 literally); the smoothness terms stay per stage. ``terminal`` terms are also added at
the last stage (terms that read the input are not). ``group`` collects terms for the solver
report (``stats["cost_<group>"]``).

The base terms of every method::

    contour       ‖ε_c‖²                   w_contour      running   (group position)
    lag           ε_l²                     w_lag          running   (group position)
    jerk          ‖j_lin‖²                 w_jerk                   (group jerk)
    angular_jerk  ‖j_ang‖²                 w_angular_jerk           (group jerk)
    end_time      T                        w_end_time
    progress      v²                       w_progress     stages only

with ``ε = r − r_d(θ)`` split along the path tangent ``r_d'(θ)`` into lag ``ε_l`` and contour
``ε_c``. A method adds its orientation terms (:mod:`studykit.planner.registry`); another module
may add terms of its own (e.g. a scene's occlusion penalty) through the problem instance.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from ..errors import PlanningError

__all__ = ["CostTerm", "base_terms"]


@dataclasses.dataclass(frozen=True)
class CostTerm:
    """One term: ``weight(options) · [ρ] · expression(stage)`` at every stage.

    ``weight``: a callable of the :class:`~studykit.planner.options.PlannerOptions` (or a
    number) giving the weight of the *normalised* expression."""

    name: str
    expression: Callable
    weight: Callable | float = 1.0
    running: bool = False
    terminal: bool = True
    group: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise PlanningError(f"CostTerm.name must be a non-empty string, got {self.name!r}")
        if not callable(self.expression):
            raise PlanningError(f"CostTerm {self.name!r}: expression must be a callable of a Stage")

    @property
    def report_as(self) -> str:
        return self.group or self.name

    def weight_value(self, options) -> float:
        w = self.weight(options) if callable(self.weight) else self.weight
        w = float(w)
        if not w >= 0.0:
            raise PlanningError(f"cost term {self.name!r}: weight must be >= 0, got {w!r}")
        return w


def _position_error(st):
    import casadi as ca

    e = st.position - st.ref("rx", "ry", "rz")
    d = st.dref("rx", "ry", "rz")
    tangent = d / ca.sqrt(ca.sumsqr(d) + 1e-9)
    return e, ca.dot(tangent, e)


def _contour(st):
    import casadi as ca

    e, lag = _position_error(st)
    return ca.sumsqr(e) - lag**2


def _lag(st):
    return _position_error(st)[1] ** 2


def base_terms() -> tuple[CostTerm, ...]:
    """The terms every method shares (see the module docstring)."""
    import casadi as ca

    return (
        CostTerm("contour", _contour, lambda o: o.w_contour, running=True, group="position"),
        CostTerm("lag", _lag, lambda o: o.w_lag, running=True, group="position"),
        CostTerm("jerk", lambda st: ca.sumsqr(st.state("jerk_linear")), lambda o: o.w_jerk, group="jerk"),
        CostTerm("angular_jerk", lambda st: ca.sumsqr(st.state("jerk_angular")), lambda o: o.w_angular_jerk, group="jerk"),
        CostTerm("end_time", lambda st: st.end_time, lambda o: o.w_end_time),
        CostTerm("progress", lambda st: st.progress_acceleration**2, lambda o: o.w_progress, terminal=False),
    )
