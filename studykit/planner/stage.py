"""One stage of the problem as named CasADi symbols: what a path-constraint row or a cost term
is written against.

A :class:`Stage` holds the stage's state ``x`` and input ``u`` (see :mod:`.layout`), the shot's
parameter vector split into named blocks, and the reference channels evaluated at the stage's
progress θ. Rows and cost terms read it by name::

    stage.state("velocity")              # (3, 1) m/s
    stage.ref("px", "py", "pz")          # the interpolated target centre at θ_k
    stage.weight("jerk")                 # the weight parameter of the term "jerk"
    stage.param("clearance_grid")        # a parameter block an extension declared
    stage.next_state                     # the model state at the end of the stage
    stage.at(0.5)                        # the same stage at τ = Δt/2 (state moved exactly)
"""

from __future__ import annotations

from functools import cached_property

from .. import model
from .layout import U, X

__all__ = ["Stage"]


def _bernstein_inverse():
    """``M⁻¹`` of the degree-4 Bernstein basis sampled at τ/Δt = 0, ¼, ½, ¾, 1: control
    points = ``M⁻¹ @ values`` at those times."""
    import math

    import numpy as np

    t = np.linspace(0.0, 1.0, 5)
    M = np.array([[math.comb(4, i) * tj**i * (1 - tj) ** (4 - i) for i in range(5)] for tj in t])
    return np.linalg.inv(M)


_BERNSTEIN_INVERSE = _bernstein_inverse()


class Stage:
    """Symbols of one stage. ``x`` (NX,), ``u`` (NU,) or None (the terminal stage), ``N`` the
    horizon, ``ref``/``dref`` dicts channel -> scalar expression (value and θ-derivative),
    ``weights``/``params``/``normals`` named parameter blocks (CasADi expressions)."""

    def __init__(self, x, u, N: int, ref: dict, dref: dict, weights: dict, params: dict, normals, s=None):
        self.x, self.u, self.N = x, u, N
        self._ref, self._dref = ref, dref
        self._weights, self._params = weights, params
        self.normals = normals
        self.s = x[X.state] if s is None else s

    # -- the state -------------------------------------------------------------------------
    def state(self, name: str):
        """A named part of the model state (:data:`studykit.model.STATE`)."""
        return self.s[getattr(model.STATE, name)]

    @property
    def position(self):
        return self.s[model.STATE.position]

    @property
    def acceleration(self):
        """Net acceleration (3, 1) m/s²: thrust plus gravity."""
        import casadi as ca

        return self.s[model.STATE.thrust] + ca.DM([0.0, -model.GRAVITY, 0.0])

    @property
    def camera_yaw(self):
        return self.s[model.STATE.quad_yaw] + self.s[model.STATE.gimbal_yaw]

    @property
    def camera_pitch(self):
        return self.s[model.STATE.gimbal_pitch]

    @property
    def theta(self):
        return self.x[X.theta]

    @property
    def theta_rate(self):
        return self.x[X.theta_rate]

    @property
    def end_time(self):
        return self.x[X.end_time]

    @property
    def dt(self):
        return self.end_time / self.N

    @property
    def snap(self):
        return self.u[U.snap]

    @property
    def progress_acceleration(self):
        return self.u[U.progress_acceleration]

    @cached_property
    def next_state(self):
        """Model state (24, 1) at the end of the stage (exact zero-order hold)."""
        import casadi as ca

        A, B, c = model.discrete_matrices(self.dt)
        return ca.mtimes(A, self.s) + ca.mtimes(B, self.snap) + c

    def at(self, fraction: float) -> "Stage":
        """The stage with its model state moved to ``τ = fraction · Δt`` (the input held)."""
        import casadi as ca

        A, B, c = model.discrete_matrices(self.dt * fraction)
        s = ca.mtimes(A, self.s) + ca.mtimes(B, self.snap) + c
        return Stage(self.x, self.u, self.N, self._ref, self._dref, self._weights, self._params, self.normals, s=s)

    def hull(self) -> list["Stage"]:
        """The stage at the three inner Bézier control points of its motion: within a stage
        every state entry is a polynomial of degree ≤ 4 in τ (the input is held), so it lies
        in the convex hull of its five degree-4 Bernstein control points — the stage's two
        ends and these three. A limit that is convex in the state (a bound, a norm) and holds
        at all five holds everywhere between the stages."""
        import casadi as ca

        values = [self.s] + [self.at(j / 4).s for j in (1, 2, 3)] + [self.next_state]
        out = []
        for row in _BERNSTEIN_INVERSE[1:4]:
            s = sum(float(row[j]) * values[j] for j in range(5) if abs(row[j]) > 1e-15)
            out.append(Stage(self.x, self.u, self.N, self._ref, self._dref, self._weights, self._params, self.normals, s=ca.SX(s)))
        return out

    # -- the shot's parameters -------------------------------------------------------------
    def ref(self, *channels: str):
        """Reference channels at θ_k: one name -> scalar, several -> (n, 1) column."""
        import casadi as ca

        if len(channels) == 1:
            return self._ref[channels[0]]
        return ca.vertcat(*(self._ref[c] for c in channels))

    def dref(self, *channels: str):
        """θ-derivatives of reference channels at θ_k (as :meth:`ref`)."""
        import casadi as ca

        if len(channels) == 1:
            return self._dref[channels[0]]
        return ca.vertcat(*(self._dref[c] for c in channels))

    def has_ref(self, channel: str) -> bool:
        return channel in self._ref

    def weight(self, name: str):
        """The weight parameter of cost term ``name``."""
        return self._weights[name]

    def param(self, name: str):
        """A named parameter block declared by a cost term or row provider (an extension)."""
        return self._params[name]
