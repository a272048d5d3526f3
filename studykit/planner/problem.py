"""The stage-structured NLP, built once per problem structure and cached.

Decision variables in stage order (what ``fatrop``'s structure detection needs, and harmless
for IPOPT)::

    w = [X_0, U_0, X_1, U_1, …, X_{N-1}, U_{N-1}, X_N]        X_k, U_k: see .layout

Constraints in stage order: the gap ``X_{k+1} − F(X_k, U_k) = 0`` of stage ``k`` followed by
its rows of the path-constraint table (:mod:`.rows`); then the terminal rows at ``X_N``. The
objective is the sum of the declared cost terms (:mod:`.costs`, the method's own in
:mod:`.registry`) over the stages. Everything that varies between shots — spline coefficients,
weights, the safe-frame normals, an extension's data — is the parameter vector ``P``; bounds
carry the limits, the initial state and the terminal conditions. So a new shot, new weights or
new limits never rebuild the problem.

Per-stage parameters: a spec may also declare ``stage_params`` — blocks ``(name, size)`` that
take one value per stage (e.g. the half-planes of a stage's safe corridor, linearised around a
guess). Their stage-``k`` values ``Q_k`` are a further input of the stage functions
(``L(X_k, U_k, P, Q_k)``, ``h(X_k, U_k, P, Q_k)``, ``hN(X_N, P, Q_N)``, read with
``stage.param(name)`` like a global block) and the NLP's parameter vector is::

    p = [P, Q_0, Q_1, …, Q_N]

A spec without them builds exactly the functions and NLP it built before (no ``Q`` input).

A :class:`ProblemSpec` says what to build: the reference channels, cost terms, rows and
parameter blocks, plus a ``key`` that identifies that structure (the method's structure name
and any extension's shape data); :func:`get_problem` caches by the spec's key, the horizon,
the keyframe capacity and the options' structural fields.
"""

from __future__ import annotations

import dataclasses
import re
import threading
import time

import numpy as np

from ..errors import PlanningError
from ..framing.reference import PiecewiseCubic
from .costs import CostTerm
from .layout import NU, NX, X
from .rows import PathRow, RowTable
from .stage import Stage

__all__ = ["ProblemSpec", "BuiltProblem", "get_problem", "build_count", "clear_cache", "N_NORMALS"]

N_NORMALS = 12  # 4 safe-frame planes × 3
_RUNNING = ("running_per_stage", "running_per_s")

_lock = threading.Lock()
_cache: dict[tuple, "BuiltProblem"] = {}
_builds = 0


def _ident(name: str) -> str:
    """``name`` as a CasADi function-name part (letters, digits, single underscores)."""
    return re.sub(r"_+", "_", re.sub(r"[^A-Za-z0-9]", "_", name)).strip("_") or "method"


def build_count() -> int:
    """How many problems have been built in this process (a cache miss each)."""
    return _builds


def clear_cache() -> None:
    """Forget every built problem (the next plan rebuilds)."""
    with _lock:
        _cache.clear()


