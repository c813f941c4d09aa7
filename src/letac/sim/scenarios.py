"""Scripted scenarios: the 'hold' grasp of ``letac sim episode``.

:class:`ScriptedGraspController` is the simplest grasp that exercises the whole simulator: close
at a constant speed until the gripper's force reading passes a threshold, squeeze a fixed extra
distance, hold that width. It is not one of the paper's controllers (those live in
``letac.control``); it makes episodes and benchmarks reproducible without tactile feedback.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from letac.config import require
from letac.interfaces import ControllerDiagnostics
from letac.types import GripperState, Observation, WidthCommand

__all__ = ["ScriptedGraspConfig", "ScriptedGraspController"]


@dataclass(frozen=True)
class ScriptedGraspConfig:
    """Close at ``close_speed_mm_s`` until the force reading exceeds ``contact_force_n`` on
    ``confirm_ticks`` ticks in a row (3 N is 2.5 sigma of the simulated reading noise; the run of
    ticks keeps noise from faking a contact), then go ``squeeze_mm`` further and hold."""

    close_speed_mm_s: float = 10.0
    contact_force_n: float = 3.0
    confirm_ticks: int = 3
    squeeze_mm: float = 0.3
    rate_hz: float = 60.0

    def __post_init__(self) -> None:
        require(self.close_speed_mm_s > 0.0, "close_speed_mm_s must be > 0")
        require(self.contact_force_n > 0.0, "contact_force_n must be > 0")
        require(self.squeeze_mm >= 0.0, "squeeze_mm must be >= 0")
        require(self.confirm_ticks >= 1, "confirm_ticks must be >= 1")
        require(self.rate_hz > 0.0, "rate_hz must be > 0")


class ScriptedGraspController:
    """``hold``: close to contact, squeeze a fixed width further, hold (a letac Controller)."""

    name = "hold"
    uses_tactile = False
    fallback_count = 0  # it never holds on its own

    def __init__(self, config: ScriptedGraspConfig | None = None) -> None:
        self.config = config or ScriptedGraspConfig()
        self.rate_hz = self.config.rate_hz
        self._hold_width_mm: float | None = None
        self._start_width_mm = 110.0
        self._above = 0

    def reset(self, gripper: GripperState, seed: int | None = None) -> None:
        """Start closing from the gripper's present width."""
        del seed
        self._hold_width_mm = None
        self._start_width_mm = gripper.width_mm
        self._above = 0

    def diagnostics(self) -> ControllerDiagnostics:
        """No figures of its own."""
        return {}

    def step(self, observation: Observation) -> WidthCommand:
        """Closing command until the force threshold is passed, then the fixed hold width."""
        g = observation.gripper
        cfg = self.config
        if self._hold_width_mm is None:
            above = bool(np.isfinite(g.force_n) and g.force_n > cfg.contact_force_n)
            self._above = self._above + 1 if above else 0
            if self._above >= cfg.confirm_ticks:
                self._hold_width_mm = max(g.width_mm - cfg.squeeze_mm, 0.0)
        if self._hold_width_mm is not None:
            return WidthCommand(self._hold_width_mm, cfg.close_speed_mm_s)
        return WidthCommand(0.0, cfg.close_speed_mm_s)
