"""The core objects every part of studykit shares (docs/design.md §2).

``Target`` (a vertical bounding cylinder), ``Keyframe``, ``Shot`` (what a user designs) and
``Trajectory`` (what the planner makes). All are immutable; their arrays are read-only
copies. Angles are radians and positions metres in the world frame (x north, y up, z east);
``to_dict`` / ``from_dict`` use degrees at that boundary, with the unit in the key.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from . import model
from .errors import ShotError
from .model import VehicleLimits

__all__ = [
    "METHODS",
    "GeoOrigin",
    "Target",
    "Keyframe",
    "Shot",
    "Samples",
    "Trajectory",
]

#: Method names used everywhere (CLI, files, tables, plots).
METHODS = ("ours", "ours-cf", "ang", "lookat")

# Keyframes closer than this are "the same position": the chord-length spline needs distinct
# consecutive points.
_MIN_KEYFRAME_SPACING_M = 1e-3


def _vector(value, shape: tuple[int, ...], where: str) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShotError(f"{where} must be numbers of shape {shape}, got {value!r}") from exc
    if arr.shape != shape:
        raise ShotError(f"{where} must have shape {shape}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ShotError(f"{where} must be finite, got {arr.tolist()} (NaN or inf)")
    arr.setflags(write=False)
    return arr


def _scalar(value, where: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise ShotError(f"{where} must be a number, got {value!r}") from exc
    if not math.isfinite(x):
        raise ShotError(f"{where} must be finite, got {x!r}")
    return x


def _close(a: Any, b: Any) -> bool:
    """Structural equality with floats compared to 1e-12 (relative and absolute)."""
    if isinstance(a, Mapping) and isinstance(b, Mapping):
        return a.keys() == b.keys() and all(_close(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_close(x, y) for x, y in zip(a, b))
    if isinstance(a, float) or isinstance(b, float):
        try:
            return math.isclose(float(a), float(b), rel_tol=1e-12, abs_tol=1e-12)
        except (TypeError, ValueError):
            return False
    return a == b


@dataclasses.dataclass(frozen=True)
class GeoOrigin:
    """Geodetic origin of a shot's local frame (for importers/exporters of geodetic files)."""

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0

    def __post_init__(self) -> None:
        for name in ("lat_deg", "lon_deg", "alt_m"):
            object.__setattr__(self, name, _scalar(getattr(self, name), f"GeoOrigin.{name}"))
        if not -90.0 <= self.lat_deg <= 90.0:
            raise ShotError(f"GeoOrigin.lat_deg must be in [-90, 90], got {self.lat_deg}")
        if not -180.0 <= self.lon_deg <= 180.0:
            raise ShotError(f"GeoOrigin.lon_deg must be in [-180, 180], got {self.lon_deg}")


@dataclasses.dataclass(frozen=True, eq=False)
class Target:
    """A camera target: vertical cylinder with centre ``center`` (3,) m at half its height,
    radius ``radius`` m and height ``height`` m."""

    center: np.ndarray
    radius: float
    height: float
    name: str | None = None
    object_id: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _vector(self.center, (3,), "Target.center"))
        r = _scalar(self.radius, "Target.radius")
        h = _scalar(self.height, "Target.height")
        if r <= 0:
            raise ShotError(f"Target.radius must be > 0 m, got {r}")
        if h <= 0:
            raise ShotError(f"Target.height must be > 0 m, got {h}")
        object.__setattr__(self, "radius", r)
        object.__setattr__(self, "height", h)

    @property
    def vector(self) -> np.ndarray:
        """``[p_t (3), r_t, h_t]`` (5,): the target reference spline's value."""
        return np.concatenate([self.center, [self.radius, self.height]])

    @property
    def top(self) -> np.ndarray:
        return self.center + np.array([0.0, self.height / 2, 0.0])

    @property
    def bottom(self) -> np.ndarray:
        return self.center - np.array([0.0, self.height / 2, 0.0])

    def __eq__(self, other: object) -> bool:
        """Equal when their dicts agree, numbers to 1e-12 relative (as :class:`Shot`), so that a
        target read back from a file equals the one written."""
        if not isinstance(other, Target):
            return NotImplemented
        return _close(self.to_dict(), other.to_dict())

    __hash__ = None  # type: ignore[assignment]  # tolerant equality cannot have a consistent hash

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "center_m": self.center.tolist(),
            "radius_m": self.radius,
            "height_m": self.height,
        }
        if self.name is not None:
            d["name"] = self.name
        if self.object_id is not None:
            d["object_id"] = int(self.object_id)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Target":
        try:
            return cls(
                center=d["center_m"],
                radius=d["radius_m"],
                height=d["height_m"],
                name=d.get("name"),
                object_id=d.get("object_id"),
            )
        except KeyError as exc:
            raise ShotError(f"Target: missing field {exc.args[0]!r} (need center_m, radius_m, height_m)") from None


