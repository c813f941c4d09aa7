"""The LeTac-MPC problem, written once (numpy): training layer (paper eq. 3-4) and deployed QP (eq. 8-9).

Both the differentiable torch layer (:mod:`letac.learning.mpc_layer`) and the real-time controller
(:class:`DeployedLeTacMPC`) take their Hessian and linear term from the functions here; parity tests
tie them together (DESIGN.md rule 2).

Symbol table (paper -> code -> unit)
------------------------------------
=====================  ===========================  ==============================================
paper                  code                         unit / meaning
=====================  ===========================  ==============================================
M                      ``embedding_dim``            size of the tactile embedding f
N                      ``horizon``                  prediction steps
Delta t                ``dt_s``                     s (1/25 s)
p_n, v_n, a_n          ``width_mm``, ``speed_mm_s``,  mm, mm/s, mm/s^2 (closing: v < 0)
                       ``accels_mm_s2``
f_n                    ``f``                        embedding (unitless), shape (M,) or (B, M)
A_f                    ``a_f``                      embedding per mm of travel, shape (M,)
L_f                    ``l_f``                      lower-triangular (M, M); Q_f = L_f L_f^T + eps I
epsilon                ``eps``                      1e-4
Q_v, Q_a, P            ``q_v``, ``q_a``,            weights on v^2, a^2; terminal factor
                       ``p_terminal``
alpha                  ``alpha``                    A_f^T Q_f A_f (scalar, shared by the batch)
beta                   ``beta``                     A_f^T Q_f f_n (per sample)
gamma                  ``gamma``                    f_n^T Q_f f_n (constant; does not move a*)
K_v, K_a, K_d          ``k_v``, ``k_a``, ``k_d``    deployed gains; K_d in (mm/s) per px
d_n                    ``marker_signal``            px, length of the summed marker displacement
H, g                   ``hessian``, ``linear``      QP 1/2 a^T H a + g^T a (a: accelerations)
=====================  ===========================  ==============================================

Structure used (why this is cheap and exact)
--------------------------------------------
With the gripper model [p; v]_{k+1} = A_g [p; v]_k + B_g a_k and f_{k+1} = f_k + A_f v_k, every
predicted embedding is f_k = f_n + A_f s_k with s_k = v_n + ... + v_{k-1} (mm/s; dt s_k is the travel
in mm since step n). For k = 1..N (steps relative to n)::

    v_k = v_n + (S_v a)_k          S_v[k-1, i] = dt          for i <= k-1
    s_k = k v_n + (S_s a)_k        S_s[k-1, i] = dt (k-1-i)  for i <  k-1
    p_k = p_n + k dt v_n + (T a)_k T = dt S_s + dt^2/2 tril(1)

and f_k^T Q_f f_k = gamma + 2 beta s_k + alpha s_k^2. With stage weights w = (1, ..., 1, P) the
layer cost (the k = n terms are constants) is

    J(a) = sum_k w_k (alpha s_k^2 + 2 beta s_k + Q_v (v_k - v_ref)^2) + Q_a |a|^2
         = 1/2 a^T H a + g^T a + const,
    H = 2 (Q_a I + alpha S_s^T W S_s + Q_v S_v^T W S_v)                    (N x N, one per batch)
    g = 2 (beta S_s^T w + v_n alpha S_s^T (w*k) + Q_v (v_n - v_ref) S_v^T w) (per sample)

with v_ref = 0 in training and v_ref = K_d d_n in the deployed controller (d held constant over the
horizon: the model has no prediction of d). H >= 2 Q_a I > 0 for any A_f, L_f (paper Theorem 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from letac.config import require
from letac.errors import InputError

__all__ = [
    "HorizonMaps",
    "LayerMPCConfig",
    "embedding_scalars",
    "embedding_weight_matrix",
    "equilibrated_cholesky_solve",
    "horizon_maps",
    "layer_hessian",
    "layer_linear_term",
    "solve_layer",
    "trajectory_from_accels",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class LayerMPCConfig:
    """Fixed (not learned) parameters of the differentiable MPC layer (paper Sec. III-B/C).

    ``embedding_dim`` M and ``horizon`` N; ``dt_s`` the step (s); ``q_v`` (per (mm/s)^2), ``q_a``
    (per (mm/s^2)^2) and the terminal factor ``p_terminal`` must be positive (Theorem 1);
    ``eps`` is added to Q_f's diagonal to keep it positive definite. Defaults: authors' code.
    """

    embedding_dim: int = 20
    horizon: int = 15
    dt_s: float = 1.0 / 25.0
    q_v: float = 200.0
    q_a: float = 1.0
    p_terminal: float = 5.0
    eps: float = 1e-4

    def __post_init__(self) -> None:
        require(self.embedding_dim >= 1, f"embedding_dim must be >= 1, got {self.embedding_dim}")
        require(self.horizon >= 1, f"horizon must be >= 1, got {self.horizon}")
        require(math.isfinite(self.dt_s) and self.dt_s > 0, f"dt_s must be > 0, got {self.dt_s}")
        for name in ("q_v", "q_a", "p_terminal"):
            value = getattr(self, name)
            require(
                math.isfinite(value) and value > 0,
                f"{name} must be > 0 (Theorem 1 needs it for an SPD Hessian), got {value}",
            )
        require(math.isfinite(self.eps) and self.eps >= 0, f"eps must be >= 0, got {self.eps}")


@dataclass(frozen=True, eq=False)
class HorizonMaps:
    """Linear maps from the acceleration sequence a (N,) to the predicted states k = 1..N.

    ``speed_map`` S_v, ``travel_map`` S_s (sum of past speeds, see module docstring) and
    ``width_map`` T are (N, N); ``steps`` is k = 1..N; ``stage_weights`` w = (1, ..., 1, P).
    The ``*_gram`` and ``*_weighted`` arrays are the pieces H and g are built from.
    """

    horizon: int
    dt_s: float
    p_terminal: float
    steps: FloatArray
    stage_weights: FloatArray
    speed_map: FloatArray
    travel_map: FloatArray
    width_map: FloatArray
    travel_gram: FloatArray  # S_s^T W S_s
    speed_gram: FloatArray  # S_v^T W S_v
    travel_weighted: FloatArray  # S_s^T w
    travel_step_weighted: FloatArray  # S_s^T (w * k)
    speed_weighted: FloatArray  # S_v^T w


def horizon_maps(horizon: int, dt_s: float, p_terminal: float) -> HorizonMaps:
    """Build the (read-only) prediction maps of the gripper + embedding model for one horizon."""
    n = int(horizon)
    if n < 1 or not (dt_s > 0) or not (p_terminal > 0):
        raise InputError(
            f"horizon_maps needs horizon >= 1, dt_s > 0, p_terminal > 0; got {n}, {dt_s}, {p_terminal}"
        )
    row = np.arange(n)[:, None]
    col = np.arange(n)[None, :]
    speed_map = np.where(col <= row, dt_s, 0.0)
    travel_map = np.where(col < row, dt_s * (row - col), 0.0).astype(np.float64)
    width_map = dt_s * travel_map + np.where(col <= row, 0.5 * dt_s * dt_s, 0.0)
    steps = np.arange(1, n + 1, dtype=np.float64)
    weights = np.ones(n)
    weights[-1] = p_terminal
    arrays = {
        "steps": steps,
        "stage_weights": weights,
        "speed_map": speed_map,
        "travel_map": travel_map,
        "width_map": width_map,
        "travel_gram": travel_map.T @ (weights[:, None] * travel_map),
        "speed_gram": speed_map.T @ (weights[:, None] * speed_map),
        "travel_weighted": travel_map.T @ weights,
        "travel_step_weighted": travel_map.T @ (weights * steps),
        "speed_weighted": speed_map.T @ weights,
    }
    for value in arrays.values():
        value.setflags(write=False)
    return HorizonMaps(horizon=n, dt_s=float(dt_s), p_terminal=float(p_terminal), **arrays)


def embedding_weight_matrix(l_f: FloatArray, eps: float) -> FloatArray:
    """Q_f = L_f L_f^T + eps I, using only the lower triangle of ``l_f`` (M, M)."""
    lower = np.tril(np.asarray(l_f, dtype=np.float64))
    return lower @ lower.T + eps * np.eye(lower.shape[0])


def embedding_scalars(
    a_f: FloatArray, l_f: FloatArray, f: FloatArray, eps: float
) -> tuple[float, FloatArray, FloatArray]:
    """alpha = A_f^T Q_f A_f, beta = A_f^T Q_f f, gamma = f^T Q_f f for f of shape (M,) or (B, M).

    beta and gamma have shape () or (B,) like the leading axes of ``f``.
    """
    a_vec = np.asarray(a_f, dtype=np.float64)
    q_f = embedding_weight_matrix(l_f, eps)
    f_arr = np.asarray(f, dtype=np.float64)
    if a_vec.ndim != 1 or q_f.shape != (a_vec.size, a_vec.size) or f_arr.shape[-1] != a_vec.size:
        raise InputError(f"shapes do not match: a_f {a_vec.shape}, l_f {np.shape(l_f)}, f {f_arr.shape}")
    qa = q_f @ a_vec
    alpha = float(a_vec @ qa)
    beta = f_arr @ qa
    gamma = np.einsum("...i,ij,...j->...", f_arr, q_f, f_arr)
    return alpha, beta, gamma


def layer_hessian(alpha: float, q_v: float, q_a: float, maps: HorizonMaps) -> FloatArray:
    """H = 2 (Q_a I + alpha S_s^T W S_s + Q_v S_v^T W S_v), the (N, N) Hessian in accelerations."""
    return 2.0 * (q_a * np.eye(maps.horizon) + alpha * maps.travel_gram + q_v * maps.speed_gram)


def layer_linear_term(
    alpha: float,
    beta: FloatArray | float,
    speed_mm_s: FloatArray | float,
    q_v: float,
    maps: HorizonMaps,
    speed_ref_mm_s: FloatArray | float = 0.0,
) -> FloatArray:
    """g = 2 (beta S_s^T w + v_n alpha S_s^T (w k) + Q_v (v_n - v_ref) S_v^T w), shape (..., N).

    ``beta``, ``speed_mm_s`` and ``speed_ref_mm_s`` broadcast (scalars or (B,)); v_ref = 0 in
    training, K_d d_n in the deployed controller.
    """
    b = np.asarray(beta, dtype=np.float64)[..., None]
    v = np.asarray(speed_mm_s, dtype=np.float64)[..., None]
    v_ref = np.asarray(speed_ref_mm_s, dtype=np.float64)[..., None]
    return 2.0 * (
        b * maps.travel_weighted
        + v * (alpha * maps.travel_step_weighted)
        + q_v * (v - v_ref) * maps.speed_weighted
    )


def trajectory_from_accels(
    maps: HorizonMaps, width_mm: FloatArray | float, speed_mm_s: FloatArray | float, accels_mm_s2: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Predicted widths p_{1..N} (mm) and speeds v_{1..N} (mm/s) from accelerations (..., N)."""
    p = np.asarray(width_mm, dtype=np.float64)[..., None]
    v = np.asarray(speed_mm_s, dtype=np.float64)[..., None]
    a = np.asarray(accels_mm_s2, dtype=np.float64)
    widths = p + (maps.dt_s * maps.steps) * v + a @ maps.width_map.T
    speeds = v + a @ maps.speed_map.T
    return widths, speeds


