"""A small QP adapter for real-time MPC: DAQP with warm start and row scaling, quadprog as fallback.

Problem form (H fixed for the solver's life, as in linear MPC; the linear term and bounds change
every tick)::

    minimise   1/2 x^T H x + g^T x
    subject to var_lower <= x <= var_upper          (simple bounds, optional)
               row_lower <= R x <= row_upper        (general rows, fixed R)

Why row scaling: MPC rows that map accelerations to predicted widths have norms ~dt^2 (1e-3 here);
active-set tolerances are absolute, so unscaled rows are enforced ~1e3 times looser than others and
solutions lose digits. Every general row is divided by its Euclidean norm once (the bounds are
scaled by the same factor every solve), which changes no solution.

Warm start: :class:`QPSolver` keeps one ``daqp.Model`` and only ``update``s the linear term and the
bounds, so DAQP starts each solve from the previous tick's working set (the API reuses it when no
``sense`` is passed). After a failure the model is set up afresh (cold start).

Also here: :func:`condense_linear_mpc`, the generic condensing of a linear state-space MPC into this
QP form (used by the model-based MPC baseline).

Symbol table (MPC condensing): x_k state (nx,), u_k input (nu,), y_k = C x_k output (ny,),
A, B, C model matrices -> ``a``, ``b``, ``c``; Q_y output weight, R_u input weight, P terminal factor
-> ``q_y``, ``r_u``, ``terminal_factor``; N horizon; U = [u_0; ...; u_{N-1}] the decision vector;
X = Phi x_0 + Gamma U the stacked prediction x_{1..N}.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, NamedTuple

import numpy as np
import quadprog
from numpy.typing import NDArray

from letac.errors import InputError

__all__ = [
    "INFINITY",
    "CondensedMPC",
    "QPResult",
    "QPSolver",
    "QPStatus",
    "condense_linear_mpc",
    "solve_box_qp",
]

FloatArray = NDArray[np.float64]
QPStatus = Literal["optimal", "infeasible", "iteration_limit", "failed"]
SolverName = Literal["daqp", "quadprog"]

#: Bounds beyond this magnitude are "no bound" (DAQP's own infinity is 1e30).
INFINITY = 1e30

_DAQP_STATUS: dict[int, QPStatus] = {1: "optimal", 2: "optimal", -1: "infeasible", -4: "iteration_limit"}


class QPResult(NamedTuple):
    """Solution of one QP (a named tuple: immutable and ~4x cheaper to create than a frozen
    dataclass, which matters at a few microseconds per solve).

    ``x`` is the minimiser (NaN-filled when ``status`` is not ``"optimal"``); ``solver`` says which
    solver produced it (``"quadprog"`` after a DAQP failure); ``solve_us`` is the wall time of the
    solver call(s) in microseconds; ``iterations`` the active-set iterations (DAQP) or -1.
    """

    x: FloatArray
    status: QPStatus
    solver: SolverName
    solve_us: float
    iterations: int
    objective: float


class QPSolver:
    """Repeated solves of a QP with fixed H and R (DAQP, warm-started, rows scaled to unit norm).

    Args:
        hessian: (n, n) symmetric positive definite.
        rows: (m, n) general constraint rows R (m may be 0).
        simple_bounds: whether ``var_lower``/``var_upper`` are passed to :meth:`solve`.
        scale_rows: divide each row of R by its norm (recommended; see module docstring).
        warm_start: keep DAQP's working set between solves (False: cold start every solve).
        fallback: on a DAQP failure, retry with quadprog before reporting failure.
        primal_tol: DAQP's primal feasibility tolerance on the (scaled) rows.
        timer: nanosecond clock for ``solve_us`` (injectable for tests).
    """

    def __init__(
        self,
        hessian: FloatArray,
        rows: FloatArray,
        *,
        simple_bounds: bool = True,
        scale_rows: bool = True,
        warm_start: bool = True,
        fallback: bool = True,
        primal_tol: float = 1e-9,
        timer: Callable[[], int] = time.perf_counter_ns,
    ) -> None:
        import daqp  # the C solver; imported here so importing this module stays cheap

        h = np.ascontiguousarray(hessian, dtype=np.float64)
        r = np.ascontiguousarray(rows, dtype=np.float64).reshape(-1, h.shape[0])
        n = h.shape[0]
        if h.shape != (n, n) or not np.all(np.isfinite(h)) or not np.all(np.isfinite(r)):
            raise InputError(f"QPSolver needs a finite square hessian and rows with {n} columns")
        norms = np.linalg.norm(r, axis=1)
        if np.any(norms == 0.0):
            raise InputError("QPSolver: a constraint row is all zeros; drop it before building the solver")
        self.n_vars = n
        self.n_rows = r.shape[0]
        self.simple_bounds = simple_bounds
        self._row_scale = 1.0 / norms if scale_rows else np.ones_like(norms)
        self._rows_scaled = np.ascontiguousarray(r * self._row_scale[:, None])
        self._hessian = h
        self._warm_start = warm_start
        self._fallback = fallback
        self._timer = timer
        n_simple = n if simple_bounds else 0
        self._n_simple = n_simple
        self._upper = np.full(n_simple + self.n_rows, INFINITY)
        self._lower = np.full(n_simple + self.n_rows, -INFINITY)
        self._linear = np.zeros(n)
        self._daqp = daqp
        self._settings = {"primal_tol": primal_tol}
        self._model = self._new_model()
        # quadprog form: C^T x >= b with C = [I, -I, R_s^T, -R_s^T] (simple parts only if used).
        blocks = ([np.eye(n), -np.eye(n)] if simple_bounds else []) + [
            self._rows_scaled.T,
            -self._rows_scaled.T,
        ]
        self._qp_constraints = np.ascontiguousarray(np.hstack(blocks)) if blocks else np.zeros((n, 0))
        self.last_status: QPStatus = "optimal"

    def _new_model(self) -> Any:
        model = self._daqp.Model()
        exitflag, _ = model.setup(self._hessian, self._linear, self._rows_scaled, self._upper, self._lower)
        if exitflag < 0:
            raise InputError(
                f"DAQP refused the QP (setup exit flag {exitflag}); check that H is positive definite"
            )
        model.settings = self._settings
        return model

    def solve(
        self,
        linear: FloatArray,
        row_lower: FloatArray,
        row_upper: FloatArray,
        var_lower: FloatArray | None = None,
        var_upper: FloatArray | None = None,
    ) -> QPResult:
        """Solve with linear term ``linear`` (n,) and bounds (unscaled; +-inf or |b| >= 1e30: none)."""
        self._fill_bounds(self._lower, self._upper, row_lower, row_upper, var_lower, var_upper)
        return self.solve_prepared(linear, self._lower, self._upper)

    @property
    def row_scale(self) -> FloatArray:
        """The factor each general row (and its bounds) is multiplied by (1 / row norm, or 1)."""
        return self._row_scale

    def prepare_bounds(
        self,
        row_lower: FloatArray,
        row_upper: FloatArray,
        var_lower: FloatArray | None = None,
        var_upper: FloatArray | None = None,
    ) -> tuple[FloatArray, FloatArray]:
        """Full solver-side bounds (simple bounds first, then the scaled rows), new arrays, for
        :meth:`solve_prepared` (callers that build bounds every tick can build these directly)."""
        lower = np.empty(self._n_simple + self.n_rows)
        upper = np.empty(self._n_simple + self.n_rows)
        self._fill_bounds(lower, upper, row_lower, row_upper, var_lower, var_upper)
        return lower, upper

    def _fill_bounds(
        self,
        lower: FloatArray,
        upper: FloatArray,
        row_lower: FloatArray,
        row_upper: FloatArray,
        var_lower: FloatArray | None,
        var_upper: FloatArray | None,
    ) -> None:
        """Write solver-side bounds in place: simple bounds first, then the rows scaled to unit norm."""
        n_s = self._n_simple
        if n_s:
            if var_lower is None or var_upper is None:
                raise InputError("QPSolver was built with simple_bounds=True; pass var_lower and var_upper")
            lower[:n_s] = var_lower
            upper[:n_s] = var_upper
        np.multiply(row_lower, self._row_scale, out=lower[n_s:])
        np.multiply(row_upper, self._row_scale, out=upper[n_s:])

    def solve_prepared(self, linear: FloatArray, lower: FloatArray, upper: FloatArray) -> QPResult:
        """Solve with bounds already in solver form (:meth:`prepare_bounds`): the bare DAQP call
        (warm-started update + solve) with the quadprog fallback, no copying."""
        start = self._timer()
        if not self._warm_start:
            self._linear[:] = linear
            self._lower[:] = lower
            self._upper[:] = upper
            self._model = self._new_model()
        else:
            self._model.update(f=linear, bupper=upper, blower=lower)
        x, objective, exitflag, info = self._model.solve()
        elapsed_ns = self._timer() - start
        if exitflag == 1 or exitflag == 2:  # optimal (2: soft optimal); DAQP's x is finite then
            self.last_status = "optimal"
            return QPResult(x, "optimal", "daqp", elapsed_ns * 1e-3, info["iterations"], objective)
        status = _DAQP_STATUS.get(int(exitflag), "failed")
        self._linear[:] = linear
        if lower is not self._lower:
            self._lower[:] = lower
            self._upper[:] = upper
        # DAQP failed: cold-start DAQP next time and try quadprog now.
        self._model = self._new_model()
        if self._fallback:
            start = self._timer()
            result = self._solve_quadprog()
            elapsed_ns += self._timer() - start
            if result is not None:
                self.last_status = "optimal"
                return QPResult(result[0], "optimal", "quadprog", elapsed_ns * 1e-3, -1, result[1])
        self.last_status = status if status != "optimal" else "failed"
        return QPResult(np.full(self.n_vars, np.nan), self.last_status, "daqp", elapsed_ns * 1e-3, -1, np.nan)

    def solve_quadprog(
        self,
        linear: FloatArray,
        row_lower: FloatArray,
        row_upper: FloatArray,
        var_lower: FloatArray | None = None,
        var_upper: FloatArray | None = None,
    ) -> QPResult:
        """The same problem solved by quadprog only (the cross-check; scaled rows as well)."""
        self._fill_bounds(self._lower, self._upper, row_lower, row_upper, var_lower, var_upper)
        self._linear[:] = linear
        start = self._timer()
        result = self._solve_quadprog()
        elapsed_us = (self._timer() - start) * 1e-3
        if result is None:
            return QPResult(np.full(self.n_vars, np.nan), "infeasible", "quadprog", elapsed_us, -1, np.nan)
        return QPResult(result[0], "optimal", "quadprog", elapsed_us, -1, result[1])

    def _solve_quadprog(self) -> tuple[FloatArray, float] | None:
        n_s = self._n_simple
        lower, upper = self._lower, self._upper
        bounds = np.concatenate([lower[:n_s], -upper[:n_s], lower[n_s:], -upper[n_s:]])
        keep = bounds > -0.5 * INFINITY  # drop absent bounds (quadprog has no infinity)
        try:
            x, objective, *_ = quadprog.solve_qp(
                self._hessian, -self._linear, self._qp_constraints[:, keep], bounds[keep], 0
            )
        except ValueError:  # "constraints are inconsistent, no solution"
            return None
        return np.asarray(x, dtype=np.float64), float(objective)


def solve_box_qp(
    hessian: FloatArray,
    linear: FloatArray,
    rows: FloatArray,
    row_lower: FloatArray,
    row_upper: FloatArray,
    var_lower: FloatArray | None = None,
    var_upper: FloatArray | None = None,
    *,
    solver: SolverName = "daqp",
) -> QPResult:
    """One-off solve of min 1/2 x^T H x + g^T x s.t. row/variable bounds (see :class:`QPSolver`)."""
    qp = QPSolver(hessian, rows, simple_bounds=var_lower is not None or var_upper is not None)
    n = qp.n_vars
    v_lo = None if not qp.simple_bounds else (np.full(n, -np.inf) if var_lower is None else var_lower)
    v_hi = None if not qp.simple_bounds else (np.full(n, np.inf) if var_upper is None else var_upper)
    if solver == "quadprog":
        return qp.solve_quadprog(linear, row_lower, row_upper, v_lo, v_hi)
    return qp.solve(linear, row_lower, row_upper, v_lo, v_hi)


@dataclass(frozen=True, eq=False)
class CondensedMPC:
    """A linear MPC condensed into the QP of :class:`QPSolver` (decision U = [u_0; ...; u_{N-1}]).

    Cost: sum_{k=1}^{N} w_k (C x_k - r_k)^T Q_y (C x_k - r_k) + sum_{k=0}^{N-1} u_k^T R_u u_k,
    w = (1, ..., 1, P). ``hessian`` (N nu, N nu); :meth:`linear_term` gives g for a state x_0 and a
    reference; :meth:`row_bounds` the bounds of ``rows`` (one row per finite state bound and step);
    ``input_lower``/``input_upper`` (N nu,) are the simple bounds on U.
    """

    horizon: int
    n_states: int
    n_inputs: int
    n_outputs: int
    hessian: FloatArray
    state_map: FloatArray  # Phi (N nx, nx)
    input_map: FloatArray  # Gamma (N nx, N nu)
    linear_from_state: FloatArray  # (N nu, nx): g = linear_from_state x0 - linear_from_reference r
    linear_from_reference: FloatArray  # (N nu, N ny)
    rows: FloatArray  # (m, N nu)
    rows_from_state: FloatArray  # (m, nx)
    row_lower_base: FloatArray  # (m,)
    row_upper_base: FloatArray  # (m,)
    input_lower: FloatArray  # (N nu,)
    input_upper: FloatArray  # (N nu,)

    def linear_term(self, state: FloatArray, reference: FloatArray) -> FloatArray:
        """g (N nu,) for the current state x_0 (nx,) and output reference (ny,) or (N, ny)."""
        ref = np.broadcast_to(np.asarray(reference, dtype=np.float64), (self.horizon, self.n_outputs))
        return np.asarray(self.linear_from_state @ state - self.linear_from_reference @ ref.reshape(-1))

    def row_bounds(self, state: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Lower and upper bounds (m,) of ``rows`` U for the current state x_0."""
        shift = self.rows_from_state @ state
        return self.row_lower_base - shift, self.row_upper_base - shift

    def predict(self, state: FloatArray, inputs: FloatArray) -> FloatArray:
        """Predicted states x_{1..N} (N, nx) for U (N nu,) or (N, nu)."""
        u = np.asarray(inputs, dtype=np.float64).reshape(-1)
        return np.asarray(self.state_map @ state + self.input_map @ u).reshape(self.horizon, self.n_states)

    def solver(self, **options: object) -> QPSolver:
        """A :class:`QPSolver` for this problem (input bounds as simple bounds); options pass through."""
        rows = self.rows if self.rows.size else np.zeros((0, self.hessian.shape[0]))
        return QPSolver(self.hessian, rows, simple_bounds=True, **options)  # type: ignore[arg-type]


