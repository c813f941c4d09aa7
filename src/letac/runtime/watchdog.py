"""The watchdog: checks every observation and every command, and holds the last safe width when
anything is wrong, counting what happened. It never raises out of :meth:`GuardedController.tick`.

Events (names used in the per-tick records and the episode counts):

    time_invalid        the observation time is NaN/inf                         -> hold
    state_invalid       width, speed or force reading NaN/inf                   -> hold
    state_jump          width moved faster than ``max_width_rate_mm_s`` allows  -> hold
    frame_missing       no frame                                                -> hold (tactile controllers)
    frame_invalid       wrong shape/dtype or impossible timestamp               -> hold (tactile controllers)
    frame_stale         frame older than ``stale_frame_s`` or repeated as long   -> hold (tactile controllers)
    features_invalid    features missing, flagged invalid or non-finite (counted; controller decides)
    controller_error    the controller raised                                   -> hold
    controller_fallback the controller held on its own (e.g. its solver failed) (counted)
    command_invalid     the controller returned a non-finite command            -> hold
    safety:<change>     the safety filter changed the command (see letac.runtime.safety)

"Hold" sends the last width that left the safety filter, at the minimum speed. A frame is
repeated as long as the loop says: it first saw it ``Observation.frame_first_seen_s`` (the loop
owns frame freshness; the watchdog keeps no ``seq`` of its own).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, replace

import numpy as np

from letac.config import require
from letac.interfaces import Controller
from letac.runtime.incidents import IncidentLog
from letac.runtime.safety import SafetyLimits, apply_safety
from letac.types import GripperState, Observation, WidthCommand

__all__ = ["GuardedController", "TickDecision", "WatchdogConfig"]

HOLD_EVENTS = frozenset(
    {
        "time_invalid",
        "state_invalid",
        "state_jump",
        "controller_error",
        "command_invalid",
    }
)
FRAME_EVENTS = frozenset({"frame_missing", "frame_invalid", "frame_stale"})


@dataclass(frozen=True)
class WatchdogConfig:
    """Thresholds of the watchdog (s, mm/s, px).

    ``frame_clock_shared`` says the frames' ``time_s`` is on the loop clock's time base (the
    simulator, live cameras); for recorded videos it is the file's own time, so only a frozen
    ``seq`` can reveal a stale frame.
    """

    stale_frame_s: float = 0.25
    future_tolerance_s: float = 0.05
    max_width_rate_mm_s: float = 600.0
    width_jump_margin_mm: float = 2.0
    frame_shape: tuple[int, int] | None = None
    frame_clock_shared: bool = True

    def __post_init__(self) -> None:
        require(self.stale_frame_s > 0.0, "watchdog.stale_frame_s must be > 0")
        require(self.future_tolerance_s >= 0.0, "watchdog.future_tolerance_s must be >= 0")
        require(self.max_width_rate_mm_s > 0.0, "watchdog.max_width_rate_mm_s must be > 0")
        require(self.width_jump_margin_mm >= 0.0, "watchdog.width_jump_margin_mm must be >= 0")


@dataclass(frozen=True, slots=True)
class TickDecision:
    """One tick's outcome: what the controller asked (``None`` if not asked or it failed), what was
    sent, whether the watchdog held, and the events raised."""

    requested: WidthCommand | None
    command: WidthCommand
    held: bool
    events: tuple[str, ...]


def _finite(*values: float) -> bool:
    return all(isinstance(v, int | float) and math.isfinite(v) for v in values)


class GuardedController:
    """A controller wrapped in the watchdog and the safety filter (the loop's decision step).

    Only controllers that use frames (``Controller.uses_tactile``) are held on frame problems; the
    others see ``frame=None``.
    Exceptions of the controller are kept in ``incidents`` (the loop's log, or one of its own).
    """

    def __init__(
        self,
        controller: Controller,
        safety: SafetyLimits,
        watchdog: WatchdogConfig | None = None,
        incidents: IncidentLog | None = None,
    ) -> None:
        self.controller = controller
        self.safety = safety
        self.config = watchdog or WatchdogConfig()
        self.uses_tactile = bool(controller.uses_tactile)
        self.counts: Counter[str] = Counter()
        self.incidents = incidents if incidents is not None else IncidentLog()
        self._last_safe_width_mm = safety.width_max_mm
        self._last_width: tuple[float, float] | None = None  # (time_s, width_mm) of the last good state
        self._last_fallbacks = 0

    @property
    def last_safe_width_mm(self) -> float:
        """The width the watchdog holds when it must."""
        return self._last_safe_width_mm

    def reset(self, gripper: GripperState, seed: int | None = None) -> list[str]:
        """Reset the controller and the watchdog's memory; returns events (a failing reset is
        counted as ``controller_error`` and the episode goes on holding)."""
        self.counts.clear()
        self._last_width = None
        w = gripper.width_mm
        self._last_safe_width_mm = self.safety.clamp_width(w) if _finite(w) else self.safety.width_max_mm
        events: list[str] = []
        try:
            self.controller.reset(gripper, seed)
        except Exception as exc:
            self.incidents.record("controller_error", exc)
            events.append("controller_error")
        self._last_fallbacks = int(self.controller.fallback_count)
        self.counts.update(events)
        return events

    def _frame_events(self, observation: Observation) -> list[str]:
        frame, now_s = observation.frame, observation.time_s
        if frame is None:
            return ["frame_missing"]
        image = frame.image
        shape_ok = (
            isinstance(image, np.ndarray)
            and image.dtype == np.uint8
            and image.ndim == 3
            and image.shape[2] == 3
        )
        if shape_ok and self.config.frame_shape is not None:
            shape_ok = tuple(image.shape[:2]) == tuple(self.config.frame_shape)
        shared = self.config.frame_clock_shared
        if (
            not shape_ok
            or not _finite(frame.time_s)
            or (shared and frame.time_s > now_s + self.config.future_tolerance_s)
        ):
            return ["frame_invalid"]
        stale_by_time = shared and now_s - frame.time_s > self.config.stale_frame_s
        first_seen_s = observation.frame_first_seen_s
        frozen = first_seen_s is not None and now_s - first_seen_s > self.config.stale_frame_s
        return ["frame_stale"] if stale_by_time or frozen else []

    def _state_events(self, state: GripperState, now_s: float) -> list[str]:
        if not _finite(state.width_mm, state.speed_mm_s, state.force_n):
            return ["state_invalid"]
        events: list[str] = []
        if self._last_width is not None:
            t_prev, w_prev = self._last_width
            elapsed = max(now_s - t_prev, 0.0)
            allowed = self.config.max_width_rate_mm_s * elapsed + self.config.width_jump_margin_mm
            if abs(state.width_mm - w_prev) > allowed:
                events.append("state_jump")
        self._last_width = (now_s, state.width_mm)
        return events

    def tick(self, observation: Observation) -> TickDecision:
        """Check, ask the controller (unless holding), check its answer, apply the safety limits."""
        events: list[str] = []
        now_s = observation.time_s
        state = observation.gripper
        requested: WidthCommand | None = None
        hold = False
        if not _finite(now_s):
            events.append("time_invalid")
            hold = True
        else:
            events += self._state_events(state, now_s)
            frame_events = self._frame_events(observation)
            events += frame_events
            if frame_events:
                observation = replace(observation, frame=None, features=None)
                hold = hold or self.uses_tactile
            feats = observation.features
            if self.uses_tactile and (
                feats is None or not feats.valid or not _finite(feats.contact_area_px, feats.marker_signal_px)
            ):
                events.append("features_invalid")
            hold = hold or any(e in HOLD_EVENTS for e in events)
        if not hold:
            try:
                requested = self.controller.step(observation)
            except Exception as exc:
                self.incidents.record("controller_error", exc)
                events.append("controller_error")
                hold = True
            else:
                if (
                    not isinstance(requested, WidthCommand)
                    or not _finite(requested.width_mm)
                    or not (requested.speed_mm_s is None or _finite(requested.speed_mm_s))
                ):
                    events.append("command_invalid")
                    requested = None
                    hold = True
            fallbacks = int(self.controller.fallback_count)
            if fallbacks > self._last_fallbacks:
                events.append("controller_fallback")
            self._last_fallbacks = fallbacks
        wanted = (
            WidthCommand(self._last_safe_width_mm, self.safety.min_speed_mm_s)
            if hold or requested is None
            else requested
        )
        result = apply_safety(
            wanted, state if _finite(state.width_mm) else None, self.safety, self._last_safe_width_mm
        )
        events += [f"safety:{c}" for c in result.changes]
        self._last_safe_width_mm = result.command.width_mm
        self.counts.update(events)
        return TickDecision(requested=requested, command=result.command, held=hold, events=tuple(events))