@dataclasses.dataclass(frozen=True, eq=False)
class Keyframe:
    """One keyframe a user set.

    ``position`` (3,) m; ``yaw`` heading and ``pitch`` (rad) of the camera; optional
    ``target`` (the Target assigned to it), ``target_box`` ``(u0, v0, u1, v1)`` in screen
    coordinates with ``u0 < u1`` and ``v0 < v1``, ``intended_screen`` ``(u, v)`` (the
    participant's stated wish) and a free-text ``description``.
    """

    position: np.ndarray
    yaw: float
    pitch: float
    target: Target | None = None
    target_box: tuple[float, float, float, float] | None = None
    intended_screen: tuple[float, float] | None = None
    description: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", _vector(self.position, (3,), "position"))
        object.__setattr__(self, "yaw", _scalar(self.yaw, "yaw"))
        object.__setattr__(self, "pitch", _scalar(self.pitch, "pitch"))
        if self.target is not None and not isinstance(self.target, Target):
            raise ShotError(f"target must be a Target, got {type(self.target).__name__}")
        if self.target_box is not None:
            box = _vector(self.target_box, (4,), "target_box")
            u0, v0, u1, v1 = box
            if not (u0 < u1 and v0 < v1):
                raise ShotError(f"target_box must be (u0, v0, u1, v1) with u0 < u1 and v0 < v1, got {box.tolist()}")
            if np.any(np.abs(box) > 1.0 + 1e-9):
                raise ShotError(f"target_box must lie in the screen [-1, 1]², got {box.tolist()}")
            object.__setattr__(self, "target_box", tuple(float(x) for x in box))
        if self.intended_screen is not None:
            uv = _vector(self.intended_screen, (2,), "intended_screen")
            if np.any(np.abs(uv) > 1.0 + 1e-9):
                raise ShotError(f"intended_screen must lie in the screen [-1, 1]², got {uv.tolist()}")
            object.__setattr__(self, "intended_screen", (float(uv[0]), float(uv[1])))

    @property
    def yaw_deg(self) -> float:
        return math.degrees(self.yaw)

    @property
    def pitch_deg(self) -> float:
        return math.degrees(self.pitch)

    def replace(self, **changes: Any) -> "Keyframe":
        return dataclasses.replace(self, **changes)

    def __eq__(self, other: object) -> bool:
        """Equal when their dicts agree, numbers to 1e-12 relative (as :class:`Shot`): a
        degrees/radians round trip through a file changes the last bits."""
        if not isinstance(other, Keyframe):
            return NotImplemented
        return _close(self.to_dict(), other.to_dict())

    __hash__ = None  # type: ignore[assignment]

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {
            "position_m": self.position.tolist(),
            "yaw_deg": self.yaw_deg,
            "pitch_deg": self.pitch_deg,
        }
        if self.target is not None:
            d["target"] = self.target.to_dict()
        if self.target_box is not None:
            d["target_box"] = list(self.target_box)
        if self.intended_screen is not None:
            d["intended_screen"] = list(self.intended_screen)
        if self.description is not None:
            d["description"] = self.description
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Keyframe":
        try:
            return cls(
                position=d["position_m"],
                yaw=math.radians(_scalar(d["yaw_deg"], "yaw_deg")),
                pitch=math.radians(_scalar(d["pitch_deg"], "pitch_deg")),
                target=Target.from_dict(d["target"]) if d.get("target") is not None else None,
                target_box=d.get("target_box"),
                intended_screen=d.get("intended_screen"),
                description=d.get("description"),
            )
        except KeyError as exc:
            raise ShotError(f"Keyframe: missing field {exc.args[0]!r} (need position_m, yaw_deg, pitch_deg)") from None


