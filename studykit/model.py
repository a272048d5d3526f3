r"""The linear quadrotor-camera model (paper Appendix C) and the vehicle's limits.

Six degrees of freedom ``q = (x, y, z, psi_q, psi_g, phi_g)`` — position (m, world frame,
y up), quadrotor yaw, gimbal yaw relative to the quadrotor, gimbal pitch (rad) — each a chain
of four integrators. The state has 24 entries, the input 6:

.. math::

    s = [q, \dot q, a, j] \in R^{24}, \qquad u \in R^6,
    \qquad \dot q' = \dot q, \quad \ddot q = a + g, \quad \dot a = j, \quad \dot j = u,

where for the three translational DOF ``a`` is the *specific thrust* (m/s², the
acceleration the rotors produce) and ``g = (0, -9.81, 0)`` is gravity, so the net
acceleration is ``a + g`` and a hovering vehicle has ``a = (0, 9.81, 0)``; for the three
angular DOF ``g = 0`` and ``a`` is the angular acceleration. ``j`` is the jerk of thrust (and
the angular jerk), ``u`` its rate (snap). This is how gravity enters the paper's
``x_{i+1} = A x_i + B u_i + g``: the input stays the (smooth) thrust command and gravity is
the affine term.

Zero-order hold over a stage of length ``dt`` gives the exact closed form, per DOF::

    q'   = q + v dt + (a + g) dt²/2 + j dt³/6 + u dt⁴/24
    v'   = v + (a + g) dt + j dt²/2 + u dt³/6
    a'   = a + j dt + u dt²/2
    j'   = j + u dt

so ``A(dt)``, ``B(dt)`` and ``g(dt)`` are polynomials in ``dt`` that CasADi differentiates
exactly (the end time ``T = N dt`` is a decision variable). The state ordering is
``[q (6), q_dot (6), a (6), j (6)]``; :data:`STATE` and :data:`INPUT` name its parts
(``s[STATE.velocity]``, ``u[INPUT.snap_linear]``) so that no code indexes it by number.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from .errors import ShotError

__all__ = [
    "GRAVITY",
    "N_DOF",
    "N_STATE",
    "N_INPUT",
    "Layout",
    "STATE",
    "INPUT",
    "VehicleLimits",
    "discrete_matrices",
    "step",
    "interpolate_stage",
    "hover_state",
]

GRAVITY = 9.81  # m/s², acting along -y
N_DOF = 6
N_STATE = 24
N_INPUT = 6


class Layout:
    """Named parts of a flat vector: each attribute is a ``slice`` (a block) or an ``int`` (one
    entry), usable on NumPy arrays and CasADi symbols alike (``x[layout.name]``).

    ``Layout(size, **parts)``; :meth:`names` lists the parts in declaration order and
    :meth:`indices` gives the entries of a part as a list (for bounds on several stages)."""

    def __init__(self, size: int, **parts: slice | int) -> None:
        for name, part in parts.items():
            idx = range(size)[part]
            if isinstance(part, slice) and len(idx) == 0:
                raise ShotError(f"Layout part {name!r} is empty")
        self.size = size
        self._parts = dict(parts)
        for name, part in parts.items():
            setattr(self, name, part)

    def names(self) -> tuple[str, ...]:
        return tuple(self._parts)

    def indices(self, name: str) -> list[int]:
        part = self._parts[name]
        return [part] if isinstance(part, int) else list(range(self.size)[part])

    def extend(self, size: int, **parts: slice | int) -> "Layout":
        """A longer layout with these parts and the new ones (for augmented states)."""
        return Layout(size, **self._parts, **parts)

    def __repr__(self) -> str:
        return f"Layout({self.size}, {', '.join(self._parts)})"


#: The 24 states: ``q`` = (x, y, z, ψ_q, ψ_g, φ_g) and its derivatives, in four blocks of six.
STATE = Layout(
    N_STATE,
    q=slice(0, 6),
    position=slice(0, 3),
    altitude=1,
    angles=slice(3, 6),
    quad_yaw=3,
    gimbal_yaw=4,
    gimbal_pitch=5,
    rates=slice(6, 12),
    velocity=slice(6, 9),
    velocity_x=6,
    vertical_speed=7,
    velocity_z=8,
    angular_rates=slice(9, 12),
    quad_yaw_rate=9,
    gimbal_yaw_rate=10,
    gimbal_pitch_rate=11,
    accelerations=slice(12, 18),
    thrust=slice(12, 15),
    angular_acceleration=slice(15, 18),
    jerks=slice(18, 24),
    jerk_linear=slice(18, 21),
    jerk_angular=slice(21, 24),
)

#: The 6 inputs: the snap of the six DOF.
INPUT = Layout(N_INPUT, snap_linear=slice(0, 3), snap_angular=slice(3, 6))


@dataclasses.dataclass(frozen=True)
class VehicleLimits:
    """Limits of a consumer camera drone (defaults near a DJI Mavic-class vehicle).

    Angles in radians, rates in rad/s. ``max_speed``/``max_acceleration`` bound the norm of
    the velocity and of the net acceleration; ``max_vertical_speed`` the |y| velocity.
    """

    max_speed: float = 12.0  # m/s
    max_vertical_speed: float = 4.0  # m/s
    max_acceleration: float = 5.0  # m/s², net acceleration norm
    max_jerk: float = 20.0  # m/s³ per axis
    max_snap: float = 200.0  # m/s⁴ per axis (model input bound)
    gimbal_pitch_min: float = math.radians(-90.0)
    gimbal_pitch_max: float = math.radians(30.0)
    gimbal_yaw_max: float = math.radians(30.0)  # |gimbal yaw| relative to the body
    max_yaw_rate: float = math.radians(100.0)  # quadrotor yaw rate
    max_gimbal_pitch_rate: float = math.radians(90.0)
    max_gimbal_yaw_rate: float = math.radians(90.0)
    max_angular_acceleration: float = math.radians(200.0)  # rad/s², per angular DOF
    max_angular_jerk: float = math.radians(2000.0)
    max_angular_snap: float = math.radians(20000.0)
    min_altitude: float = 0.5  # m above the world's y = 0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ShotError(f"VehicleLimits.{f.name} must be a finite number, got {value!r}")
        positive = [
            "max_speed",
            "max_vertical_speed",
            "max_acceleration",
            "max_jerk",
            "max_snap",
            "max_yaw_rate",
            "max_gimbal_pitch_rate",
            "max_gimbal_yaw_rate",
            "max_angular_acceleration",
            "max_angular_jerk",
            "max_angular_snap",
        ]
        for name in positive:
            if getattr(self, name) <= 0:
                raise ShotError(f"VehicleLimits.{name} must be > 0, got {getattr(self, name)!r}")
        if not self.gimbal_pitch_min < self.gimbal_pitch_max:
            raise ShotError(
                "VehicleLimits.gimbal_pitch_min must be below gimbal_pitch_max, got "
                f"{self.gimbal_pitch_min!r} >= {self.gimbal_pitch_max!r}"
            )
        if self.gimbal_yaw_max < 0:
            raise ShotError(f"VehicleLimits.gimbal_yaw_max must be >= 0, got {self.gimbal_yaw_max!r}")

    def to_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "VehicleLimits":
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ShotError(f"VehicleLimits: unknown field(s) {unknown}; expected some of {sorted(known)}")
        return cls(**{k: float(v) for k, v in data.items()})


def _gravity_vector() -> np.ndarray:
    g = np.zeros(N_DOF)
    g[1] = -GRAVITY
    return g


def discrete_matrices(dt):
    """Exact zero-order-hold matrices ``(A, B, c)`` for one stage of length ``dt`` (s).

    ``s_next = A @ s + B @ u + c`` with ``A`` (24, 24), ``B`` (24, 6), ``c`` (24,) the
    gravity term. ``dt`` may be a float or a CasADi scalar symbol (then CasADi matrices are
    returned).
    """
    mod = type(dt).__module__
    if mod.startswith("casadi"):
        import casadi as ca

        I6 = ca.DM.eye(N_DOF)
        Z6 = ca.DM.zeros(N_DOF, N_DOF)
        g = ca.DM(_gravity_vector())
        A = ca.vertcat(
            ca.horzcat(I6, dt * I6, dt**2 / 2 * I6, dt**3 / 6 * I6),
            ca.horzcat(Z6, I6, dt * I6, dt**2 / 2 * I6),
            ca.horzcat(Z6, Z6, I6, dt * I6),
            ca.horzcat(Z6, Z6, Z6, I6),
        )
        B = ca.vertcat(dt**4 / 24 * I6, dt**3 / 6 * I6, dt**2 / 2 * I6, dt * I6)
        c = ca.vertcat(dt**2 / 2 * g, dt * g, ca.DM.zeros(2 * N_DOF, 1))
        return A, B, c
    dt = float(dt)
    I6 = np.eye(N_DOF)
    Z6 = np.zeros((N_DOF, N_DOF))
    g = _gravity_vector()
    A = np.block(
        [
            [I6, dt * I6, dt**2 / 2 * I6, dt**3 / 6 * I6],
            [Z6, I6, dt * I6, dt**2 / 2 * I6],
            [Z6, Z6, I6, dt * I6],
            [Z6, Z6, Z6, I6],
        ]
    )
    B = np.vstack([dt**4 / 24 * I6, dt**3 / 6 * I6, dt**2 / 2 * I6, dt * I6])
    c = np.concatenate([dt**2 / 2 * g, dt * g, np.zeros(2 * N_DOF)])
    return A, B, c


def step(state, u, dt):
    """One exact stage: ``state`` (24,), ``u`` (6,), ``dt`` s -> next state (24,)."""
    A, B, c = discrete_matrices(dt)
    return A @ state + B @ u + c


def interpolate_stage(state, u, tau) -> np.ndarray:
    """States (K, 24) at times ``tau`` (K,) in [0, dt] after the start of a stage.

    Exact for the model (the input is held constant over the stage), so sampling a
    trajectory between stages is consistent with its dynamics.
    """
    tau = np.atleast_1d(np.asarray(tau, float))
    q, v, a, j = np.split(np.asarray(state, float), 4)
    u = np.asarray(u, float)
    g = _gravity_vector()
    t = tau[:, None]
    acc = a + g
    return np.hstack(
        [
            q + v * t + acc * t**2 / 2 + j * t**3 / 6 + u * t**4 / 24,
            v + acc * t + j * t**2 / 2 + u * t**3 / 6,
            a + j * t + u * t**2 / 2,
            j + u * t,
        ]
    )


def hover_state(position, quad_yaw: float = 0.0, gimbal_yaw: float = 0.0, gimbal_pitch: float = 0.0) -> np.ndarray:
    """State (24,) of a vehicle at rest at ``position`` (3,) m: thrust balances gravity."""
    s = np.zeros(N_STATE)
    s[STATE.position] = position
    s[STATE.angles] = (quad_yaw, gimbal_yaw, gimbal_pitch)
    s[STATE.thrust] = (0.0, GRAVITY, 0.0)  # thrust balances gravity
    return s
