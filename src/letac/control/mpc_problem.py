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
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from letac.config import require
from letac.errors import InputError

__all__ = [
    "DeployedLeTacMPC",
    "DeployedMPCConfig",
    "HorizonMaps",
    "LayerMPCConfig",
    "MPCSolution",
    "embedding_scalars",
    "embedding_weight_matrix",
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
    factor = scipy.linalg.cho_factor(hessian, lower=True)
    accels = -scipy.linalg.cho_solve(factor, linear.reshape(-1, maps.horizon).T).T.reshape(linear.shape)
    widths, _ = trajectory_from_accels(maps, width_mm, speed_mm_s, accels)
    return widths


@dataclass(frozen=True)
class DeployedMPCConfig:
    """Gains and box limits of the deployed controller (paper eq. 8-9, Sec. III-E).

    ``k_v``, ``k_a`` multiply Q_v and Q_a (paper: 100 and 2). ``k_d`` (mm/s per px) sets the speed
    the velocity term tracks, v_ref = K_d d: the paper gives no value. Closing is v < 0 and the
    gripper must tighten as the marker signal d (px, typically 0-200) grows, so K_d <= 0; the default
    -0.01 asks for -2 mm/s (a slow squeeze) at d = 200 px, well inside the 15 mm/s limit, so the
    learned embedding term still decides where the grasp settles. Limits: widths in
    [width_min_mm, width_max_mm], speeds within +-speed_max_mm_s, accelerations within
    +-accel_max_mm_s2, on every step of the horizon (45 two-sided rows for N = 15).
    ``scale_rows`` and ``warm_start`` are the QP options (see :mod:`letac.control.qp`).
    """

    k_v: float = 100.0
    k_a: float = 2.0
    k_d: float = -0.01
    width_min_mm: float = 0.0
    width_max_mm: float = 70.0
    speed_max_mm_s: float = 15.0
    accel_max_mm_s2: float = 100.0
    scale_rows: bool = True
    warm_start: bool = True

    def __post_init__(self) -> None:
        require(math.isfinite(self.k_v) and self.k_v > 0, f"k_v must be > 0, got {self.k_v}")
        require(math.isfinite(self.k_a) and self.k_a > 0, f"k_a must be > 0, got {self.k_a}")
        require(
            math.isfinite(self.k_d) and self.k_d <= 0,
            f"k_d must be <= 0 (closing is v < 0; a larger marker signal must tighten), got {self.k_d}",
        )
        require(
            math.isfinite(self.width_min_mm)
            and math.isfinite(self.width_max_mm)
            and self.width_min_mm < self.width_max_mm,
            f"need width_min_mm < width_max_mm, got {self.width_min_mm}, {self.width_max_mm}",
        )
        require(
            math.isfinite(self.speed_max_mm_s) and self.speed_max_mm_s > 0,
            f"speed_max_mm_s must be > 0, got {self.speed_max_mm_s}",
        )
        require(
            math.isfinite(self.accel_max_mm_s2) and self.accel_max_mm_s2 > 0,
            f"accel_max_mm_s2 must be > 0, got {self.accel_max_mm_s2}",
        )


class MPCSolution(NamedTuple):
    """One solve of the deployed MPC: the planned trajectory for steps n+1..n+N (a named tuple:
    immutable, cheap to create at 25 Hz x microseconds).

    ``widths_mm``, ``speeds_mm_s``, ``accels_mm_s2`` have shape (N,) (accels are a_n..a_{n+N-1}).
    ``status`` is the QP status (``"optimal"`` or a failure, then the arrays hold a braking
    fallback that keeps the current width as far as the limits allow); ``solve_us`` is the whole
    :meth:`DeployedLeTacMPC.solve` call, ``qp_us`` the solver call alone (microseconds);
    ``iterations`` DAQP's active-set iterations (-1 for quadprog); ``solver`` which solver answered;
    ``relaxed`` True when the state started outside what the limits can reach, and the width/speed
    bounds were loosened to the nearest reachable values so the QP stays feasible.
    """

    widths_mm: FloatArray
    speeds_mm_s: FloatArray
    accels_mm_s2: FloatArray
    status: str
    solve_us: float
    iterations: int
    qp_us: float = 0.0
    solver: str = "daqp"
    relaxed: bool = False


class DeployedLeTacMPC:
    """The constrained real-time LeTac MPC (paper eq. 8-9): same model, K_v Q_v, K_a Q_a, speed term
    tracking K_d d, box limits on p, v, a over the horizon; DAQP with warm start and row scaling.

    H is fixed by the learned A_f, L_f (through alpha) and is factorised once; each tick only builds
    the linear term (from beta = A_f^T Q_f f_n, v_n, d_n) and the bounds (from p_n, v_n) in
    preallocated arrays. The marker signal d is held constant over the horizon.
    """

    def __init__(
        self,
        layer: LayerMPCConfig,
        deployed: DeployedMPCConfig,
        a_f: FloatArray,
        l_f: FloatArray,
        *,
        timer: Callable[[], int] = time.perf_counter_ns,
    ) -> None:
        from letac.control.qp import QPSolver

        m, n = layer.embedding_dim, layer.horizon
        a_vec = np.asarray(a_f, dtype=np.float64).reshape(-1)
        l_mat = np.asarray(l_f, dtype=np.float64)
        if a_vec.shape != (m,) or l_mat.shape != (m, m):
            raise InputError(f"a_f must be ({m},) and l_f ({m}, {m}); got {a_vec.shape} and {l_mat.shape}")
        if not (np.all(np.isfinite(a_vec)) and np.all(np.isfinite(l_mat))):
            raise InputError("a_f and l_f must be finite; the checkpoint is corrupt, retrain or re-export it")
        self.layer_config = layer
        self.config = deployed
        self.a_f = a_vec.copy()
        self.l_f = np.tril(l_mat)
        self.maps = horizon_maps(n, layer.dt_s, layer.p_terminal)
        self.q_v = deployed.k_v * layer.q_v
        self.q_a = deployed.k_a * layer.q_a
        q_f = embedding_weight_matrix(l_mat, layer.eps)
        self._qf_af = q_f @ a_vec  # beta = f . (Q_f A_f)
        self.alpha = float(a_vec @ self._qf_af)
        self.hessian = layer_hessian(self.alpha, self.q_v, self.q_a, self.maps)
        maps = self.maps
        # g = [beta, v_n, v_n - K_d d] @ coef, the three columns of layer_linear_term.
        self._linear_coef = 2.0 * np.stack(
            [maps.travel_weighted, self.alpha * maps.travel_step_weighted, self.q_v * maps.speed_weighted]
        )
        self.rows = np.vstack([maps.speed_map, maps.width_map])  # v_{1..N}, p_{1..N}
        self.qp = QPSolver(
            self.hessian,
            self.rows,
            simple_bounds=True,
            scale_rows=deployed.scale_rows,
            warm_start=deployed.warm_start,
        )
        v_max, p_lo, p_hi = deployed.speed_max_mm_s, deployed.width_min_mm, deployed.width_max_mm
        self._row_lower_base = np.concatenate([np.full(n, -v_max), np.full(n, p_lo)])
        self._row_upper_base = np.concatenate([np.full(n, v_max), np.full(n, p_hi)])
        # bound shift = v_n * shift_v + p_n * shift_p  (rows minus what the free response adds)
        self._shift_v = np.concatenate([np.ones(n), maps.dt_s * maps.steps])
        self._shift_p = np.concatenate([np.zeros(n), np.ones(n)])
        self._accel_lower = np.full(n, -deployed.accel_max_mm_s2)
        self._accel_upper = np.full(n, deployed.accel_max_mm_s2)
        self._reach = deployed.accel_max_mm_s2 * maps.dt_s * maps.steps  # |v_k - v_n| reachable
        self._row_lower = np.empty(2 * n)
        self._row_upper = np.empty(2 * n)
        self._shift = np.empty(2 * n)
        self._timer = timer
        self._free_widths = np.stack([np.ones(n), maps.dt_s * maps.steps])  # [p_n, v_n] -> p_k free

    def reset(self) -> None:
        """Cold-start the solver (forget the working set): a new episode plans as a fresh controller."""
        self.qp.reset()

    def linear_term(self, f: FloatArray, speed_mm_s: float, marker_signal: float) -> FloatArray:
        """g (N,) of the deployed QP (same formula as :func:`layer_linear_term` with v_ref = K_d d)."""
        beta = float(np.dot(f, self._qf_af))
        return np.asarray(
            np.array([beta, speed_mm_s, speed_mm_s - self.config.k_d * marker_signal]) @ self._linear_coef
        )

    def bounds(self, width_mm: float, speed_mm_s: float) -> tuple[FloatArray, FloatArray, bool]:
        """Row bounds (2N,) on [S_v a; T a] for the state (p_n, v_n), and whether they were relaxed.

        The limits hold from step n+1 on. A state they cannot contain (wider than the width limit,
        faster than the speed limit, or too fast to stop before a width limit) gets each bound moved
        out to the nearest value the extreme braking trajectory reaches, so the QP stays feasible and
        the plan returns inside the limits as fast as the acceleration limit allows.
        """
        cfg = self.config
        np.multiply(self._shift_v, speed_mm_s, out=self._shift)
        self._shift += width_mm * self._shift_p
        relaxed = not self._state_is_safe(width_mm, speed_mm_s)
        if not relaxed:
            np.subtract(self._row_lower_base, self._shift, out=self._row_lower)
            np.subtract(self._row_upper_base, self._shift, out=self._row_upper)
            return self._row_lower, self._row_upper, False
        n, dt = self.maps.horizon, self.maps.dt_s
        v_max = cfg.speed_max_mm_s
        margin = 1e-7  # loosen relaxed bounds a hair beyond the witness trajectory (never the limits)
        v_lo = np.minimum(-v_max, speed_mm_s + self._reach - margin)  # reachable lower speed bound
        v_hi = np.maximum(v_max, speed_mm_s - self._reach + margin)
        v_close = np.maximum(speed_mm_s - self._reach, v_lo)  # fastest closing within the bounds
        v_open = np.minimum(speed_mm_s + self._reach, v_hi)
        p_close = width_mm + dt * np.cumsum(0.5 * (np.concatenate([[speed_mm_s], v_close[:-1]]) + v_close))
        p_open = width_mm + dt * np.cumsum(0.5 * (np.concatenate([[speed_mm_s], v_open[:-1]]) + v_open))
        self._row_lower[:n] = v_lo
        self._row_upper[:n] = v_hi
        self._row_lower[n:] = np.minimum(cfg.width_min_mm, p_open - margin)
        self._row_upper[n:] = np.maximum(cfg.width_max_mm, p_close + margin)
        self._row_lower -= self._shift
        self._row_upper -= self._shift
        return self._row_lower, self._row_upper, True

    def _state_is_safe(self, width_mm: float, speed_mm_s: float) -> bool:
        """Sufficient test that the unrelaxed limits are feasible: speed inside its limit and
        braking at full deceleration stops inside the width limits (v^2 / 2a plus one step)."""
        cfg = self.config
        if not (-cfg.speed_max_mm_s <= speed_mm_s <= cfg.speed_max_mm_s):
            return False
        stop_mm = speed_mm_s * speed_mm_s / (2.0 * cfg.accel_max_mm_s2) + self.maps.dt_s * abs(speed_mm_s)
        if speed_mm_s >= 0.0:
            return cfg.width_min_mm <= width_mm and width_mm + stop_mm <= cfg.width_max_mm
        return width_mm <= cfg.width_max_mm and width_mm - stop_mm >= cfg.width_min_mm

    def solve(self, f: FloatArray, width_mm: float, speed_mm_s: float, marker_signal: float) -> MPCSolution:
        """Plan from embedding f (M,), width p_n (mm), speed v_n (mm/s) and marker signal d_n (px).

        Raises InputError on non-finite inputs (the control loop's watchdog holds the last safe
        width then). A QP failure is reported in ``status`` with a braking fallback plan.
        """
        start = self._timer()
        beta = float(np.dot(f, self._qf_af))
        p_n, v_n, d_n = float(width_mm), float(speed_mm_s), float(marker_signal)
        if not (math.isfinite(beta) and math.isfinite(p_n) and math.isfinite(v_n) and math.isfinite(d_n)):
            raise InputError(
                "DeployedLeTacMPC.solve got a non-finite embedding, width, speed or marker signal"
            )
        linear = self.linear_term(f, v_n, d_n)
        row_lower, row_upper, relaxed = self.bounds(p_n, v_n)
        result = self.qp.solve(linear, row_lower, row_upper, self._accel_lower, self._accel_upper)
        accels = result.x
        status = result.status
        if status != "optimal":
            accels = self._braking_accels(v_n)
        widths = np.array([p_n, v_n]) @ self._free_widths + self.maps.width_map @ accels
        speeds = v_n + self.maps.speed_map @ accels
        elapsed_us = (self._timer() - start) * 1e-3
        return MPCSolution(
            widths,
            speeds,
            accels,
            status,
            elapsed_us,
            result.iterations,
            result.solve_us,
            result.solver,
            relaxed,
        )

    def _braking_accels(self, speed_mm_s: float) -> FloatArray:
        """Accelerations that bring the speed to zero as fast as the limit allows (fallback plan)."""
        a_max, dt = self.config.accel_max_mm_s2, self.maps.dt_s
        accels = np.zeros(self.maps.horizon)
        v = speed_mm_s
        for k in range(self.maps.horizon):
            accels[k] = float(np.clip(-v / dt, -a_max, a_max))
            v += dt * accels[k]
        return accels
