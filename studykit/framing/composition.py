"""Composition rules: where on the screen a keyframe's target should be (docs/design.md §3 item 2).

The paper (Eq. 2) snaps the direction in which a keyframe sees its target to the nearest of
a set ``L`` of desirable screen positions. The rule is a parameter here:

``thirds`` (default)
    the image centre and the four rule-of-thirds intersections ``(±1/3, ±1/3)``;
``thirds-lines``
    snap only ``u`` to the nearest of the vertical lines ``-1/3, 0, +1/3`` and keep ``v``;
``golden``
    the centre and the four golden-section (phi grid) intersections ``(±g, ±g)`` with
    ``g = 2/phi - 1 ≈ 0.236`` (the lines at 38.2 % and 61.8 % of the frame width/height);
``keep``
    no snapping: the keyframe's own framing is the reference.

Each rule is an object in one registry: a new rule is one :func:`register_rule` call (a
:class:`PointRule` with its screen points, a :class:`LineRule` with its lines, or a
:class:`Rule` subclass with its own ``snap``), and the planner's ``PlannerOptions(rule=...)``,
the reference splines and the metrics take it from there.

Screen coordinates are ``u`` right, ``v`` up in [-1, 1] (docs/design.md §1).
"""

from __future__ import annotations

import math

import numpy as np

from .. import geometry
from ..errors import ShotError

__all__ = [
    "Rule", "PointRule", "LineRule", "KeepRule", "register_rule", "get_rule", "rule_names",
    "RULES", "GOLDEN_OFFSET", "candidates", "desired_screen", "desired_direction",
]

#: Golden-section lines in screen units: the line at 1/phi ≈ 61.8 % of the frame width lies at
#: u = 2·0.618 - 1 = +0.236, its mirror (38.2 %) at -0.236.
GOLDEN_OFFSET = 2.0 / ((1.0 + math.sqrt(5.0)) / 2.0) - 1.0


class Rule:
    """A composition rule: ``snap(uv, fov_y, aspect)`` moves screen points (..., 2) to the
    rule's desirable positions. With the field of view known (``fov_y`` rad and ``aspect``),
    nearness is measured between view directions, as in the paper's Eq. 2; with None, as the
    Euclidean distance on the screen."""

    name: str = ""

    def snap(self, uv: np.ndarray, fov_y: float | None, aspect: float | None) -> np.ndarray:
        raise ShotError(f"composition rule {self.name!r} does not define snap()")


class PointRule(Rule):
    """Snap to the nearest of a fixed set of screen points (M, 2)."""

    def __init__(self, name: str, points) -> None:
        self.name = name
        self.points = np.asarray(points, dtype=float).reshape(-1, 2)

    def snap(self, uv, fov_y, aspect):
        cand = self.points
        if fov_y is not None:
            d = geometry.unproject(uv[..., 0], uv[..., 1], fov_y, aspect)
            c = geometry.unproject(cand[:, 0], cand[:, 1], fov_y, aspect)
            dist = np.linalg.norm(d[..., None, :] - c, axis=-1)
        else:
            dist = np.linalg.norm(uv[..., None, :] - cand, axis=-1)
        return cand[np.argmin(dist, axis=-1)]


class LineRule(Rule):
    """Snap only ``u`` to the nearest of a set of vertical lines; keep ``v``."""

    def __init__(self, name: str, lines) -> None:
        self.name = name
        self.lines = np.asarray(lines, dtype=float)

    def snap(self, uv, fov_y, aspect):
        if fov_y is not None:
            # the horizontal angle of a screen column grows with atan(u tan(fov_x/2))
            tan_x = aspect * math.tan(fov_y / 2.0)
            dist = np.abs(np.arctan(uv[..., :1] * tan_x) - np.arctan(self.lines * tan_x))
        else:
            dist = np.abs(uv[..., :1] - self.lines)
        out = uv.copy()
        out[..., 0] = self.lines[np.argmin(dist, axis=-1)]
        return out


