r"""The quadrotor-camera planner: variable-horizon contour following with target framing.

One base problem (paper §4.4, Eq. 12 and Eq. 16; Appendices C–D), declared the way rockit
declares an optimal control problem — named states, controls, costs and constraints — with the
four methods as interchangeable orientation cost terms on it::

    ocp      = variable-horizon OCP, N stages (default 100), Δt = T / N, T free
    # states (27)
    q        = (x, y, z, ψ_q, ψ_g, φ_g)            position (m, y up), quad yaw, gimbal yaw, pitch
    q̇, a, j  = derivatives of q                    a = *specific thrust* for x, y, z (m/s²)
    θ, θ̇     progress on the reference spline (m, m/s);     T   end time (s), Ṫ = 0
    # controls (7)
    u        = snap of the 6 DOF (the model input);  v   progress acceleration
    # dynamics: exact zero-order hold of   q̈ = a + g,  ȧ = j,  j̇ = u   (g = (0, −9.81, 0, 0, 0, 0))
    s_{k+1}  = A(Δt) s_k + B(Δt) u_k + c(Δt)        (studykit.model.discrete_matrices)
    θ_{k+1}  = θ_k + θ̇_k Δt + v_k Δt²/2,   θ̇_{k+1} = θ̇_k + v_k Δt
    # boundary conditions
    s_0      = first keyframe, at rest (v = 0, a = (0, 9.81, 0), j = 0), angles free
    θ_0 = 0, θ̇_0 = 0;   θ_N = L, θ̇_N = 0;   s_N at rest (end_at_rest)
    # path constraints (stage-wise)
    ‖ṙ‖ ≤ v_max,  |ẏ| ≤ v_vert,  ‖a + g‖ ≤ a_max,  |j| ≤ j_max,  |u| ≤ snap_max,  y ≥ y_min
    φ_g ∈ [φ_min, φ_max],  |ψ_g| ≤ ψ_g,max,  angular rates / accelerations / jerks / snaps bounded
    |Δ(ψ_q + ψ_g)|, |Δφ_g| ≤ π per stage                            (Eq. 13, angular change)
    0 ≤ θ ≤ L,  0 ≤ θ̇ ≤ θ̇_max,  |v| ≤ v_θ,max                      (Eq. 15)
    # base cost J (Eq. 16), summed over the stages k = 0..N
    w_c ‖ε_c‖² + w_l ε_l²                    contour and lag error to r_d(θ_k) (tangent-split)
    w_j ‖j_lin‖² + w_ja ‖j_ang‖²             jerk, linear and angular
    w_T T + w_v v²                           end time and progress input
    # method terms (one of)
    ours     w_f c_f / σ_f² + w_v c_v / σ_v²      framing Eq. 3 + visibility Eq. 11 (corrected)
    ours-cf  w_f c_f / σ_f²                       framing only (the paper's ablation)
    ang      w_a ((ψ_q+ψ_g − ψ_ref(θ))² + (φ_g − φ_ref(θ))²) / σ_a²   keyframe angles (unwrapped)
    lookat   w_l c_f(ℓ(θ), centre) / σ_f²          forward axis towards interpolated ray hits

with ``c_f = ‖p̂_v − v̂_d(θ)‖²``, ``p_v = R(ψ_q+ψ_g, φ_g)(p_t(θ) − r)`` (camera *to* target) and
``c_v`` the smooth frustum penalty of :mod:`studykit.planner.terms`.

Where each part lives (the code reads like the list above):

* :mod:`.layout` — the stage variables by name (``X.theta``, ``U.snap``; the model's
  ``studykit.model.STATE``/``INPUT``);
* :mod:`.rows` — every path constraint as one named row ``(name, expression, lower, upper)``:
  the NLP bounds, the check between the stages and its error message come from it;
* :mod:`.costs` — the base cost terms as declarations; :mod:`.registry` — the methods as
  classes in one registry (:func:`methods` lists them; adding one is one class);
* :mod:`.instance` — one problem instance per plan: the references, scales, parameters and
  bounds derived once; extensions (extra rows, terms, parameter blocks, cache-key data) and
  via-points plug in there;
* :mod:`.problem` — the NLP built once per structure and cached; :mod:`.guess` — initial
  guesses; :mod:`.checks` — can a keyframe frame its target, does the target stay in view.

The references over θ and the composition rules are :mod:`studykit.framing` (shared with
:mod:`studykit.metrics`).

>>> from studykit.planner import plan, PlannerOptions     # doctest: +SKIP
>>> traj = plan(shot, "ours", PlannerOptions(N=100))       # doctest: +SKIP
"""

from __future__ import annotations

from ..framing.composition import RULES, desired_screen
from .core import plan, solver_stats, unframeable_keyframes
from .costs import CostTerm
from .instance import Extension, ProblemInstance
from .registry import METHODS, Method, methods, register, unregister
from .options import PlannerOptions
from .problem import build_count, clear_cache
from .rows import BoundContext, PathRow

__all__ = [
    "plan",
    "unframeable_keyframes",
    "solver_stats",
    "PlannerOptions",
    "METHODS",
    "methods",
    "Method",
    "register",
    "unregister",
    "PathRow",
    "BoundContext",
    "CostTerm",
    "Extension",
    "ProblemInstance",
    "desired_screen",
    "RULES",
    "build_count",
    "clear_cache",
]
