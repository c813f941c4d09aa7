"""Model-based MPC baseline on contact area and marker signal (paper Sec. IV-B, Tables II and III).

Symbols (paper -> code -> unit):
    c_n            contact_area_px      px       contact area (thresholded mask)
    d_n            marker_signal_px     px       length of the summed marker displacements
    p_n, v_n, a_n  width, speed, accel  mm, mm/s, mm/s^2   (v < 0 closes)
    K_c            k_c_px_per_mm        px/mm    c_{n+1} = c_n - K_c v_n dt
    c_ref          c_ref_px             px
    Q_c, Q_d       q_c, q_d             1/px^2, 1
    Q_v, Q_a       q_v, q_a             s^2/mm^2, s^4/mm^2
    P              p_terminal           1        terminal-cost factor
    N              horizon              steps
    dt             dt_s                 s

State x = [c, p, v], x_{n+1} = A x_n + B a_n with A = [[1, 0, -K_c dt], [0, 1, dt], [0, 0, 1]],
B = [0, dt^2/2, dt]. Output y = [c, -d, v], e = y - [c_ref, 0, 0], stage cost e^T Q e + Q_a a^2 with
Q = [[Q_c, Q_d Q_c, 0], [Q_d Q_c, Q_d^2 Q_c, 0], [0, 0, Q_v]]; expanding, e^T Q e equals
Q_c (c - c_ref - Q_d d)^2 + Q_v v^2, which is what is condensed here (d is measured now and held
constant over the horizon; the k = n term is constant and dropped). Box limits on p_k, v_k (k = 1..N)
and a_k. The QP in a = [a_n .. a_{n+N-1}] is solved by DAQP (warm-started from the last active set;
rows scaled to unit norm), with quadprog as the fallback.

Table II values: c_ref = 900, Q_d = 2, P = 5, Q_c = 36, N = 10, K_c = 36000, Q_v = Q_a = 1, dt = 1/60,
Table III limits: p in [0, 70] mm, v in [-15, 15] mm/s, a in [-100, 100] mm/s^2. The authors' code:
N = 15, Q_a = 2, c_ref = 1000, |a| <= 30, |v| <= 10 (preset ``authors-code``).
The command sent is p*_{n+1}; the planned v*_{n+1} becomes the next tick's v_n (the gripper's
speed reading is too coarse to close the loop on).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from letac.config import require
from letac.control.base import (
    ApproachConfig,
    ContactLatch,
    HoldingController,
    finite_or_none,
    usable_features,
    width_command,
)
from letac.errors import ConfigError, SolverError
from letac.types import GripperState, Observation, WidthCommand

__all__ = [
    "MODEL_MPC_PRESETS",
    "ModelMPCConfig",
    "ModelMPCController",
    "ModelMPCProblem",
    "ModelMPCSolution",
    "model_mpc_preset",
]


@dataclass(frozen=True)
class ModelMPCConfig:
    """Parameters of the model MPC baseline (defaults: the paper's Tables II and III)."""

    c_ref_px: float = 900.0
    q_d: float = 2.0
    p_terminal: float = 5.0
    q_c: float = 36.0
    horizon: int = 10
    k_c_px_per_mm: float = 36000.0
    q_v: float = 1.0
    q_a: float = 1.0
    dt_s: float = 1.0 / 60.0
    width_min_mm: float = 0.0
    width_max_mm: float = 70.0
    speed_max_mm_s: float = 15.0
    accel_max_mm_s2: float = 100.0
    approach: ApproachConfig = field(default_factory=ApproachConfig)

    def __post_init__(self) -> None:
        require(self.c_ref_px > 0.0, "model_mpc.c_ref_px must be > 0")
        require(self.q_d >= 0.0, "model_mpc.q_d must be >= 0")
        require(self.p_terminal > 0.0, "model_mpc.p_terminal must be > 0")
        require(self.q_c > 0.0 and self.q_v > 0.0 and self.q_a > 0.0, "model_mpc.q_c, q_v, q_a must be > 0")
        require(1 <= self.horizon <= 200, "model_mpc.horizon must be in 1..200 steps")
        require(self.k_c_px_per_mm > 0.0, "model_mpc.k_c_px_per_mm must be > 0")
        require(0.0 < self.dt_s <= 1.0, "model_mpc.dt_s must be in (0, 1] s")
        require(self.width_min_mm < self.width_max_mm, "model_mpc.width_min_mm must be below width_max_mm")
        require(self.speed_max_mm_s > 0.0, "model_mpc.speed_max_mm_s must be > 0")
        require(self.accel_max_mm_s2 > 0.0, "model_mpc.accel_max_mm_s2 must be > 0")


MODEL_MPC_PRESETS: dict[str, ModelMPCConfig] = {
    "paper": ModelMPCConfig(),
    "authors-code": ModelMPCConfig(
        horizon=15, q_a=2.0, c_ref_px=1000.0, accel_max_mm_s2=30.0, speed_max_mm_s=10.0
    ),
}


def model_mpc_preset(name: str) -> ModelMPCConfig:
    """A named parameter set: ``paper`` (Tables II, III) or ``authors-code``."""
    try:
        return MODEL_MPC_PRESETS[name]
    except KeyError:
        raise ConfigError(
            f"unknown model MPC preset {name!r}; choose one of {', '.join(MODEL_MPC_PRESETS)}"
        ) from None


@dataclass(frozen=True)
class ModelMPCSolution:
    """Optimal accelerations and the predicted trajectory (k = 1..N); ``solver`` names who solved."""

    accels_mm_s2: NDArray[np.float64]
    widths_mm: NDArray[np.float64]
    speeds_mm_s: NDArray[np.float64]
    contact_areas_px: NDArray[np.float64]
    solver: str
    solve_us: float


class ModelMPCProblem:
    """The condensed QP of the model MPC: 0.5 a^T H a + g^T a, lo <= G a <= hi, a_min <= a <= a_max.

    Everything that does not depend on the measurements (H, G and the free-response maps) is built
    once in ``__init__``; :meth:`qp` fills in g and the bounds for one state in O(N^2).
    """

    def __init__(self, config: ModelMPCConfig) -> None:
        self.config = config
        n, dt = config.horizon, config.dt_s
        k = np.arange(1, n + 1, dtype=np.float64)
        j = np.arange(n, dtype=np.float64)
        lower = (j[None, :] < k[:, None]).astype(np.float64)  # a_j influences x_k for j < k
        steps_after = np.maximum(k[:, None] - 1.0 - j[None, :], 0.0)
        self.gamma_v = dt * lower  # v_k = v0 + gamma_v a
        self.gamma_p = (0.5 * dt * dt + steps_after * dt * dt) * lower  # p_k = p0 + k dt v0 + gamma_p a
        # c_k = c0 - K_c dt sum_{i<k} v_i, v_i = v0 + dt sum_{j<i} a_j
        #     = c0 - K_c k dt v0 - K_c dt^2 sum_{j<k} (k - 1 - j) a_j
        self.gamma_c = -config.k_c_px_per_mm * steps_after * dt * dt * lower
        self.free_v = np.ones(n)  # times v0
        self.free_p_v = k * dt  # times v0
        self.free_c_v = -config.k_c_px_per_mm * k * dt  # times v0
        w = np.ones(n)
        w[-1] = config.p_terminal
        self.weight = w
        h = 2.0 * (
            config.q_c * (self.gamma_c.T * w) @ self.gamma_c
            + config.q_v * (self.gamma_v.T * w) @ self.gamma_v
            + config.q_a * np.eye(n)
        )
        self.cost_scale = float(np.max(np.diag(h)))
        self.hessian = 0.5 * (h + h.T) / self.cost_scale
        g_rows = np.vstack([self.gamma_v, self.gamma_p])
        self.row_scale = 1.0 / np.linalg.norm(g_rows, axis=1)
        self.rows = g_rows * self.row_scale[:, None]

    def qp(
        self, c0_px: float, d_px: float, width_mm: float, speed_mm_s: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """(g, upper, lower) for the state; bounds stacked as [a (N), v rows (N), p rows (N)].

        Position rows are dropped (made infinite) when the gripper starts outside the position box,
        which would otherwise make the QP infeasible (e.g. opened wider than 70 mm before contact).
        """
        cfg = self.config
        c_target = cfg.c_ref_px + cfg.q_d * d_px
        c_free = c0_px + self.free_c_v * speed_mm_s - c_target
        v_free = self.free_v * speed_mm_s
        p_free = width_mm + self.free_p_v * speed_mm_s
        w = self.weight
        g = 2.0 * (cfg.q_c * self.gamma_c.T @ (w * c_free) + cfg.q_v * self.gamma_v.T @ (w * v_free))
        g = g / self.cost_scale
        n = cfg.horizon
        a_hi = np.full(n, cfg.accel_max_mm_s2)
        v_hi = (cfg.speed_max_mm_s - v_free) * self.row_scale[:n]
        v_lo = (-cfg.speed_max_mm_s - v_free) * self.row_scale[:n]
        inside = cfg.width_min_mm <= width_mm <= cfg.width_max_mm
        if inside:
            p_hi = (cfg.width_max_mm - p_free) * self.row_scale[n:]
            p_lo = (cfg.width_min_mm - p_free) * self.row_scale[n:]
        else:
            p_hi = np.full(n, np.inf)
            p_lo = np.full(n, -np.inf)
        upper = np.concatenate([a_hi, v_hi, p_hi])
        lower = np.concatenate([-a_hi, v_lo, p_lo])
        return g, upper, lower

    def trajectory(
        self, accels: NDArray[np.float64], c0_px: float, width_mm: float, speed_mm_s: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Predicted (widths, speeds, contact areas) for k = 1..N."""
        widths = width_mm + self.free_p_v * speed_mm_s + self.gamma_p @ accels
        speeds = self.free_v * speed_mm_s + self.gamma_v @ accels
        areas = c0_px + self.free_c_v * speed_mm_s + self.gamma_c @ accels
        return widths, speeds, areas


class _DAQPWithFallback:
    """DAQP on the scaled QP, warm-started from the previous active set; quadprog if DAQP fails."""

    def __init__(self, hessian: NDArray[np.float64], rows: NDArray[np.float64]) -> None:
        self.hessian = np.ascontiguousarray(hessian)
        self.rows = np.ascontiguousarray(rows)
        self.n = hessian.shape[0]
        self.sense = np.zeros(self.n + rows.shape[0], dtype=np.int32)

    def reset(self) -> None:
        self.sense[:] = 0

    def solve(
        self, g: NDArray[np.float64], upper: NDArray[np.float64], lower: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], str]:
        import daqp

        finite_upper = np.where(np.isfinite(upper), upper, 1e30)
        finite_lower = np.where(np.isfinite(lower), lower, -1e30)
        x, _, flag, info = daqp.solve(self.hessian, g, self.rows, finite_upper, finite_lower, self.sense)
        if flag == 1 and np.all(np.isfinite(x)):
            lam = np.asarray(info["lam"])
            self.sense[:] = np.where(lam != 0.0, 1, 0).astype(np.int32)
            return np.asarray(x, dtype=np.float64), "daqp"
        self.sense[:] = 0
        return self._quadprog(g, finite_upper, finite_lower), "quadprog"

    def _quadprog(
        self, g: NDArray[np.float64], upper: NDArray[np.float64], lower: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        import quadprog

        n = self.n
        full = np.vstack([np.eye(n), self.rows])
        keep_hi = upper < 1e29
        keep_lo = lower > -1e29
        c_mat = np.vstack([-full[keep_hi], full[keep_lo]]).T
        b_vec = np.concatenate([-upper[keep_hi], lower[keep_lo]])
        try:
            x = quadprog.solve_qp(self.hessian, -g, c_mat, b_vec, 0)[0]
        except ValueError as exc:
            raise SolverError(f"model MPC QP infeasible ({exc}); check the box limits") from None
        return np.asarray(x, dtype=np.float64)


class ModelMPCController(HoldingController):
    """The paper's model MPC at 60 Hz: closing approach, then the QP each tick."""

    name = "mpc"

    def __init__(self, config: ModelMPCConfig | None = None) -> None:
        super().__init__()
        self.config = config or ModelMPCConfig()
        self.rate_hz = 1.0 / self.config.dt_s
        self.width_limits_mm = (self.config.width_min_mm, self.config.width_max_mm)
        self.speed_limit_mm_s = self.config.speed_max_mm_s + self.config.accel_max_mm_s2 * self.config.dt_s
        self.problem = ModelMPCProblem(self.config)
        self._solver = _DAQPWithFallback(self.problem.hessian, self.problem.rows)
        self._latch = ContactLatch(self.config.approach)
        self._planned_speed_mm_s = 0.0
        self.last_solution: ModelMPCSolution | None = None

    @property
    def in_contact(self) -> bool:
        """Whether contact has been detected (the MPC is switched on)."""
        return self._latch.in_contact

    def reset(self, gripper: GripperState, seed: int | None = None) -> None:
        """Start an episode: closing approach, cold solver."""
        super().reset(gripper, seed)
        self._latch.reset()
        self._solver.reset()
        self._planned_speed_mm_s = 0.0
        self.last_solution = None

    def solve(self, c0_px: float, d_px: float, width_mm: float, speed_mm_s: float) -> ModelMPCSolution:
        """Solve the QP for one state (exposed for tests and the benchmark)."""
        t0 = time.perf_counter()
        g, upper, lower = self.problem.qp(c0_px, d_px, width_mm, speed_mm_s)
        accels, solver = self._solver.solve(g, upper, lower)
        solve_us = (time.perf_counter() - t0) * 1e6
        widths, speeds, areas = self.problem.trajectory(accels, c0_px, width_mm, speed_mm_s)
        return ModelMPCSolution(accels, widths, speeds, areas, solver, solve_us)

    def _control(self, observation: Observation) -> WidthCommand | None:
        cfg = self.config
        width = finite_or_none(observation.gripper.width_mm)
        if width is None:
            return None
        if not self._latch.update(observation):
            self._planned_speed_mm_s = -cfg.approach.closing_speed_mm_s
            target = max(cfg.width_min_mm, width - cfg.approach.closing_speed_mm_s * cfg.dt_s)
            return width_command(target, cfg.approach.closing_speed_mm_s, self.min_speed_mm_s)
        cd = usable_features(observation.features)
        if cd is None:
            self._planned_speed_mm_s = 0.0
            return None
        v0 = min(max(self._planned_speed_mm_s, -cfg.speed_max_mm_s), cfg.speed_max_mm_s)
        solution = self.solve(cd[0], cd[1], width, v0)
        self.last_solution = solution
        target = min(max(float(solution.widths_mm[0]), cfg.width_min_mm), max(cfg.width_max_mm, width))
        self._planned_speed_mm_s = float(solution.speeds_mm_s[0])
        speed = abs(target - width) / cfg.dt_s
        return width_command(target, speed, self.min_speed_mm_s)