class KeepRule(Rule):
    """No snapping: the keyframe's own framing is the reference."""

    name = "keep"

    def snap(self, uv, fov_y, aspect):
        return uv.copy()


_RULES: dict[str, Rule] = {}


def register_rule(rule: Rule) -> Rule:
    """Add ``rule`` under its name (a new composition rule is this one call)."""
    if not isinstance(rule, Rule) or not rule.name:
        raise ShotError(f"register_rule: expected a named composition Rule, got {rule!r}")
    _RULES[rule.name] = rule
    return rule


def get_rule(name) -> Rule:
    """The registered rule ``name``; :class:`ShotError` naming the choices otherwise."""
    if isinstance(name, Rule):
        return name
    try:
        return _RULES[name]
    except (KeyError, TypeError):
        raise ShotError(f"composition rule must be one of {rule_names()}, got {name!r}") from None


def rule_names() -> tuple[str, ...]:
    """Names of the registered rules, in registration order."""
    return tuple(_RULES)


_THIRD = 1.0 / 3.0
register_rule(PointRule("thirds", [[0.0, 0.0], [-_THIRD, _THIRD], [_THIRD, _THIRD], [-_THIRD, -_THIRD], [_THIRD, -_THIRD]]))
register_rule(LineRule("thirds-lines", [-_THIRD, 0.0, _THIRD]))
register_rule(PointRule("golden", [[0.0, 0.0], [-GOLDEN_OFFSET, GOLDEN_OFFSET], [GOLDEN_OFFSET, GOLDEN_OFFSET],
                                   [-GOLDEN_OFFSET, -GOLDEN_OFFSET], [GOLDEN_OFFSET, -GOLDEN_OFFSET]]))
register_rule(KeepRule())

#: The built-in rules' names (see :func:`rule_names` for rules registered later).
RULES = rule_names()


def candidates(rule: str) -> np.ndarray:
    """Candidate screen points (M, 2) of a point rule (``thirds``, ``golden``, ...)."""
    r = get_rule(rule)
    if not isinstance(r, PointRule):
        raise ShotError(f"rule {r.name!r} has no fixed candidate set (point rules: "
                        f"{[n for n, x in _RULES.items() if isinstance(x, PointRule)]})")
    return r.points.copy()


def desired_screen(uv, rule: str = "thirds", *, fov_y: float | None = None, aspect: float | None = None) -> np.ndarray:
    """Snap screen points ``uv`` (..., 2) to the rule's nearest desirable position.

    With ``fov_y`` (rad) and ``aspect`` given, "nearest" is measured between the unit view
    directions through the points, as in the paper's Eq. 2; without them, as the Euclidean
    distance in screen coordinates. Returns an array of the same shape.
    """
    r = get_rule(rule)
    uv = np.asarray(uv, dtype=float)
    if uv.shape[-1:] != (2,):
        raise ShotError(f"desired_screen: uv must have shape (..., 2), got {uv.shape}")
    if not np.all(np.isfinite(uv)):
        raise ShotError("desired_screen: uv must be finite")
    if fov_y is None or aspect is None:
        fov_y = aspect = None
    return r.snap(uv, fov_y, aspect)


def desired_direction(direction_view, rule: str, fov_y: float, aspect: float) -> np.ndarray:
    """Snapped unit view-frame direction (3,) for a camera-to-target direction (3,) in view
    coordinates (x forward). Raises :class:`ShotError` when the target is behind the camera."""
    d = np.asarray(direction_view, dtype=float)
    if d[0] <= 1e-9:
        raise ShotError("the target is behind the camera (view x <= 0); a keyframe must look towards its target")
    if isinstance(get_rule(rule), KeepRule):
        return d / np.linalg.norm(d)
    u, v = geometry.project(d, fov_y, aspect)
    su, sv = desired_screen(np.array([u, v]), rule, fov_y=fov_y, aspect=aspect)
    return geometry.unproject(su, sv, fov_y, aspect)