def equilibrated_cholesky_solve(hessian: FloatArray, rhs: FloatArray) -> FloatArray:
    """Solve H x = rhs (rhs (N,) or (N, K)) by Cholesky of D H D, D = diag(H)^-1/2 (Jacobi scaling).

    Why: for huge alpha (or Q_v) H is a huge, near rank-(N-1) term plus 2 Q_a I; the plain
    Cholesky loses the small part to rounding (cond(H) ~ alpha / Q_a), while the scaled matrix has a
    condition number set by the horizon alone (S_s^T W S_s is block-diagonal with a zero last
    row/column), so the solve stays accurate from tiny to huge parameter scales.
    """
    scale = 1.0 / np.sqrt(np.diag(hessian))
    factor = scipy.linalg.cho_factor(hessian * scale[:, None] * scale[None, :], lower=True)
    col = scale if np.ndim(rhs) == 1 else scale[:, None]
    return np.asarray(col * scipy.linalg.cho_solve(factor, col * rhs))


def solve_layer(
    config: LayerMPCConfig,
    a_f: FloatArray,
    l_f: FloatArray,
    f: FloatArray,
    width_mm: FloatArray | float,
    speed_mm_s: FloatArray | float,
) -> FloatArray:
    """Reference numpy solve of the unconstrained layer problem: predicted widths p*_{1..N} (mm).

    ``f`` is (M,) or (B, M); widths come back as (N,) or (B, N). One Cholesky factorisation of the
    shared Hessian, one solve for all samples.
    """
    maps = horizon_maps(config.horizon, config.dt_s, config.p_terminal)
    alpha, beta, _ = embedding_scalars(a_f, l_f, f, config.eps)
    hessian = layer_hessian(alpha, config.q_v, config.q_a, maps)
    linear = layer_linear_term(alpha, beta, speed_mm_s, config.q_v, maps)
    accels = -equilibrated_cholesky_solve(hessian, linear.reshape(-1, maps.horizon).T).T.reshape(linear.shape)
    widths, _ = trajectory_from_accels(maps, width_mm, speed_mm_s, accels)
    return widths
