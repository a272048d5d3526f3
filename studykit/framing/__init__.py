"""What a shot asks of the camera, independent of who flies it (floor 3: below the planner and
the metrics).

* :mod:`~studykit.framing.reference` — references over progress θ: the chord-length path
  spline (optionally through via-points), the interpolated targets, view directions, keyframe
  angles and look-at points, as :class:`~studykit.framing.reference.PiecewiseCubic`;
* :mod:`~studykit.framing.composition` — the composition rules (where on screen a target
  should be: ``thirds``, ``thirds-lines``, ``golden``, ``keep``);
* :mod:`~studykit.framing.sampling` — dense sampling of a trajectory between its stages and
  its peak values against the vehicle limits.

The planner optimises against these; :mod:`studykit.metrics` measures any trajectory with
them. The cylinder surface samples live in :func:`studykit.geometry.cylinder_surface_points`.
"""

from __future__ import annotations

from . import composition, reference, sampling
from .composition import RULES, desired_screen
from .reference import PiecewiseCubic, Route, route
from .sampling import dense_samples, limit_peaks

__all__ = [
    "composition",
    "reference",
    "sampling",
    "RULES",
    "desired_screen",
    "PiecewiseCubic",
    "Route",
    "route",
    "dense_samples",
    "limit_peaks",
]
