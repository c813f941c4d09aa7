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
and a_k. The QP in a = [a_n .. a_{n+N-1}] is condensed and solved with letac.control.qp (DAQP,
warm-started, rows scaled to unit norm, quadprog as the fallback).

Table II values: c_ref = 900, Q_d = 2, P = 5, Q_c = 36, N = 10, K_c = 36000, Q_v = Q_a = 1, dt = 1/60,
Table III limits: p in [0, 70] mm, v in [-15, 15] mm/s, a in [-100, 100] mm/s^2. The authors' code:
N = 15, Q_a = 2, c_ref = 1000, |a| <= 30, |v| <= 10 (preset ``authors-code``).
The command sent is p*_{n+1}; the planned v*_{n+1} becomes the next tick's v_n (the gripper's
speed reading is too coarse to close the loop on).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from letac.config import require
from letac.control.base import (
    ApproachConfig,
    ContactLatch,
    HoldingController,
    ReachGoal,
    finite_or_none,
    planned_trajectory,
    usable_features,
    width_command,
)
from letac.errors import ConfigError, SolverError
from letac.types import GripperState, Observation, PlannedTrajectory, WidthCommand

if TYPE_CHECKING:
    from letac.control.qp import QPSolver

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
    qp_us: float = float("nan")


class ModelMPCProblem:
    """The condensed QP of the model MPC over a = [a_n .. a_{n+N-1}], built once with
    :func:`letac.control.qp.condense_linear_mpc` (output y = [c, v], Q_y = diag(Q_c, Q_v), reference
    [c_ref + Q_d d, 0]; state rows on p and v for k = 1..N) and solved by a warm-started
    :class:`letac.control.qp.QPSolver` (DAQP, rows scaled, quadprog fallback).

    The cost is divided by its largest Hessian diagonal (~1e6 with Table II's values) before it
    reaches the solver: the minimiser is unchanged and DAQP's absolute tolerances stay meaningful.
    """

    def __init__(self, config: ModelMPCConfig) -> None:
        from letac.control.condensing import condense_linear_mpc

        self.config = config
        dt = config.dt_s
        a = np.array([[1.0, 0.0, -config.k_c_px_per_mm * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
        b = np.array([[0.0], [0.5 * dt * dt], [dt]])
        c = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
        inf = np.inf
        self.condensed = condense_linear_mpc(
            a,
            b,
            c,
            np.diag([config.q_c, config.q_v]),
            np.array([[config.q_a]]),
            config.horizon,
            terminal_factor=config.p_terminal,
            input_lower=-config.accel_max_mm_s2,
            input_upper=config.accel_max_mm_s2,
            state_lower=np.array([-inf, config.width_min_mm, -config.speed_max_mm_s]),
            state_upper=np.array([inf, config.width_max_mm, config.speed_max_mm_s]),
        )
        self.cost_scale = float(np.max(np.diag(self.condensed.hessian)))
        self.hessian = self.condensed.hessian / self.cost_scale
        self.rows = self.condensed.rows
        # rows are step-major over the bounded components (p, v): even rows p_k, odd rows v_k
        self.width_rows = np.arange(0, self.rows.shape[0], 2)

    def state(self, c0_px: float, width_mm: float, speed_mm_s: float) -> NDArray[np.float64]:
        """x_0 = [c, p, v]."""
        return np.array([c0_px, width_mm, speed_mm_s])

    def qp(
        self, c0_px: float, d_px: float, width_mm: float, speed_mm_s: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """(g, row_lower, row_upper) for one state (cost-scaled g; unscaled row bounds).

        Position rows are dropped (made infinite) when the gripper starts outside the position box,
        which would otherwise make the QP infeasible (e.g. opened wider than 70 mm before contact).
        """
        cfg = self.config
        x0 = self.state(c0_px, width_mm, speed_mm_s)
        reference = np.array([cfg.c_ref_px + cfg.q_d * d_px, 0.0])
        g = self.condensed.linear_term(x0, reference) / self.cost_scale
        lower, upper = self.condensed.row_bounds(x0)
        if not (cfg.width_min_mm <= width_mm <= cfg.width_max_mm):
            lower[self.width_rows] = -np.inf
            upper[self.width_rows] = np.inf
        return g, lower, upper

    def trajectory(
        self, accels: NDArray[np.float64], c0_px: float, width_mm: float, speed_mm_s: float
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """Predicted (widths, speeds, contact areas) for k = 1..N."""
        states = self.condensed.predict(self.state(c0_px, width_mm, speed_mm_s), accels)
        return states[:, 1].copy(), states[:, 2].copy(), states[:, 0].copy()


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
        self.qp_solver = self._new_solver()
        self._latch = ContactLatch(self.config.approach)
        self._planned_speed_mm_s = 0.0
        self.last_solution: ModelMPCSolution | None = None
        self._diag: dict[str, float] = {}
        self._plan: PlannedTrajectory | None = None

    @property
    def in_contact(self) -> bool:
        """Whether contact has been detected (the MPC is switched on)."""
        return self._latch.in_contact

    def reset(self, gripper: GripperState, seed: int | None = None) -> None:
        """Start an episode: closing approach, cold solver."""
        super().reset(gripper, seed)
        self._latch.reset()
        self.qp_solver = self._new_solver()
        self._planned_speed_mm_s = 0.0
        self.last_solution = None
        self._diag = {}
        self._plan = None

    def _new_solver(self) -> QPSolver:
        from letac.control.qp import QPSolver

        return QPSolver(self.problem.hessian, self.problem.rows, simple_bounds=True)

    def solve(self, c0_px: float, d_px: float, width_mm: float, speed_mm_s: float) -> ModelMPCSolution:
        """Solve the QP for one state (exposed for tests and the benchmark); raises SolverError
        when neither DAQP nor quadprog finds a solution."""
        t0 = time.perf_counter()
        g, lower, upper = self.problem.qp(c0_px, d_px, width_mm, speed_mm_s)
        cond = self.problem.condensed
        result = self.qp_solver.solve(g, lower, upper, cond.input_lower, cond.input_upper)
        solve_us = (time.perf_counter() - t0) * 1e6
        if result.status != "optimal":
            self._plan = self._plan_of((), (), (), result.status)
            raise SolverError(f"model MPC QP {result.status}; the controller holds")
        accels = np.asarray(result.x, dtype=np.float64)
        widths, speeds, areas = self.problem.trajectory(accels, c0_px, width_mm, speed_mm_s)
        self._plan = self._plan_of(widths, speeds, accels, result.status)
        self._diag = {"qp_us": result.solve_us, "solve_us": solve_us, "c_px": c0_px, "d_px": d_px}
        return ModelMPCSolution(accels, widths, speeds, areas, result.solver, solve_us, result.solve_us)

    def _plan_of(
        self, widths: ArrayLike, speeds: ArrayLike, accels: ArrayLike, status: str
    ) -> PlannedTrajectory:
        """The plan as a PlannedTrajectory with this controller's box limits."""
        cfg = self.config
        return planned_trajectory(
            widths,
            speeds,
            accels,
            dt_s=cfg.dt_s,
            status=status,
            width_box_mm=(cfg.width_min_mm, cfg.width_max_mm),
            speed_max_mm_s=cfg.speed_max_mm_s,
            accel_max_mm_s2=cfg.accel_max_mm_s2,
        )

    def diagnostics(self) -> dict[str, float]:
        """Last tick's ``qp_us`` (solver call), ``solve_us`` (whole solve), c and d used."""
        return dict(self._diag)

    def planned_trajectory(self) -> PlannedTrajectory | None:
        """The QP's plan of the last tick (widths, speeds, accelerations over the horizon, the QP
        status and the box limits it touches); None during the closing approach or a hold."""
        return self._plan

    def _control(self, observation: Observation) -> WidthCommand | ReachGoal | None:
        cfg = self.config
        self._diag = {}
        self._plan = None
        width = finite_or_none(observation.gripper.width_mm)
        if width is None:
            return None
        if not self._latch.update(observation):
            self._planned_speed_mm_s = -cfg.approach.closing_speed_mm_s
            ap = cfg.approach
            target = width - ap.closing_speed_mm_s * max(ap.lookahead_s, cfg.dt_s)  # step() limits it
            return width_command(target, cfg.approach.closing_speed_mm_s, self.min_speed_mm_s)
        cd = usable_features(observation.features)
        if cd is None:
            self._planned_speed_mm_s = 0.0
            return None
        v0 = min(max(self._planned_speed_mm_s, -cfg.speed_max_mm_s), cfg.speed_max_mm_s)
        solution = self.solve(cd[0], cd[1], width, v0)
        self.last_solution = solution
        self._planned_speed_mm_s = float(solution.speeds_mm_s[0])
        # the next planned width, one period ahead; step() limits it and sends that travel's speed
        return ReachGoal(float(solution.widths_mm[0]), cfg.dt_s)
