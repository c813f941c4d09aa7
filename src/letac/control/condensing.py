"""Condensing a linear state-space MPC into the QP form of :class:`letac.control.qp.QPSolver`
(used by the model-based MPC baseline).

Symbol table: x_k state (nx,), u_k input (nu,), y_k = C x_k output (ny,), A, B, C model matrices
-> ``a``, ``b``, ``c``; Q_y output weight, R_u input weight, P terminal factor -> ``q_y``, ``r_u``,
``terminal_factor``; N horizon; U = [u_0; ...; u_{N-1}] the decision vector; X = Phi x_0 + Gamma U
the stacked prediction x_{1..N}.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from letac.control.qp import QPSolver
from letac.errors import InputError

__all__ = ["CondensedMPC", "condense_linear_mpc"]

FloatArray = NDArray[np.float64]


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