@dataclasses.dataclass(frozen=True, eq=False)
class Shot:
    """A shot as designed: ordered keyframes plus camera intrinsics and vehicle limits.

    ``fov_y`` vertical field of view (rad); ``resolution`` (width, height) pixels, whose
    ratio is the ``aspect``. ``scene`` names the scene it was designed in; ``origin`` is the
    geodetic origin of the local frame when the shot came from a geodetic file.
    """

    keyframes: tuple[Keyframe, ...]
    scene: str = "none"
    fov_y: float = math.radians(50.0)
    resolution: tuple[int, int] = (1280, 720)
    limits: VehicleLimits = dataclasses.field(default_factory=VehicleLimits)
    participant: str | None = None
    shot_id: str = "shot"
    origin: GeoOrigin | None = None
    metadata: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        kfs = tuple(self.keyframes)
        object.__setattr__(self, "keyframes", kfs)
        if len(kfs) < 2:
            raise ShotError(f"shot {self.shot_id!r}: needs at least two keyframes, got {len(kfs)}")
        for i, kf in enumerate(kfs):
            if not isinstance(kf, Keyframe):
                raise ShotError(f"shot {self.shot_id!r}: keyframe {i} must be a Keyframe, got {type(kf).__name__}")
        if not isinstance(self.limits, VehicleLimits):
            raise ShotError(f"shot {self.shot_id!r}: limits must be VehicleLimits, got {type(self.limits).__name__}")
        fov = _scalar(self.fov_y, "fov_y")
        if not 0.0 < fov < math.pi:
            raise ShotError(f"shot {self.shot_id!r}: fov_y must be in (0, pi) rad, got {fov}")
        object.__setattr__(self, "fov_y", fov)
        try:
            w, h = (int(x) for x in self.resolution)
        except (TypeError, ValueError):
            raise ShotError(f"shot {self.shot_id!r}: resolution must be (width, height), got {self.resolution!r}") from None
        if w <= 0 or h <= 0:
            raise ShotError(f"shot {self.shot_id!r}: resolution must be positive, got {(w, h)}")
        object.__setattr__(self, "resolution", (w, h))
        lim = self.limits
        for i, kf in enumerate(kfs):
            if not lim.gimbal_pitch_min - 1e-9 <= kf.pitch <= lim.gimbal_pitch_max + 1e-9:
                raise ShotError(
                    f"shot {self.shot_id!r}: keyframe {i} field pitch = {kf.pitch_deg:.1f}° is outside the "
                    f"gimbal range [{math.degrees(lim.gimbal_pitch_min):.0f}°, "
                    f"{math.degrees(lim.gimbal_pitch_max):.0f}°]"
                )
            if i > 0 and np.linalg.norm(kf.position - kfs[i - 1].position) < _MIN_KEYFRAME_SPACING_M:
                raise ShotError(
                    f"shot {self.shot_id!r}: keyframe {i} field position {kf.position.tolist()} duplicates "
                    f"keyframe {i - 1}; consecutive keyframes must be at least "
                    f"{_MIN_KEYFRAME_SPACING_M} m apart"
                )
        object.__setattr__(self, "metadata", dict(self.metadata))

    @property
    def aspect(self) -> float:
        return self.resolution[0] / self.resolution[1]

    @property
    def fov_x(self) -> float:
        return float(2.0 * math.atan(self.aspect * math.tan(self.fov_y / 2.0)))

    @property
    def positions(self) -> np.ndarray:
        """Keyframe positions (K, 3) m."""
        return np.stack([kf.position for kf in self.keyframes])

    @property
    def targets(self) -> tuple[Target | None, ...]:
        return tuple(kf.target for kf in self.keyframes)

    @property
    def has_targets(self) -> bool:
        return all(kf.target is not None for kf in self.keyframes)

    def replace(self, **changes: Any) -> "Shot":
        return dataclasses.replace(self, **changes)

    def with_keyframe(self, index: int, **changes: Any) -> "Shot":
        """A copy with keyframe ``index`` changed (e.g. ``position=...``)."""
        kfs = list(self.keyframes)
        if not -len(kfs) <= index < len(kfs):
            raise ShotError(f"shot {self.shot_id!r}: keyframe index {index} out of range 0..{len(kfs) - 1}")
        kfs[index] = kfs[index].replace(**changes)
        return self.replace(keyframes=tuple(kfs))

    def __eq__(self, other: object) -> bool:
        """Equal when their dicts agree, numbers to 1e-12 relative (a degrees/radians round
        trip changes the last bits)."""
        if not isinstance(other, Shot):
            return NotImplemented
        return _close(self.to_dict(), other.to_dict())

    __hash__ = None  # type: ignore[assignment]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (degrees and metres, units in the keys)."""
        d: dict[str, Any] = {
            "shot_id": self.shot_id,
            "scene": self.scene,
            "participant": self.participant,
            "fov_y_deg": math.degrees(self.fov_y),
            "resolution": list(self.resolution),
            "limits": self.limits.to_dict(),
            "keyframes": [kf.to_dict() for kf in self.keyframes],
            "metadata": dict(self.metadata),
        }
        if self.origin is not None:
            d["origin"] = dataclasses.asdict(self.origin)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "Shot":
        if "keyframes" not in d:
            raise ShotError("Shot: missing field 'keyframes'")
        kfs = []
        for i, k in enumerate(d["keyframes"]):
            try:
                kfs.append(Keyframe.from_dict(k))
            except ShotError as exc:
                raise ShotError(f"Shot: keyframe {i}: {exc}") from None
        origin = d.get("origin")
        return cls(
            keyframes=tuple(kfs),
            scene=d.get("scene", "none"),
            fov_y=math.radians(_scalar(d.get("fov_y_deg", 50.0), "fov_y_deg")),
            resolution=tuple(d.get("resolution", (1280, 720))),
            limits=VehicleLimits.from_dict(d["limits"]) if d.get("limits") else VehicleLimits(),
            participant=d.get("participant"),
            shot_id=d.get("shot_id", "shot"),
            origin=GeoOrigin(**origin) if origin else None,
            metadata=d.get("metadata", {}),
        )


