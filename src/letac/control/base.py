"""Pieces every controller shares: input sanitising, the hold fallback, the closing approach phase.

Controllers never trust an :class:`~letac.types.Observation`: any field may be NaN, infinite,
missing or stale. The helpers here turn an observation into plain finite numbers or ``None`` so a
controller can fall back to holding (the last width it commanded) instead of raising.

The model-based baselines (PD, model MPC) close at a constant speed until contact is detected
(paper Sec. IV: 2.5 mm/s); :class:`ContactLatch` implements the detection once for both.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from letac.config import require
from letac.errors import LetacError
from letac.interfaces import ControllerDiagnostics
from letac.types import GripperState, Observation, PlannedTrajectory, TactileFeatures, WidthCommand

__all__ = [
    "ApproachConfig",
    "ContactLatch",
    "HoldingController",
    "ReachGoal",
    "finite_or_none",
    "planned_trajectory",
    "usable_features",
    "width_command",
]


def finite_or_none(value: object) -> float | None:
    """``float(value)`` when it is a finite real number, else ``None`` (NaN, inf, junk)."""
    if isinstance(value, bool):
        return None
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        return None
    return x if math.isfinite(x) else None


def usable_features(features: TactileFeatures | None) -> tuple[float, float] | None:
    """(contact area c in px, marker signal d in px) of a valid sample with finite, non-negative
    values; ``None`` when the sample is missing, flagged invalid, or carries junk."""
    if features is None or not features.valid:
        return None
    c = finite_or_none(features.contact_area_px)
    d = finite_or_none(features.marker_signal_px)
    if c is None or d is None or c < 0.0 or d < 0.0:
        return None
    return c, d


def width_command(width_mm: float, speed_mm_s: float, min_speed_mm_s: float = 0.5) -> WidthCommand:
    """A position goal with a travel speed of at least ``min_speed_mm_s`` (the WSG 50 refuses
    zero-speed moves; a tiny floor also lets a hold goal correct small drifts)."""
    return WidthCommand(width_mm=float(width_mm), speed_mm_s=float(max(abs(speed_mm_s), min_speed_mm_s)))


@dataclass(frozen=True, slots=True)
class ReachGoal:
    """A controller's goal to reach within ``within_s`` seconds (an MPC's next planned width, one
    control period ahead): :meth:`HoldingController.step` takes ``width_mm`` into the controller's
    width limits and sends the speed of that travel, |goal - measured width| / ``within_s``
    (mm, s, mm/s)."""

    width_mm: float
    within_s: float


#: How close (mm, mm/s, mm/s^2) a planned value must come to a box limit to count as touching it.
BOUND_TOLERANCE = 1e-5


def planned_trajectory(
    widths_mm: ArrayLike,
    speeds_mm_s: ArrayLike,
    accels_mm_s2: ArrayLike,
    *,
    dt_s: float,
    status: str,
    width_box_mm: tuple[float, float],
    speed_max_mm_s: float,
    accel_max_mm_s2: float,
) -> PlannedTrajectory:
    """An MPC's plan as a :class:`~letac.types.PlannedTrajectory`, with the box limits it touches
    (within ``BOUND_TOLERANCE``) named in ``active_bounds`` (width box in mm, |v| and |a| limits)."""
    w = np.asarray(widths_mm, dtype=np.float64).ravel()
    v = np.asarray(speeds_mm_s, dtype=np.float64).ravel()
    a = np.asarray(accels_mm_s2, dtype=np.float64).ravel()
    tol = BOUND_TOLERANCE
    checks = (
        ("width_min", w, lambda x: x <= width_box_mm[0] + tol),
        ("width_max", w, lambda x: x >= width_box_mm[1] - tol),
        ("speed_min", v, lambda x: x <= -speed_max_mm_s + tol),
        ("speed_max", v, lambda x: x >= speed_max_mm_s - tol),
        ("accel_min", a, lambda x: x <= -accel_max_mm_s2 + tol),
        ("accel_max", a, lambda x: x >= accel_max_mm_s2 - tol),
    )
    active = tuple(name for name, x, hit in checks if x.size and bool(np.any(hit(x))))
    return PlannedTrajectory(
        dt_s=float(dt_s),
        widths_mm=tuple(float(x) for x in w),
        speeds_mm_s=tuple(float(x) for x in v),
        accels_mm_s2=tuple(float(x) for x in a),
        status=str(status),
        active_bounds=active,
    )


@dataclass(frozen=True)
class ApproachConfig:
    """Closing phase of the PD and model MPC baselines (paper Sec. IV).

    The gripper closes at ``closing_speed_mm_s`` until contact: the contact area reaches
    ``contact_area_px`` or the marker signal reaches ``marker_signal_px`` (tactile evidence, as the
    paper), or the gripper's force reading reaches ``contact_force_n`` (a backstop for objects too
    soft to show a contact area). Once detected, contact is latched for the episode.
    The goal sent lies ``lookahead_s`` of travel ahead of the measured width, so a gripper whose
    state reading lags (TCP, script mode) still moves at the closing speed, and a dead loop
    leaves at most that much travel.
    """

    closing_speed_mm_s: float = 2.5
    lookahead_s: float = 0.2
    contact_area_px: float = 150.0
    marker_signal_px: float = 30.0
    contact_force_n: float = 6.0

    def __post_init__(self) -> None:
        require(self.closing_speed_mm_s > 0.0, "approach.closing_speed_mm_s must be > 0")
        require(self.contact_area_px > 0.0, "approach.contact_area_px must be > 0")
        require(self.marker_signal_px > 0.0, "approach.marker_signal_px must be > 0")
        require(self.contact_force_n > 0.0, "approach.contact_force_n must be > 0")
        require(0.0 < self.lookahead_s <= 2.0, "approach.lookahead_s must be in (0, 2] s")


class ContactLatch:
    """Detects first contact from an observation and stays latched until :meth:`reset`."""

    def __init__(self, config: ApproachConfig) -> None:
        self.config = config
        self.in_contact = False
        self.contact_time_s: float | None = None

    def reset(self) -> None:
        """Forget any contact (start of an episode)."""
        self.in_contact = False
        self.contact_time_s = None

    def update(self, observation: Observation) -> bool:
        """Latch contact if this observation shows it; returns the latched state."""
        if self.in_contact:
            return True
        cd = usable_features(observation.features)
        force = finite_or_none(observation.gripper.force_n)
        touched = (
            cd is not None and (cd[0] >= self.config.contact_area_px or cd[1] >= self.config.marker_signal_px)
        ) or (force is not None and force >= self.config.contact_force_n)
        if touched:
            self.in_contact = True
            self.contact_time_s = finite_or_none(observation.time_s)
        return self.in_contact


class HoldingController:
    """Base of the controllers here: remembers the last width it commanded and holds it when the
    observation is unusable. Subclasses set ``name``/``rate_hz`` and implement :meth:`_control`.

    ``step`` never raises for bad observations: a non-finite gripper width, or an exception
    inside ``_control`` of the kinds numerical code raises (ValueError, ArithmeticError, the
    letac solver errors), become a hold of the last commanded width, counted in
    ``fallback_count``.

    ``width_limits_mm`` and ``speed_limit_mm_s`` state what the controller promises: every command
    lies in [width_limits_mm[0], max(width_limits_mm[1], measured width)] (it never opens past its
    box, but may approach it from outside) at a speed in (0, speed_limit_mm_s]. :meth:`step` is the
    one place that holds the width to these limits (:meth:`width_within_limits`); the laws in
    ``_control`` return their raw goal (a :class:`~letac.types.WidthCommand`, or a
    :class:`ReachGoal` whose speed follows from the limited width).
    """

    name: str = "base"
    rate_hz: float = 60.0
    uses_tactile: bool = True
    min_speed_mm_s: float = 0.5
    width_limits_mm: tuple[float, float] = (0.0, 110.0)
    speed_limit_mm_s: float = 100.0

    def __init__(self) -> None:
        self._last_width_mm: float | None = None
        self.fallback_count = 0

    def reset(self, gripper: GripperState, seed: int | None = None) -> None:
        """Start an episode holding the gripper's current width (subclasses extend this)."""
        del seed
        w = finite_or_none(gripper.width_mm)
        self._last_width_mm = w
        self.fallback_count = 0

    def diagnostics(self) -> ControllerDiagnostics:
        """The last tick's own figures (none here; the MPC controllers report theirs)."""
        return {}

    def hold(self, observation: Observation | None = None) -> WidthCommand:
        """Hold the last commanded width (or the measured one, before any command)."""
        if self._last_width_mm is None and observation is not None:
            self._last_width_mm = finite_or_none(observation.gripper.width_mm)
        width = self.width_limits_mm[1] if self._last_width_mm is None else self._last_width_mm
        return WidthCommand(width_mm=width, speed_mm_s=self.min_speed_mm_s)

    def width_within_limits(self, width_mm: float, measured_mm: float | None) -> float:
        """``width_mm`` held to [width_limits_mm[0], max(width_limits_mm[1], min(measured, last
        commanded width))] (mm): outside its box the controller may close, never open."""
        lo, hi = self.width_limits_mm
        if measured_mm is not None:
            last = self._last_width_mm if self._last_width_mm is not None else measured_mm
            hi = max(hi, min(measured_mm, last))
        return min(max(width_mm, lo), hi)

    def step(self, observation: Observation) -> WidthCommand:
        """The next width command; holds on unusable input instead of raising."""
        try:
            goal = self._control(observation)
        except (ValueError, ArithmeticError, LetacError):
            goal = None
        if goal is None or finite_or_none(goal.width_mm) is None:
            self.fallback_count += 1
            return self.hold(observation)
        measured = finite_or_none(observation.gripper.width_mm)
        width = self.width_within_limits(float(goal.width_mm), measured)
        if not isinstance(goal, ReachGoal):
            command = goal
        elif measured is not None and goal.within_s > 0.0:
            command = width_command(width, abs(width - measured) / goal.within_s, self.min_speed_mm_s)
        else:  # a travel speed needs the measured width and a positive time
            self.fallback_count += 1
            return self.hold(observation)
        speed = finite_or_none(command.speed_mm_s)
        speed = self.min_speed_mm_s if speed is None or speed <= 0.0 else min(speed, self.speed_limit_mm_s)
        self._last_width_mm = width
        return WidthCommand(width, speed)

    def _control(self, observation: Observation) -> WidthCommand | ReachGoal | None:
        """The controller's law: its raw goal (``step`` applies the width limits); ``None`` means
        "hold"."""
        raise NotImplementedError