def condense_linear_mpc(
    a: FloatArray,
    b: FloatArray,
    c: FloatArray,
    q_y: FloatArray,
    r_u: FloatArray,
    horizon: int,
    *,
    terminal_factor: float = 1.0,
    input_lower: FloatArray | float = -np.inf,
    input_upper: FloatArray | float = np.inf,
    state_lower: FloatArray | None = None,
    state_upper: FloatArray | None = None,
) -> CondensedMPC:
    """Condense x_{k+1} = A x_k + B u_k, y = C x into the QP over U (see :class:`CondensedMPC`).

    ``q_y`` (ny, ny) and ``r_u`` (nu, nu) symmetric (R_u positive definite so H is); bounds on u
    broadcast to (nu,); ``state_lower``/``state_upper`` (nx,) with +-inf for free components: each
    component with a finite bound on either side gives N rows (steps 1..N), in step-major order.
    """
    a_m = np.atleast_2d(np.asarray(a, dtype=np.float64))
    nx = a_m.shape[0]
    b_m = np.asarray(b, dtype=np.float64).reshape(nx, -1)
    nu = b_m.shape[1]
    c_m = np.asarray(c, dtype=np.float64).reshape(-1, nx)
    ny = c_m.shape[0]
    q = np.asarray(q_y, dtype=np.float64).reshape(ny, ny)
    r = np.asarray(r_u, dtype=np.float64).reshape(nu, nu)
    n = int(horizon)
    if a_m.shape != (nx, nx) or n < 1 or not terminal_factor > 0:
        raise InputError("condense_linear_mpc: A must be square, horizon >= 1 and terminal_factor > 0")
    phi = np.zeros((n * nx, nx))
    gamma = np.zeros((n * nx, n * nu))
    power = np.eye(nx)
    powers = []
    for k in range(n):
        powers.append(power)  # A^k
        power = a_m @ power
        phi[k * nx : (k + 1) * nx] = power  # A^{k+1}
    for k in range(n):
        for j in range(k + 1):
            gamma[k * nx : (k + 1) * nx, j * nu : (j + 1) * nu] = powers[k - j] @ b_m
    c_bar = np.kron(np.eye(n), c_m)
    weights = np.ones(n)
    weights[-1] = terminal_factor
    q_bar = np.kron(np.diag(weights), q)
    r_bar = np.kron(np.eye(n), r)
    cg = c_bar @ gamma
    hessian = 2.0 * (cg.T @ q_bar @ cg + r_bar)
    hessian = 0.5 * (hessian + hessian.T)
    lin_state = 2.0 * cg.T @ q_bar @ c_bar @ phi
    lin_ref = 2.0 * cg.T @ q_bar
    lo = np.full(nx, -np.inf) if state_lower is None else np.asarray(state_lower, dtype=np.float64)
    hi = np.full(nx, np.inf) if state_upper is None else np.asarray(state_upper, dtype=np.float64)
    bounded = np.flatnonzero(np.isfinite(lo) | np.isfinite(hi))
    select = np.concatenate([k * nx + bounded for k in range(n)]) if bounded.size else np.zeros(0, dtype=int)
    rows = gamma[select]
    rows_from_state = phi[select]
    u_lo = np.tile(np.broadcast_to(np.asarray(input_lower, dtype=np.float64), (nu,)), n)
    u_hi = np.tile(np.broadcast_to(np.asarray(input_upper, dtype=np.float64), (nu,)), n)
    return CondensedMPC(
        horizon=n,
        n_states=nx,
        n_inputs=nu,
        n_outputs=ny,
        hessian=hessian,
        state_map=phi,
        input_map=gamma,
        linear_from_state=lin_state,
        linear_from_reference=lin_ref,
        rows=rows,
        rows_from_state=rows_from_state,
        row_lower_base=np.tile(lo[bounded], n),
        row_upper_base=np.tile(hi[bounded], n),
        input_lower=u_lo,
        input_upper=u_hi,
    )