class _StateView:
    """Named views of a (K, 24) model state array ``states`` (see :mod:`studykit.model`)."""

    states: np.ndarray
    t: np.ndarray

    @property
    def position(self) -> np.ndarray:
        """(K, 3) m."""
        return self.states[:, 0:3]

    @property
    def velocity(self) -> np.ndarray:
        """(K, 3) m/s."""
        return self.states[:, 6:9]

    @property
    def thrust(self) -> np.ndarray:
        """Specific thrust (K, 3) m/s² (hover: (0, 9.81, 0))."""
        return self.states[:, 12:15]

    @property
    def acceleration(self) -> np.ndarray:
        """Net acceleration (K, 3) m/s²: thrust plus gravity."""
        return self.thrust + np.array([0.0, -model.GRAVITY, 0.0])

    @property
    def jerk(self) -> np.ndarray:
        """(K, 3) m/s³."""
        return self.states[:, 18:21]

    @property
    def quad_yaw(self) -> np.ndarray:
        return self.states[:, 3]

    @property
    def gimbal_yaw(self) -> np.ndarray:
        return self.states[:, 4]

    @property
    def gimbal_pitch(self) -> np.ndarray:
        return self.states[:, 5]

    @property
    def quad_yaw_rate(self) -> np.ndarray:
        return self.states[:, 9]

    @property
    def gimbal_yaw_rate(self) -> np.ndarray:
        return self.states[:, 10]

    @property
    def gimbal_pitch_rate(self) -> np.ndarray:
        return self.states[:, 11]

    @property
    def angular_acceleration(self) -> np.ndarray:
        """(K, 3) rad/s² of (quad yaw, gimbal yaw, gimbal pitch)."""
        return self.states[:, 15:18]

    @property
    def angular_jerk(self) -> np.ndarray:
        """(K, 3) rad/s³ of (quad yaw, gimbal yaw, gimbal pitch)."""
        return self.states[:, 21:24]

    @property
    def camera_yaw(self) -> np.ndarray:
        """Camera heading (K,) rad = quadrotor yaw + gimbal yaw (not wrapped)."""
        return self.quad_yaw + self.gimbal_yaw

    @property
    def camera_pitch(self) -> np.ndarray:
        return self.gimbal_pitch

    @property
    def camera_yaw_rate(self) -> np.ndarray:
        return self.quad_yaw_rate + self.gimbal_yaw_rate

    @property
    def speed(self) -> np.ndarray:
        return np.linalg.norm(self.velocity, axis=1)

    def __len__(self) -> int:
        return len(self.t)