@dataclasses.dataclass(frozen=True, eq=False)
class ProblemSpec:
    """What one built problem contains. ``channels``: reference channel names (``rx, ry, rz``
    first); ``terms``/``rows``: the cost terms and path rows; ``params``: extra parameter
    blocks ``(name, size)`` (an extension's data, read with ``stage.param(name)``); ``key``:
    hashable data that tells structures apart (the method's structure, extension shapes)."""

    structure: str
    channels: tuple[str, ...]
    terms: tuple[CostTerm, ...]
    rows: tuple[PathRow, ...]
    params: tuple[tuple[str, int], ...] = ()
    key: tuple = ()
    stage_params: tuple[tuple[str, int], ...] = ()

    def __post_init__(self) -> None:
        names = [t.name for t in self.terms]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise PlanningError(f"cost terms must have distinct names; {dup} appear more than once")
        blocks = [n for n, _ in self.params] + [n for n, _ in self.stage_params]
        dup = sorted({n for n in blocks if blocks.count(n) > 1})
        if dup:
            raise PlanningError(f"parameter blocks (params and stage_params) must have distinct names; {dup} appear more than once")

    @property
    def n_stage_params(self) -> int:
        """Size of one stage's block ``Q_k`` (0 without stage parameters)."""
        return sum(int(n) for _, n in self.stage_params)

    @property
    def weight_names(self) -> tuple[str, ...]:
        return tuple(t.name for t in self.terms) + _RUNNING

    def n_params(self, capacity: int) -> int:
        S = capacity - 1
        return S + 4 * S * len(self.channels) + len(self.weight_names) + N_NORMALS + sum(n for _, n in self.params)

    def pack(self, capacity: int, ref: PiecewiseCubic, weights: dict[str, float], normals: np.ndarray, blocks: dict | None = None,
             stage_blocks: dict | None = None, N: int | None = None) -> np.ndarray:
        """The parameter vector for one shot: ``P``, then (with ``stage_params``) ``Q_0..Q_N``
        from ``stage_blocks`` {name: (N+1, size)} (``N`` the horizon)."""
        if ref.n_channels != len(self.channels):
            raise PlanningError(f"internal: {self.structure!r} needs {len(self.channels)} reference channels, got {ref.n_channels}")
        blocks = blocks or {}
        missing = sorted({n for n, _ in self.params} - set(blocks))
        if missing:
            raise PlanningError(f"internal: parameter block(s) {missing} were not given values")
        starts, coeffs = ref.padded(capacity)
        w = np.array([weights[name] for name in self.weight_names], dtype=float)
        extra = []
        for name, size in self.params:
            v = np.asarray(blocks[name], float).ravel()
            if v.shape != (size,):
                raise PlanningError(f"parameter block {name!r} must hold {size} values, got {v.size}")
            extra.append(v)
        out = np.concatenate([starts, coeffs.ravel(order="C"), w, np.asarray(normals, float).ravel(order="C"), *extra])
        if not self.stage_params:
            return out
        return np.concatenate([out, self.pack_stages(stage_blocks, N).ravel(order="C")])

    def pack_stages(self, stage_blocks: dict | None, N: int | None) -> np.ndarray:
        """``Q`` (N+1, n_stage_params): the per-stage blocks side by side, stage by stage."""
        stage_blocks = stage_blocks or {}
        if N is None:
            raise PlanningError("internal: the horizon N is needed to pack per-stage parameters")
        missing = sorted({n for n, _ in self.stage_params} - set(stage_blocks))
        if missing:
            raise PlanningError(f"internal: per-stage parameter block(s) {missing} were not given values")
        cols = []
        for name, size in self.stage_params:
            v = np.asarray(stage_blocks[name], float)
            if v.shape != (N + 1, size):
                raise PlanningError(f"per-stage parameter block {name!r} must be ({N + 1}, {size}) (one row per stage 0..N), got {v.shape}")
            cols.append(v)
        return np.hstack(cols) if cols else np.zeros((N + 1, 0))


