"""Safety limits applied to every command after the controller, whatever the controller is.

The filter never lets a command out that is non-finite, outside the width range, faster than the
speed limit, or closing further while the grip-force reading is above ``force_max_n``. It is the
last line of defence and knows nothing about the controller.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from letac.config import require
from letac.types import GripperState, WidthCommand

__all__ = ["SafetyLimits", "SafetyResult", "apply_safety"]


@dataclass(frozen=True)
class SafetyLimits:
    """Bounds every command must satisfy (mm, mm/s, N).

    ``default_speed_mm_s`` replaces a missing speed; ``min_speed_mm_s`` is the slowest move sent
    (the WSG 50 refuses zero speed). Above ``force_max_n`` the command may not close further than
    the measured width.
    """

    width_min_mm: float = 0.0
    width_max_mm: float = 110.0
    speed_max_mm_s: float = 100.0
    min_speed_mm_s: float = 0.5
    default_speed_mm_s: float = 20.0
    force_max_n: float = 60.0

    def __post_init__(self) -> None:
        require(0.0 <= self.width_min_mm < self.width_max_mm, "safety: need 0 <= width_min_mm < width_max_mm")
        require(
            0.0 < self.min_speed_mm_s <= self.speed_max_mm_s,
            "safety: need 0 < min_speed_mm_s <= speed_max_mm_s",
        )
        require(
            self.min_speed_mm_s <= self.default_speed_mm_s <= self.speed_max_mm_s,
            "safety: default_speed_mm_s must lie in [min_speed_mm_s, speed_max_mm_s]",
        )
        require(self.force_max_n > 0.0, "safety: force_max_n must be > 0")

    def clamp_width(self, width_mm: float) -> float:
        """``width_mm`` held to [width_min_mm, width_max_mm] (mm; NaN stays NaN): the one place the
        safety limits clamp a width (the filter, its fallback, the force guard, the watchdog's hold)."""
        return min(max(width_mm, self.width_min_mm), self.width_max_mm)

    def contains(self, command: WidthCommand) -> bool:
        """Whether a command satisfies the width and speed bounds."""
        speed = command.speed_mm_s
        return (
            math.isfinite(command.width_mm)
            and self.width_min_mm <= command.width_mm <= self.width_max_mm
            and speed is not None
            and math.isfinite(speed)
            and self.min_speed_mm_s <= speed <= self.speed_max_mm_s
        )


@dataclass(frozen=True, slots=True)
class SafetyResult:
    """The command actually sent and what the filter changed (empty tuple: nothing)."""

    command: WidthCommand
    changes: tuple[str, ...]


def apply_safety(
    command: WidthCommand | None, state: GripperState | None, limits: SafetyLimits, fallback_width_mm: float
) -> SafetyResult:
    """Clamp ``command`` into the limits; a missing or non-finite width becomes ``fallback_width_mm``
    (itself clamped). ``state`` (may be ``None`` or non-finite) supplies the force guard."""
    changes: list[str] = []
    fallback = limits.clamp_width(fallback_width_mm)
    if not math.isfinite(fallback):
        fallback = limits.width_max_mm
    width = command.width_mm if command is not None else math.nan
    if not math.isfinite(width):
        width = fallback
        changes.append("width_invalid")
    elif width < limits.width_min_mm or width > limits.width_max_mm:
        width = limits.clamp_width(width)
        changes.append("width_clamped")
    speed = command.speed_mm_s if command is not None else None
    if speed is None:
        speed = limits.default_speed_mm_s
    elif not math.isfinite(speed):
        speed = limits.min_speed_mm_s
        changes.append("speed_invalid")
    elif speed > limits.speed_max_mm_s or speed < limits.min_speed_mm_s:
        speed = min(max(speed, limits.min_speed_mm_s), limits.speed_max_mm_s)
        changes.append("speed_clamped")
    if state is not None and math.isfinite(state.force_n) and state.force_n > limits.force_max_n:
        measured = state.width_mm
        if math.isfinite(measured) and width < measured:
            width = limits.clamp_width(measured)
            changes.append("force_guard")
    return SafetyResult(WidthCommand(width_mm=float(width), speed_mm_s=float(speed)), tuple(changes))