@dataclasses.dataclass(frozen=True, eq=False)
class Samples(_StateView):
    """A trajectory evaluated at arbitrary times: ``t`` (K,) s, ``states`` (K, 24),
    progress ``theta`` (K,) m and ``theta_rate`` (K,) m/s."""

    t: np.ndarray
    states: np.ndarray
    theta: np.ndarray
    theta_rate: np.ndarray


@dataclasses.dataclass(frozen=True, eq=False)
class Trajectory(_StateView):
    """A planned trajectory with N stages.

    Primary arrays: ``t`` (N+1,) s, ``states`` (N+1, 24) of :mod:`studykit.model`,
    ``inputs`` (N, 6) held constant over each stage, progress ``theta`` (N+1,) m along the
    reference spline, ``theta_rate`` (N+1,) m/s and the progress input ``progress_input``
    (N,) m/s². Everything else (position, velocity, camera_yaw, ...) is derived.
    ``method`` names the method that made it; ``stats`` holds the solver's report
    (``solver``, ``status``, ``success``, ``iterations``, ``solve_time_s``, ...).
    """

    t: np.ndarray
    states: np.ndarray
    inputs: np.ndarray
    theta: np.ndarray
    theta_rate: np.ndarray
    progress_input: np.ndarray
    method: str = "unknown"
    shot: Shot | None = None
    stats: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        t = np.array(self.t, dtype=float)
        if t.ndim != 1 or len(t) < 2:
            raise ShotError(f"Trajectory.t must be 1-D with at least 2 stages, got shape {t.shape}")
        n = len(t) - 1
        shapes = {
            "states": (n + 1, model.N_STATE),
            "inputs": (n, model.N_INPUT),
            "theta": (n + 1,),
            "theta_rate": (n + 1,),
            "progress_input": (n,),
        }
        for name, shape in shapes.items():
            arr = np.array(getattr(self, name), dtype=float)
            if arr.shape != shape:
                raise ShotError(f"Trajectory.{name} must have shape {shape}, got {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ShotError(f"Trajectory.{name} contains NaN or inf")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise ShotError("Trajectory.t must be finite and strictly increasing")
        t.setflags(write=False)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "stats", dict(self.stats))

    @property
    def n_stages(self) -> int:
        return len(self.t) - 1

    @property
    def end_time(self) -> float:
        return float(self.t[-1] - self.t[0])

    @property
    def dt(self) -> np.ndarray:
        """Stage lengths (N,) s."""
        return np.diff(self.t)

    def sample(self, times) -> Samples:
        """States at ``times`` (K,) s, exact for the model (inputs held over each stage).

        Times must lie in ``[t[0], t[-1]]`` (a tolerance of 1e-9 s is clamped).
        """
        times = np.atleast_1d(np.asarray(times, dtype=float))
        lo, hi = self.t[0], self.t[-1]
        if np.any(~np.isfinite(times)) or np.any(times < lo - 1e-9) or np.any(times > hi + 1e-9):
            raise ShotError(f"Trajectory.sample: times must be finite and within [{lo}, {hi}] s")
        times = np.clip(times, lo, hi)
        idx = np.clip(np.searchsorted(self.t, times, side="right") - 1, 0, self.n_stages - 1)
        tau = times - self.t[idx]
        out = np.empty((len(times), model.N_STATE))
        for i in np.unique(idx):
            sel = idx == i
            out[sel] = model.interpolate_stage(self.states[i], self.inputs[i], tau[sel])
        v = self.progress_input[idx]
        theta = self.theta[idx] + self.theta_rate[idx] * tau + v * tau**2 / 2
        theta_rate = self.theta_rate[idx] + v * tau
        return Samples(t=times, states=out, theta=theta, theta_rate=theta_rate)

    def resample(self, fps: float = 30.0) -> Samples:
        """Video frames at ``fps``: ``floor(T fps) + 1`` samples from t[0], the last at or
        before the end."""
        fps = _scalar(fps, "fps")
        if fps <= 0:
            raise ShotError(f"Trajectory.resample: fps must be > 0, got {fps}")
        n = int(math.floor(self.end_time * fps + 1e-9)) + 1
        return self.sample(self.t[0] + np.arange(n) / fps)

    def replace(self, **changes: Any) -> "Trajectory":
        return dataclasses.replace(self, **changes)
