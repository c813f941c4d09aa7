"""The trivial controller: go to one width and stay there (scripted episodes, smoke tests)."""

from __future__ import annotations

from dataclasses import dataclass

from letac.config import require
from letac.control.base import HoldingController, width_command
from letac.types import Observation, WidthCommand

__all__ = ["HoldConfig", "HoldController"]


@dataclass(frozen=True)
class HoldConfig:
    """``width_mm`` of ``None`` holds the width the gripper had at reset."""

    width_mm: float | None = None
    speed_mm_s: float = 20.0
    rate_hz: float = 60.0

    def __post_init__(self) -> None:
        require(self.width_mm is None or self.width_mm >= 0.0, "hold.width_mm must be >= 0")
        require(self.speed_mm_s > 0.0, "hold.speed_mm_s must be > 0")
        require(self.rate_hz > 0.0, "hold.rate_hz must be > 0")


class HoldController(HoldingController):
    """Commands a fixed width every tick; ignores tactile data."""

    name = "hold"
    uses_tactile = False

    def __init__(self, config: HoldConfig | None = None) -> None:
        super().__init__()
        self.config = config or HoldConfig()
        self.rate_hz = self.config.rate_hz
        self.speed_limit_mm_s = max(self.config.speed_mm_s, self.min_speed_mm_s)

    def _control(self, observation: Observation) -> WidthCommand | None:
        del observation
        if self.config.width_mm is not None:
            return width_command(self.config.width_mm, self.config.speed_mm_s, self.min_speed_mm_s)
        if self._last_width_mm is None:
            return None
        return width_command(self._last_width_mm, self.config.speed_mm_s, self.min_speed_mm_s)
