"""Open-loop force-threshold grasping (paper Sec. IV-C).

Close at ``closing_speed_mm_s`` until the gripper's own force reading exceeds ``force_threshold_n``
(10 N in the paper), then hold the width reached at that tick for the rest of the episode. Uses no
tactile data. The paper does not state the closing speed; we use the 2.5 mm/s it gives for the
other baselines' approach, so all baselines touch the object alike (a faster close overshoots
the threshold more, as the paper notes: at 10 mm/s the simulated cracker breaks). The goal
sent while closing lies ``lookahead_s`` of travel ahead of the measured width (see
letac.control.base.ApproachConfig).
"""

from __future__ import annotations

from dataclasses import dataclass

from letac.config import require
from letac.control.base import HoldingController, finite_or_none, width_command
from letac.types import GripperState, Observation, WidthCommand

__all__ = ["OpenLoopConfig", "OpenLoopController"]


@dataclass(frozen=True)
class OpenLoopConfig:
    """Threshold and closing speed of the open-loop baseline."""

    force_threshold_n: float = 10.0
    closing_speed_mm_s: float = 2.5
    dt_s: float = 1.0 / 60.0
    width_min_mm: float = 0.0
    lookahead_s: float = 0.2

    def __post_init__(self) -> None:
        require(self.force_threshold_n > 0.0, "open_loop.force_threshold_n must be > 0")
        require(self.closing_speed_mm_s > 0.0, "open_loop.closing_speed_mm_s must be > 0")
        require(0.0 < self.dt_s <= 1.0, "open_loop.dt_s must be in (0, 1] s")
        require(0.0 < self.lookahead_s <= 2.0, "open_loop.lookahead_s must be in (0, 2] s")


class OpenLoopController(HoldingController):
    """Closes until the force reading passes the threshold, then holds that width."""

    name = "open-loop"
    uses_tactile = False

    def __init__(self, config: OpenLoopConfig | None = None) -> None:
        super().__init__()
        self.config = config or OpenLoopConfig()
        self.rate_hz = 1.0 / self.config.dt_s
        self.width_limits_mm = (self.config.width_min_mm, HoldingController.width_limits_mm[1])
        self.speed_limit_mm_s = max(self.config.closing_speed_mm_s, self.min_speed_mm_s)
        self.stopped_width_mm: float | None = None

    def reset(self, gripper: GripperState, seed: int | None = None) -> None:
        """Start closing again."""
        super().reset(gripper, seed)
        self.stopped_width_mm = None

    def _control(self, observation: Observation) -> WidthCommand | None:
        cfg = self.config
        if self.stopped_width_mm is not None:
            return width_command(self.stopped_width_mm, 0.0, self.min_speed_mm_s)
        width = finite_or_none(observation.gripper.width_mm)
        force = finite_or_none(observation.gripper.force_n)
        if width is None or force is None:
            return None
        if force > cfg.force_threshold_n:
            self.stopped_width_mm = width
            return width_command(width, 0.0, self.min_speed_mm_s)
        target = width - cfg.closing_speed_mm_s * max(cfg.lookahead_s, cfg.dt_s)  # step() limits it
        return width_command(target, cfg.closing_speed_mm_s, self.min_speed_mm_s)