class BuiltProblem:
    """One built solver and its helper functions (evaluated numerically after a solve)."""

    def __init__(self, spec: ProblemSpec, N: int, capacity: int, solver: str, solver_opts: dict, key: tuple, midpoints: bool = False, warm_opts: dict | None = None):
        import casadi as ca

        start = time.perf_counter()
        self.spec, self.N, self.capacity, self.solver_name, self.key = spec, N, capacity, solver, key
        self.midpoints = midpoints
        self.warm_opts = warm_opts
        self.warm_solver = None
        self.table = RowTable(spec.rows)
        self.n_global = spec.n_params(capacity)
        self.n_q = spec.n_stage_params
        self.n_p = self.n_global + (N + 1) * self.n_q
        C = len(spec.channels)
        S = capacity - 1

        Xs_ = ca.SX.sym("X", NX)
        Us_ = ca.SX.sym("U", NU)
        P = ca.SX.sym("P", self.n_global)
        Q = ca.SX.sym("Q", self.n_q)
        # the stage functions take Q_k only when the spec has per-stage blocks: a scene-free
        # problem builds exactly the functions it always built
        q_in = [Q] if self.n_q else []
        starts = P[0:S]
        coeffs = P[S : S + 4 * S * C]
        off = S + 4 * S * C
        weights = {name: P[off + i] for i, name in enumerate(spec.weight_names)}
        off += len(spec.weight_names)
        # the safe-frame normals (right, left, top, bottom) have a structural zero each — side
        # planes none along view y, top/bottom none along view z (terms.safe_frame_normals) —
        # and leaving it out of the expressions makes the visibility term's derivatives cheaper
        normals = [[0 if (j == 1 and k < 2) or (j == 2 and k >= 2) else P[off + 3 * k + j] for j in range(3)] for k in range(4)]
        off += N_NORMALS
        blocks = {}
        for name, size in spec.params:
            blocks[name] = P[off : off + size]
            off += size
        off = 0
        for name, size in spec.stage_params:
            blocks[name] = Q[off : off + size]
            off += size

        def stage(x, u):
            theta = x[X.theta]
            r = PiecewiseCubic.casadi_eval(theta, starts, coeffs, C)
            dr = PiecewiseCubic.casadi_eval(theta, starts, coeffs, C, nu=1)
            ref = {name: r[i] for i, name in enumerate(spec.channels)}
            dref = {name: dr[i] for i, name in enumerate(spec.channels)}
            return Stage(x, u, N, ref, dref, weights, blocks, normals)

        st = stage(Xs_, Us_)
        # what the viewer sees (path deviation, framing, visibility) weighs each stage by its
        # share of the video's time (a time integral, running_per_s = 1 / T_ref) or, as
        # Eq. 12 literally, by 1 per stage. The smoothness terms stay per stage (Eq. 16);
        # weighting them by time too cost 1.5 more IPOPT iterations on the benchmark.
        rho = weights["running_per_stage"] + weights["running_per_s"] * st.end_time
        values = []
        for term in spec.terms:
            v = weights[term.name] * term.expression(st)
            values.append(rho * v if term.running else v)
        terminal_mask = np.array([t.terminal for t in spec.terms])
        stage_cost = ca.sum1(ca.vertcat(*values)) if values else ca.SX(0)
        terminal_cost = ca.sum1(ca.vertcat(*[v for v, t in zip(values, spec.terms) if t.terminal])) if terminal_mask.any() else ca.SX(0)

        theta_next = st.theta + st.theta_rate * st.dt + st.progress_acceleration * st.dt**2 / 2
        rate_next = st.theta_rate + st.progress_acceleration * st.dt
        F = ca.Function("F", [Xs_, Us_], [ca.vertcat(st.next_state, theta_next, rate_next, st.end_time)])

        stage_exprs, self.stage_layout = self.table.stage_rows(st, midpoints)
        self.path_rows = sum(n for _, n in self.stage_layout)
        # Common subexpressions (framing and visibility share the view-frame target, a
        # corridor's rows the stage's control points) make the stage functions cheaper. (A
        # distance grid baked into the problem once made finding them take minutes; the scene
        # is now per-stage linear data, scene_terms.)
        cse = {"cse": True}
        h = ca.Function("h", [Xs_, Us_, P, *q_in], [ca.vertcat(*stage_exprs) if stage_exprs else ca.SX(0, 1)], cse)
        st_term = stage(Xs_, None)
        term_exprs, self.terminal_layout = self.table.terminal_rows(st_term)
        hN = ca.Function("hN", [Xs_, P, *q_in], [ca.vertcat(*term_exprs) if term_exprs else ca.SX(0, 1)])
        dense_exprs, self.dense_layout = self.table.dense_rows(st_term)
        self.dense_fn = ca.Function("dense", [Xs_, P, *q_in], [ca.vertcat(*dense_exprs) if dense_exprs else ca.SX(0, 1)])
        # common subexpressions (the target in the view frame that framing and visibility
        # both read, the position error of contour and lag) are computed once per stage
        L_stage = ca.Function("L", [Xs_, Us_, P, *q_in], [stage_cost], cse)
        L_term = ca.Function("LN", [Xs_, P, *q_in], [terminal_cost], cse)
        self.terms_fn = ca.Function("terms", [Xs_, Us_, P, *q_in], [ca.vertcat(*values) if values else ca.SX(0, 1)])
        self.terminal_mask = terminal_mask

        Pall = ca.SX.sym("P", self.n_p) if self.n_q else P
        Pg = Pall[: self.n_global] if self.n_q else P

        def qk(k):  # Q_k as the list of extra stage-function arguments
            return [Pall[self.n_global + k * self.n_q : self.n_global + (k + 1) * self.n_q]] if self.n_q else []

        Xk = [ca.SX.sym(f"X{k}", NX) for k in range(N + 1)]
        Uk = [ca.SX.sym(f"U{k}", NU) for k in range(N)]
        wvars, g, J = [], [], 0
        equality: list[bool] = []
        for k in range(N):
            wvars += [Xk[k], Uk[k]]
            J = J + L_stage(Xk[k], Uk[k], Pg, *qk(k))
            g.append(Xk[k + 1] - F(Xk[k], Uk[k]))
            equality += [True] * NX
            g.append(h(Xk[k], Uk[k], Pg, *qk(k)))
            equality += [False] * self.path_rows
        wvars.append(Xk[N])
        J = J + L_term(Xk[N], Pg, *qk(N))
        g.append(hN(Xk[N], Pg, *qk(N)))
        equality += [False] * sum(n for _, n in self.terminal_layout)
        nlp = {"x": ca.vertcat(*wvars), "f": J, "g": ca.vertcat(*g), "p": Pall}
        self.nx_total = nlp["x"].shape[0]
        self.ng_total = nlp["g"].shape[0]
        self.equality = np.array(equality)

        opts = dict(solver_opts)
        if solver == "fatrop":
            opts["structure_detection"] = "auto"
            opts["equality"] = equality
        self.nlp = nlp
        self.solver = ca.nlpsol(f"planner_{_ident(spec.structure)}_{N}_{solver}", solver, nlp, opts)
        self.dynamics = F
        self.path = h
        self.path_terminal = hN
        self.build_time_s = time.perf_counter() - start
        self.lock = threading.Lock()

    # -- layout helpers ------------------------------------------------------------------
    def split(self, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Flat decision vector -> (X (N+1, NX), U (N, NU))."""
        w = np.asarray(w, float).ravel()
        stride = NX + NU
        body = w[: self.N * stride].reshape(self.N, stride)
        xs = np.vstack([body[:, :NX], w[self.N * stride :][None, :]])
        return xs, body[:, NX:]

    def join(self, xs: np.ndarray, us: np.ndarray) -> np.ndarray:
        """(X (N+1, NX), U (N, NU)) -> flat decision vector."""
        body = np.hstack([xs[:-1], us]).ravel()
        return np.concatenate([body, xs[-1]])

    def g_bounds(self, ctx) -> tuple[np.ndarray, np.ndarray]:
        """Constraint bounds from the row table at ``ctx`` (a :class:`~.rows.BoundContext`):
        zero dynamics gaps, then each stage's rows, then the terminal rows."""
        lo_s, hi_s = self.table.constraint_bounds(ctx, self.stage_layout)
        lo_t, hi_t = self.table.constraint_bounds(ctx, self.terminal_layout)
        lbg = np.concatenate([np.tile(np.concatenate([np.zeros(NX), lo_s]), self.N), lo_t])
        ubg = np.concatenate([np.tile(np.concatenate([np.zeros(NX), hi_s]), self.N), hi_t])
        return lbg, ubg

    def _warm(self):
        """The solver for warm starts (IPOPT): built once, on first use, from the same NLP and
        the cold solver's derivative functions (0.5 s instead of 1.5 s at N = 100)."""
        if self.warm_solver is None:
            import casadi as ca

            fns = {k: self.solver.get_function(n) for k, n in (("hess_lag", "nlp_hess_l"), ("jac_g", "nlp_jac_g"), ("grad_f", "nlp_grad_f"))}
            name = f"planner_{_ident(self.spec.structure)}_{self.N}_{self.solver_name}_warm"
            self.warm_solver = ca.nlpsol(name, self.solver_name, self.nlp, {**self.warm_opts, **fns})
        return self.warm_solver

    def warm_bounds(self, x0: np.ndarray, lbx: np.ndarray, ubx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Variable bounds ``(lbx, ubx)`` (n,) for a re-plan from ``x0`` (n,): the gimbal yaw of
        stage 0 (rad) held at its value in ``x0``.

        Only the camera yaw (quadrotor + gimbal yaw) enters the costs and rows; a constant
        offset between the two changes neither (0.1 rad moved the objective by < 1e-11 and no
        row at the optima of three benchmark shots), so without ``fix_initial_orientation``
        only the ±gimbal_yaw_max bounds choose it — through IPOPT's barrier while they are
        inactive (a warm solve spent iterations re-centring it), exactly where the gimbal's
        yaw spans its range. Holding it keeps the previous plan's split (continuous for an
        editor); it is a restriction only in the second case, and on the 24 benchmark
        re-plans cost no objective (the largest gap to a cold solve 3.5e-6 → 3.7e-6, the gap
        smaller on 18; a cold solve with the offset held at 0 instead came out up to 8e-6
        worse)."""
        lbx, ubx = np.array(lbx, float), np.array(ubx, float)
        i = X.gimbal_yaw  # stage 0's state opens the decision vector
        lbx[i] = ubx[i] = float(np.clip(x0[i], lbx[i], ubx[i]))
        return lbx, ubx

    def solve(self, x0, p, lbx, ubx, lbg, ubg, warm: bool = False) -> tuple[dict, dict, float]:
        """Run the solver from the primal guess ``x0``; returns (result arrays, solver stats
        with ``cpu_time_s``, wall time s).

        ``warm``: ``x0`` is a previous solution. IPOPT then keeps it where it is (tiny bound
        push, the quadrotor/gimbal yaw split of stage 0 held: :meth:`warm_bounds`), starts
        from a small barrier parameter that falls monotonically and stops at a looser overall
        tolerance or once the objective has settled with the constraints holding (constraints
        as strict as a cold solve; see the options ``warm_mu_init``, ``warm_tol`` and
        ``warm_objective_change``). Passing the previous multipliers as well was measured
        slower on the benchmark (fewer iterations on most shots, many more on a few)."""
        warm = bool(warm and self.warm_opts is not None)
        if warm:
            lbx, ubx = self.warm_bounds(np.asarray(x0, float).ravel(), lbx, ubx)
        args = dict(x0=x0, p=p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        with self.lock:
            solver = self._warm() if warm else self.solver
            start, cpu = time.perf_counter(), time.process_time()
            try:
                res = solver(**args)
            except RuntimeError as exc:  # casadi raises on NaN evaluations and solver crashes
                return {}, {"return_status": f"solver error: {exc}".splitlines()[0], "success": False}, time.perf_counter() - start
            wall = time.perf_counter() - start
            stats = dict(solver.stats())
            stats["cpu_time_s"] = time.process_time() - cpu
        return {k: np.asarray(v).ravel() for k, v in res.items()}, stats, wall

    def stage_terms(self, Xv: np.ndarray, Uv: np.ndarray, p: np.ndarray) -> dict[str, float]:
        """Weighted cost terms summed over the stages (the last stage without input), by
        report group (``position``, ``jerk``, ``end_time``, ``progress``, ``orientation``, …)."""
        Ufull = np.vstack([Uv, np.zeros((1, NU))])
        pg, q = self.split_params(p)
        extra = [q.T] if self.n_q else []
        vals = np.asarray(self.terms_fn.map(self.N + 1)(Xv.T, Ufull.T, pg, *extra)).T  # (N+1, n_terms)
        vals[-1, ~self.terminal_mask] = 0.0
        total = vals.sum(axis=0)
        out: dict[str, float] = {}
        for term, v in zip(self.spec.terms, total):
            out[term.report_as] = out.get(term.report_as, 0.0) + float(v)
        return out

    def split_params(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The parameter vector -> (global part ``P`` (n_global,), ``Q`` (N+1, n_q))."""
        p = np.asarray(p, float).ravel()
        if p.shape != (self.n_p,):
            raise PlanningError(f"internal: the parameter vector must hold {self.n_p} values, got {p.size}")
        return p[: self.n_global], p[self.n_global :].reshape(self.N + 1, self.n_q)

    def dense_values(self, Xd: np.ndarray, p: np.ndarray, stage: np.ndarray | None = None) -> np.ndarray:
        """Values (M, n) of the dense expression rows at stage states ``Xd`` (M, NX);
        ``stage`` (M,) the stage 0..N each sample belongs to (whose ``Q_k`` it reads; needed
        with per-stage parameters)."""
        if not self.dense_layout:
            return np.zeros((len(Xd), 0))
        pg, q = self.split_params(p)
        if not self.n_q:
            return np.asarray(self.dense_fn.map(len(Xd))(Xd.T, pg)).T
        if stage is None:
            raise PlanningError("internal: dense_values needs each sample's stage with per-stage parameters")
        k = np.clip(np.asarray(stage, int).ravel(), 0, self.N)
        if k.shape != (len(Xd),):
            raise PlanningError(f"internal: dense_values: {len(Xd)} samples but {k.size} stage indices")
        return np.asarray(self.dense_fn.map(len(Xd))(Xd.T, pg, q[k].T)).T


def _solver_options(solver: str, max_iter: int, tol: float, constr_viol_tol: float, mu_init: float, mu_strategy: str, linear_solver: str) -> dict:
    common = {"print_time": False, "error_on_fail": False}
    if solver == "ipopt":
        ipopt = {
            "print_level": 0,
            "sb": "yes",
            "max_iter": max_iter,
            "tol": tol,
            "acceptable_tol": tol * 100,
            "constr_viol_tol": constr_viol_tol,
            "mu_init": mu_init,
            "mu_strategy": mu_strategy,
            "linear_solver": linear_solver,
        }
        if linear_solver == "mumps":
            # MUMPS's own matrix scaling off: on the benchmark OURS solved 10 % faster with the
            # same iterations and successes (the KKT systems here are well scaled already)
            ipopt.update(mumps_permuting_scaling=0, mumps_scaling=0)
        return {**common, "ipopt": ipopt}
    return {
        **common,
        "fatrop": {"print_level": 0, "max_iter": max_iter, "tol": tol, "mu_init": mu_init},
    }


def get_problem(spec: ProblemSpec, N: int, capacity: int, options) -> BuiltProblem:
    """The cached problem for this spec (its key), horizon, capacity and the options'
    structural fields."""
    global _builds
    key = (spec.structure, spec.key, N, capacity) + options.structure_key()
    with _lock:
        prob = _cache.get(key)
        if prob is not None:
            return prob
        opts = _solver_options(
            options.solver, options.max_iter, options.tol, options.constr_viol_tol, options.mu_init,
            options.mu_strategy, options.ipopt_linear_solver,
        )
        warm = None
        if options.solver == "ipopt":
            push = 1e-8  # keep the previous solution where it is (IPOPT's default moves it 1 %)
            warm = {**opts, "ipopt": {
                **opts["ipopt"], "mu_strategy": "monotone", "mu_init": options.warm_mu_init, "tol": options.warm_tol,
                "bound_push": push, "bound_frac": push, "slack_bound_push": push, "slack_bound_frac": push,
                # stop at the first iterate whose constraints hold to 10 × constr_viol_tol once
                # the objective has settled (options.warm_objective_change). The dual gates are
                # loose: the last iterations of a re-plan mostly move the quadrotor/gimbal yaw
                # split (bench-03: from iteration 5 of 12 nothing else by > 0.04 m, rad or rad/s)
                # while the multipliers of the gimbal-yaw rows converge; an overall error of 1
                # (was 0.1) and no complementarity gate (was 1e-2) saved 2-5 iterations on 6 of
                # the 24 benchmark re-plans, none elsewhere, the objective gaps unchanged
                "acceptable_iter": 1, "acceptable_tol": 1.0, "acceptable_compl_inf_tol": 1e20,
                "acceptable_constr_viol_tol": 10 * options.constr_viol_tol, "acceptable_obj_change_tol": options.warm_objective_change,
                # no iterative-refinement step unless a solve's residual asks for one (16 re-plans:
                # 10 % less time, the same iterations and objectives)
                "min_refinement_steps": 0,
            }}
        try:
            prob = BuiltProblem(spec, N, capacity, options.solver, opts, key, midpoints=options.midpoint_limits, warm_opts=warm)
        except RuntimeError as exc:
            raise PlanningError(f"could not build the {options.solver} problem for {spec.structure!r}, N={N}: {exc}") from exc
        _cache[key] = prob
        _builds += 1
        return prob
