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

Warm start: :class:`QPSolver` keeps one ``daqp.Model`` and only updates the linear term and the
bounds (``Model.update``), so DAQP starts each solve from the previous tick's working set. After a
failure (and on :meth:`QPSolver.reset`) the model is set up afresh (cold start).

The condensing of a linear state-space MPC into this form is in :mod:`letac.control.condensing`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any, Literal, NamedTuple

import numpy as np
import quadprog
from numpy.typing import NDArray

from letac.errors import InputError

__all__ = ["INFINITY", "QPResult", "QPSolver", "QPStatus", "solve_box_qp"]

FloatArray = NDArray[np.float64]
QPStatus = Literal["optimal", "infeasible", "iteration_limit", "failed"]
SolverName = Literal["daqp", "quadprog"]

#: Bounds beyond this magnitude are "no bound" (DAQP's own infinity is 1e30).
INFINITY = 1e30

_DAQP_STATUS: dict[int, QPStatus] = {1: "optimal", 2: "optimal", -1: "infeasible", -4: "iteration_limit"}


class QPResult(NamedTuple):
    """Solution of one QP (a named tuple: immutable and cheap to create at a few microseconds per
    solve).

    ``x`` is the minimiser (NaN-filled when ``status`` is not ``"optimal"``); ``solver`` says which
    solver produced it (``"quadprog"`` after a DAQP failure); ``solve_us`` is the wall time of
    :meth:`QPSolver.solve` in microseconds; ``iterations`` the active-set iterations (DAQP) or -1.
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
        iter_limit: DAQP's iteration limit (None: DAQP's default).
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
        iter_limit: int | None = None,
        timer: Callable[[], int] = time.perf_counter_ns,
    ) -> None:
        import daqp  # the C solver; imported here so importing this module stays cheap

        h = np.ascontiguousarray(hessian, dtype=np.float64)
        n = h.shape[0]
        r = np.ascontiguousarray(rows, dtype=np.float64).reshape(-1, n)
        if h.shape != (n, n) or not np.all(np.isfinite(h)) or not np.all(np.isfinite(r)):
            raise InputError(f"QPSolver needs a finite square hessian and rows with {n} columns")
        norms = np.linalg.norm(r, axis=1)
        if np.any(norms == 0.0):
            raise InputError("QPSolver: a constraint row is all zeros; drop it before building the solver")
        self.n_vars = n
        self.n_rows = r.shape[0]
        self.simple_bounds = simple_bounds
        self._n_simple = n if simple_bounds else 0
        #: The factor each general row (and its bounds) is multiplied by (1 / row norm, or 1).
        self.row_scale: FloatArray = 1.0 / norms if scale_rows else np.ones_like(norms)
        self._rows_scaled = np.ascontiguousarray(r * self.row_scale[:, None])
        self._hessian = h
        self._warm_start = warm_start
        self._fallback = fallback
        self._timer = timer
        self._daqp = daqp
        self._settings: dict[str, float] = {"primal_tol": primal_tol}
        if iter_limit is not None:
            self._settings["iter_limit"] = int(iter_limit)
        # solver-side data: the linear term, and the bounds (simple bounds first, then scaled rows)
        self._linear = np.zeros(n)
        self._lower = np.full(self._n_simple + self.n_rows, -INFINITY)
        self._upper = np.full(self._n_simple + self.n_rows, INFINITY)
        # quadprog form: C^T x >= b with C = [I, -I, R_s^T, -R_s^T] (simple parts only if used).
        blocks = ([np.eye(n), -np.eye(n)] if simple_bounds else []) + [
            self._rows_scaled.T,
            -self._rows_scaled.T,
        ]
        self._qp_constraints = np.ascontiguousarray(np.hstack(blocks))
        self._model: Any = self._new_model()
        self.last_status: QPStatus = "optimal"

    def _new_model(self) -> Any:
        """A daqp.Model set up on neutral data (g = 0, no bounds), so a tick with inconsistent
        bounds cannot make the setup itself fail; every solve then loads its data with ``update``."""
        model = self._daqp.Model()
        exitflag, _ = model.setup(
            self._hessian,
            np.zeros(self.n_vars),
            self._rows_scaled,
            np.full(self._upper.size, INFINITY),
            np.full(self._lower.size, -INFINITY),
        )
        if exitflag < 0:
            raise InputError(
                f"DAQP refused the QP (setup exit flag {exitflag}); check that H is positive definite"
            )
        model.settings = self._settings
        return model

    def reset(self) -> None:
        """Forget the working set (the next solve is a cold start, as after construction)."""
        self._model = self._new_model()

    def solve(
        self,
        linear: FloatArray,
        row_lower: FloatArray,
        row_upper: FloatArray,
        var_lower: FloatArray | None = None,
        var_upper: FloatArray | None = None,
    ) -> QPResult:
        """Solve with linear term ``linear`` (n,) and bounds (unscaled; +-inf or |b| >= 1e30: none):
        DAQP's warm-started update + solve, the quadprog fallback on failure."""
        start = self._timer()
        self._load(linear, row_lower, row_upper, var_lower, var_upper)
        if not self._warm_start:
            self._model = self._new_model()
        # update refuses inconsistent bounds (lower > upper) with a negative flag and keeps the
        # previous data: that tick has failed (solving on would answer the previous tick's QP).
        # daqp's wrapper cannot take empty bound arrays: the linear term alone then.
        if self._lower.size:
            exitflag = self._model.update(f=self._linear, bupper=self._upper, blower=self._lower)
        else:
            exitflag = self._model.update(f=self._linear)
        if exitflag >= 0:
            x, objective, exitflag, info = self._model.solve()
            if exitflag in (1, 2):  # optimal (2: soft optimal); x is finite then
                self.last_status = "optimal"
                elapsed_us = (self._timer() - start) * 1e-3
                return QPResult(x, "optimal", "daqp", elapsed_us, int(info["iterations"]), float(objective))
        status = _DAQP_STATUS.get(int(exitflag), "failed")
        self.reset()  # DAQP failed: cold-start it next time and try quadprog now
        if self._fallback:
            result = self._solve_quadprog()
            if result is not None:
                self.last_status = "optimal"
                elapsed_us = (self._timer() - start) * 1e-3
                return QPResult(result[0], "optimal", "quadprog", elapsed_us, -1, result[1])
        self.last_status = status if status != "optimal" else "failed"
        elapsed_us = (self._timer() - start) * 1e-3
        return QPResult(np.full(self.n_vars, np.nan), self.last_status, "daqp", elapsed_us, -1, np.nan)

    def _load(
        self,
        linear: FloatArray,
        row_lower: FloatArray,
        row_upper: FloatArray,
        var_lower: FloatArray | None,
        var_upper: FloatArray | None,
    ) -> None:
        """Write one solve's data into the solver-side arrays (simple bounds, then scaled rows)."""
        n_s = self._n_simple
        if n_s:
            if var_lower is None or var_upper is None:
                raise InputError("QPSolver was built with simple_bounds=True; pass var_lower and var_upper")
            self._lower[:n_s] = var_lower
            self._upper[:n_s] = var_upper
        np.multiply(row_lower, self.row_scale, out=self._lower[n_s:])
        np.multiply(row_upper, self.row_scale, out=self._upper[n_s:])
        self._linear[:] = linear

    def _solve_quadprog(self) -> tuple[FloatArray, float] | None:
        """quadprog on the data last loaded (None: infeasible)."""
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
    """One-off solve of min 1/2 x^T H x + g^T x s.t. row/variable bounds (see :class:`QPSolver`);
    ``solver="quadprog"`` solves the same (scaled) problem with quadprog alone (the cross-check)."""
    qp = QPSolver(hessian, rows, simple_bounds=var_lower is not None or var_upper is not None)
    n = qp.n_vars
    v_lo = None if not qp.simple_bounds else (np.full(n, -np.inf) if var_lower is None else var_lower)
    v_hi = None if not qp.simple_bounds else (np.full(n, np.inf) if var_upper is None else var_upper)
    if solver == "daqp":
        return qp.solve(linear, row_lower, row_upper, v_lo, v_hi)
    start = time.perf_counter_ns()
    qp._load(linear, row_lower, row_upper, v_lo, v_hi)
    result = qp._solve_quadprog()
    elapsed_us = (time.perf_counter_ns() - start) * 1e-3
    if result is None:
        return QPResult(np.full(n, np.nan), "infeasible", "quadprog", elapsed_us, -1, np.nan)
    return QPResult(result[0], "optimal", "quadprog", elapsed_us, -1, result[1])
