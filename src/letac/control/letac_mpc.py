"""The deployed LeTac-MPC controller (paper Sec. III-E, eq. 8-9): encoder -> f, marker signal d,
the constrained QP of :class:`letac.control.mpc_problem.DeployedLeTacMPC`, p*_{n+1} to the gripper.

Symbols (paper -> code -> unit):
    f_n      embedding            1        encoder output for the newest frame
    d_n      marker_signal_px     px       length of the summed marker displacements (features)
    p_n      width_mm             mm       measured finger-pad distance
    v_n      speed_mm_s           mm/s     the speed planned at the previous tick (v*_{n+1} of
                                           the last solution; clipped to the box), see below
    p*_{n+1} widths_mm[0]         mm       the goal sent, at speed |p*_{n+1} - p_n| / dt

Why the planned speed: the gripper's speed reading is a coarse finite difference, and the QP's
model is the gripper's ideal double integrator; closing the loop on position only (the measured
width) and carrying the planned speed matches how the authors ran the controller and keeps the
acceleration box meaningful. ``velocity_source = "measured"`` uses the reading instead.

The model (encoder, A_f, L_f, layer config) comes from a RuntimeModel (trained) or
:func:`letac.control.standin.standin_model`. Runs at 1/dt = 25 Hz. Holds (repeats its last goal)
when the frame is missing, the encoder fails, d has been unavailable longer than
``max_marker_age_s``, or the QP fails.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol

import numpy as np
from numpy.typing import NDArray

from letac.config import require
from letac.control.base import (
    HoldingController,
    ReachGoal,
    finite_or_none,
    planned_trajectory,
    usable_features,
)
from letac.control.mpc_problem import DeployedLeTacMPC, DeployedMPCConfig, LayerMPCConfig
from letac.interfaces import Encoder
from letac.types import GripperState, Observation, PlannedTrajectory

__all__ = ["LeTacMPCConfig", "LeTacMPCController", "RuntimeModelLike"]


class RuntimeModelLike(Protocol):
    """What the controller needs of a model: ``letac.learning.runtime.RuntimeModel`` or the stand-in."""

    @property
    def encoder(self) -> Encoder: ...

    @property
    def a_f(self) -> NDArray[np.float64]: ...

    @property
    def l_f(self) -> NDArray[np.float64]: ...

    @property
    def layer_config(self) -> LayerMPCConfig: ...


@dataclass(frozen=True)
class LeTacMPCConfig:
    """Deployment settings: the QP's gains and boxes (``deployed``) and the controller's own."""

    deployed: DeployedMPCConfig = field(default_factory=DeployedMPCConfig)
    velocity_source: Literal["planned", "measured"] = "planned"
    max_marker_age_s: float = 0.2

    def __post_init__(self) -> None:
        require(self.max_marker_age_s >= 0.0, "letac.max_marker_age_s must be >= 0")


class LeTacMPCController(HoldingController):
    """LeTac-MPC deployed: one QP per tick at the layer's rate (25 Hz)."""

    name = "letac"

    def __init__(self, model: RuntimeModelLike, config: LeTacMPCConfig | None = None) -> None:
        super().__init__()
        self.config = config or LeTacMPCConfig()
        self.model = model
        self.layer_config = model.layer_config
        self.rate_hz = 1.0 / self.layer_config.dt_s
        box = self.config.deployed
        self.width_limits_mm = (box.width_min_mm, box.width_max_mm)
        self.speed_limit_mm_s = box.speed_max_mm_s + box.accel_max_mm_s2 * self.layer_config.dt_s
        self.mpc = DeployedLeTacMPC(
            self.layer_config,
            self.config.deployed,
            np.asarray(model.a_f, dtype=np.float64),
            np.asarray(model.l_f, dtype=np.float64),
        )
        self._planned_speed_mm_s = 0.0
        self._f: NDArray[np.float64] | None = None
        self._f_frame_seen_s: float | None = None  # the frame of _f, by the loop's freshness stamp
        self._marker: tuple[float, float] | None = None  # (time_s, d_px) of the last valid d
        self.last_solution: Any = None
        self._diag: dict[str, float] = {}
        self._plan: PlannedTrajectory | None = None

    def reset(self, gripper: GripperState, seed: int | None = None) -> None:
        """Start an episode: forget the plan, the cached embedding and d; cold solver."""
        super().reset(gripper, seed)
        self._planned_speed_mm_s = 0.0
        self._f = None
        self._f_frame_seen_s = None
        self._marker = None
        self.last_solution = None
        self._diag = {}
        self._plan = None
        reset = getattr(self.mpc, "reset", None)
        if callable(reset):
            reset()

    def set_reference(self, image: NDArray[np.uint8]) -> None:
        """Give the model's encoder the sensor's no-contact frame (uint8 RGB, H x W x 3), which a
        difference-input model subtracts from every frame; a no-op for encoders without one."""
        take = getattr(self.model.encoder, "set_reference", None)
        if callable(take):
            take(image)

    def diagnostics(self) -> dict[str, float]:
        """Last tick's ``encode_ms``, ``qp_us`` (solver call), ``solve_us`` (whole MPC solve),
        ``qp_iterations``, ``marker_signal_px``, ``planned_speed_mm_s``."""
        return dict(self._diag)

    def planned_trajectory(self) -> PlannedTrajectory | None:
        """The QP's plan of the last tick (widths, speeds, accelerations over the horizon, the QP
        status and the box limits it touches); None when the last tick did not solve."""
        return self._plan

    def _embedding(self, observation: Observation) -> NDArray[np.float64] | None:
        frame = observation.frame
        if frame is None:
            return None
        seen_s = observation.frame_first_seen_s
        if self._f is not None and seen_s is not None and seen_s == self._f_frame_seen_s:
            return self._f  # the frame encoded last time, repeated (Observation.frame_first_seen_s)
        t0 = time.perf_counter()
        f = np.asarray(self.model.encoder.encode(frame.image), dtype=np.float64)
        self._diag["encode_ms"] = (time.perf_counter() - t0) * 1e3
        if f.shape != (self.layer_config.embedding_dim,) or not np.all(np.isfinite(f)):
            self._f = None
            return None
        self._f, self._f_frame_seen_s = f, seen_s
        return f

    def _marker_signal(self, observation: Observation) -> float | None:
        t = finite_or_none(observation.time_s)
        cd = usable_features(observation.features)
        if cd is not None and t is not None:
            self._marker = (t, cd[1])
            return cd[1]
        if (
            self._marker is not None
            and t is not None
            and 0.0 <= t - self._marker[0] <= self.config.max_marker_age_s
        ):
            return self._marker[1]
        return None

    def _control(self, observation: Observation) -> ReachGoal | None:
        self._diag = {}
        self._plan = None
        width = finite_or_none(observation.gripper.width_mm)
        if width is None:
            return None
        f = self._embedding(observation)
        d = self._marker_signal(observation)
        if f is None or d is None:
            self._planned_speed_mm_s = 0.0
            return None
        box = self.config.deployed
        if self.config.velocity_source == "measured":
            v0 = finite_or_none(observation.gripper.speed_mm_s) or 0.0
        else:
            v0 = self._planned_speed_mm_s
        v0 = min(max(v0, -box.speed_max_mm_s), box.speed_max_mm_s)
        solution = self.mpc.solve(f, width, v0, d)
        widths = np.asarray(solution.widths_mm, dtype=np.float64)
        speeds = np.asarray(solution.speeds_mm_s, dtype=np.float64)
        self._plan = planned_trajectory(
            widths,
            speeds,
            np.asarray(solution.accels_mm_s2, dtype=np.float64),
            dt_s=self.layer_config.dt_s,
            status=str(solution.status),
            width_box_mm=(box.width_min_mm, box.width_max_mm),
            speed_max_mm_s=box.speed_max_mm_s,
            accel_max_mm_s2=box.accel_max_mm_s2,
        )
        if (
            getattr(solution, "status", "optimal") != "optimal"
            or widths.size == 0
            or not (np.all(np.isfinite(widths)) and np.all(np.isfinite(speeds)))
        ):
            self._planned_speed_mm_s = 0.0
            return None
        self.last_solution = solution
        self._planned_speed_mm_s = float(speeds[0])
        self._diag.update(
            qp_us=float(getattr(solution, "qp_us", float("nan"))),
            solve_us=float(getattr(solution, "solve_us", float("nan"))),
            qp_iterations=float(getattr(solution, "iterations", -1)),
            marker_signal_px=d,
            planned_speed_mm_s=self._planned_speed_mm_s,
        )
        # p*_{n+1}, one period ahead: step() holds it to the width limits and sends the speed of
        # that travel, |p*_{n+1} - p_n| / dt, from the limited width
        return ReachGoal(float(widths[0]), self.layer_config.dt_s)
