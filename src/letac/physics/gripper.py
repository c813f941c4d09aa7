"""A 1-DoF position-controlled parallel gripper (the WSG 50's behaviour, simulated).

The gripper tracks a width reference with a time-optimal (bang-bang) profile inside a speed
limit and an acceleration limit, and it never pushes harder than its grip-force limit: when
the grasped object's reaction reaches the limit the fingers stall there (and give way if the
reaction rises above it). The force reading is the contact force plus Gaussian noise, like the
WSG 50's motor-current estimate.

Symbols (paper / DESIGN.md section 2 -> code name -> unit):

    p       width_mm          finger-pad distance                       mm
    v       speed_mm_s        d p / d t (closing is negative)           mm/s
    a       accel_mm_s2       d v / d t                                 mm/s^2
    p_ref   target_width_mm   position reference                        mm
    F       true_force_n      grip force the object pushes back with    N
    F_max   force_limit_n     grip-force limit                          N
    dt      dt_s              integration step (substeps <= 1 ms)       s

Why this integrator: it is pure scalar Python (no numpy per substep), semi-implicit Euler
(``p += v_new * dt``) with the exact discrete stopping profile (see ``_stopping_speed``), which
lands on the target without overshoot while never exceeding the acceleration limit in free
motion. Contact stalls (the finger stopping on the object) are
impacts and may change the speed in one step.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from letac.config import require
from letac.types import GripperState

__all__ = ["GripperDynamics", "GripperLimits"]

_MAX_SUBSTEP_S = 1e-3
_FORCE_TOL_N = 1e-3


def _stopping_speed(distance_mm: float, dv_mm_s: float, h_s: float) -> float:
    """Largest speed for this step from which the gripper still stops within ``distance_mm``.

    With semi-implicit Euler and a speed change of at most ``dv_mm_s`` per step, a speed u (in
    units of dv) followed by u-1, u-2, ... covers D(u) = (k+1) u - k (k+1)/2 steps of length
    ``dv h`` (k = floor(u)); this inverts D exactly, so the approach never overshoots.
    """
    if distance_mm <= 0.0:
        return 0.0
    x = distance_mm / (dv_mm_s * h_s)
    k = math.floor((math.sqrt(1.0 + 8.0 * x) - 1.0) * 0.5)
    while k > 0 and k * (k + 1) * 0.5 > x:
        k -= 1
    return dv_mm_s * (x + k * (k + 1) * 0.5) / (k + 1)


@dataclass(frozen=True)
class GripperLimits:
    """Limits of the gripper (WSG 50 defaults from its datasheet: 0-110 mm, 420 mm/s, 80 N).

    ``max_accel_mm_s2`` is the WSG 50's default acceleration setting (5000 mm/s^2, an estimate
    of the usable value); ``min_force_n`` the smallest force limit the gripper accepts;
    ``force_noise_n`` the standard deviation of the force reading (estimate from the WSG 50's
    motor-current force estimate, which jitters by a few tenths of a newton).
    """

    min_width_mm: float = 0.0
    max_width_mm: float = 110.0
    max_speed_mm_s: float = 420.0
    max_accel_mm_s2: float = 5000.0
    max_force_n: float = 80.0
    min_force_n: float = 5.0
    force_noise_n: float = 0.15

    def __post_init__(self) -> None:
        require(
            math.isfinite(self.min_width_mm) and self.min_width_mm >= 0.0,
            f"min_width_mm must be >= 0, got {self.min_width_mm}",
        )
        require(
            math.isfinite(self.max_width_mm) and self.max_width_mm > self.min_width_mm,
            f"max_width_mm must exceed min_width_mm, got {self.max_width_mm}",
        )
        require(
            math.isfinite(self.max_speed_mm_s) and self.max_speed_mm_s > 0.0,
            f"max_speed_mm_s must be > 0, got {self.max_speed_mm_s}",
        )
        require(
            math.isfinite(self.max_accel_mm_s2) and self.max_accel_mm_s2 > 0.0,
            f"max_accel_mm_s2 must be > 0, got {self.max_accel_mm_s2}",
        )
        require(
            math.isfinite(self.max_force_n) and self.max_force_n > 0.0,
            f"max_force_n must be > 0, got {self.max_force_n}",
        )
        require(
            math.isfinite(self.min_force_n) and 0.0 <= self.min_force_n <= self.max_force_n,
            f"min_force_n must be in [0, max_force_n], got {self.min_force_n}",
        )
        require(
            math.isfinite(self.force_noise_n) and self.force_noise_n >= 0.0,
            f"force_noise_n must be >= 0, got {self.force_noise_n}",
        )


class GripperDynamics:
    """Simulated position-controlled parallel gripper with speed, acceleration and force limits.

    ``step(dt_s, reaction_force_n)`` advances it; ``reaction_force_n(width_mm)`` is the force the
    grasped object pushes back with at that width (0 when not touching, non-increasing in width).
    The noise of the force reading comes from ``rng`` (a fixed seed 0 generator if none is given),
    drawn once per step, lazily, when ``state`` is first read after the step.
    """

    def __init__(
        self,
        limits: GripperLimits | None = None,
        width_mm: float = 110.0,
        rng: np.random.Generator | None = None,
    ) -> None:
        self.limits = limits if limits is not None else GripperLimits()
        lim = self.limits
        require(
            math.isfinite(width_mm) and lim.min_width_mm <= width_mm <= lim.max_width_mm,
            f"initial width_mm must be in [{lim.min_width_mm}, {lim.max_width_mm}], got {width_mm}",
        )
        self._rng = rng if rng is not None else np.random.default_rng(0)
        self._width_mm = float(width_mm)
        self._speed_mm_s = 0.0
        self._time_s = 0.0
        self._target_mm = float(width_mm)
        self._speed_limit_mm_s = lim.max_speed_mm_s
        self._accel_mm_s2 = lim.max_accel_mm_s2
        self._force_limit_n = lim.max_force_n
        self._true_force_n = 0.0
        self._noise_n: float | None = None
        self._blocked = False

    # ----------------------------------------------------------------- commands
    def set_target(self, width_mm: float, speed_mm_s: float | None = None) -> None:
        """New position reference (clipped to the width range); ``speed_mm_s`` caps the speed.

        ``None`` keeps the current speed cap; values are clipped to (0, max_speed_mm_s].
        Non-finite widths are ignored (the gripper keeps its last reference).
        """
        if not math.isfinite(width_mm):
            return
        lim = self.limits
        self._target_mm = min(max(float(width_mm), lim.min_width_mm), lim.max_width_mm)
        if speed_mm_s is not None and math.isfinite(speed_mm_s):
            self._speed_limit_mm_s = min(max(abs(float(speed_mm_s)), 1e-6), lim.max_speed_mm_s)

    def set_force_limit(self, force_n: float) -> None:
        """Grip-force limit in N, clipped to [min_force_n, max_force_n]."""
        if math.isfinite(force_n):
            self._force_limit_n = min(max(float(force_n), self.limits.min_force_n), self.limits.max_force_n)

    def set_acceleration(self, accel_mm_s2: float) -> None:
        """Acceleration limit in mm/s^2, clipped to (0, max_accel_mm_s2]."""
        if math.isfinite(accel_mm_s2):
            self._accel_mm_s2 = min(max(abs(float(accel_mm_s2)), 1e-6), self.limits.max_accel_mm_s2)

    def stop(self) -> None:
        """Hold the current width: the reference becomes the present width (decelerating may overshoot it
        by the stopping distance, and the gripper then comes back)."""
        self._target_mm = self._width_mm

    # ----------------------------------------------------------------- readings
    @property
    def state(self) -> GripperState:
        """Width, speed and the noisy force reading (noise drawn once per step)."""
        if self._noise_n is None:
            sigma = self.limits.force_noise_n
            self._noise_n = float(self._rng.normal(0.0, sigma)) if sigma > 0.0 else 0.0
        return GripperState(
            time_s=self._time_s,
            width_mm=self._width_mm,
            speed_mm_s=self._speed_mm_s,
            force_n=self._true_force_n + self._noise_n,
        )

    @property
    def true_force_n(self) -> float:
        """Noise-free contact force in N at the end of the last step."""
        return self._true_force_n

    @property
    def time_s(self) -> float:
        """Simulated time in s (sum of the step lengths)."""
        return self._time_s

    @property
    def width_mm(self) -> float:
        """Current finger-pad distance in mm (noise-free)."""
        return self._width_mm

    @property
    def speed_mm_s(self) -> float:
        """Current finger speed in mm/s (closing negative)."""
        return self._speed_mm_s

    @property
    def target_width_mm(self) -> float:
        """Current position reference in mm."""
        return self._target_mm

    @property
    def force_limit_n(self) -> float:
        """Current grip-force limit in N."""
        return self._force_limit_n

    @property
    def blocked(self) -> bool:
        """True while the fingers are stalled (or yielding) at the force limit."""
        return self._blocked

    # ----------------------------------------------------------------- dynamics
    def step(self, dt_s: float, reaction_force_n: Callable[[float], float] | None = None) -> GripperState:
        """Advance by ``dt_s`` seconds (in substeps of at most 1 ms) and return the new state.

        Motion stops where the object's reaction reaches the force limit; if the reaction exceeds
        the limit (the limit was lowered, the object swelled) the fingers give way, at most at the
        speed limit, until it no longer does.
        """
        self.advance(dt_s, reaction_force_n)
        return self.state

    def advance(self, dt_s: float, reaction_force_n: Callable[[float], float] | None = None) -> None:
        """:meth:`step` without building the returned state (and without drawing the reading's
        noise, which happens only when ``state`` is read) - the simulator's fast path."""
        if not (dt_s > 0.0 and math.isfinite(dt_s)):
            if dt_s == 0.0:
                return
            raise ValueError(f"dt_s must be a positive finite number, got {dt_s}")
        if dt_s <= _MAX_SUBSTEP_S:
            self._substep(dt_s, reaction_force_n)
        else:
            n = math.ceil(dt_s / _MAX_SUBSTEP_S - 1e-9)
            h = dt_s / n
            for _ in range(n):
                self._substep(h, reaction_force_n)
        self._time_s += dt_s
        self._noise_n = None

    def _substep(self, h: float, reaction: Callable[[float], float] | None) -> None:
        lim = self.limits
        w = self._width_mm
        v = self._speed_mm_s
        acc = self._accel_mm_s2
        e = self._target_mm - w
        ae = abs(e)
        # Discrete stopping profile (see module docstring), capped so one step cannot overshoot.
        adt = acc * h
        v_cap = min(self._speed_limit_mm_s, _stopping_speed(ae, adt, h))
        v_des = v_cap if e > 0.0 else -v_cap
        v_new = min(max(v_des, v - adt), v + adt)
        w_new = w + v_new * h
        if w_new < lim.min_width_mm:
            w_new, v_new = lim.min_width_mm, 0.0
        elif w_new > lim.max_width_mm:
            w_new, v_new = lim.max_width_mm, 0.0
        if abs(self._target_mm - w_new) < 1e-12:
            w_new = self._target_mm
        self._blocked = False
        if reaction is None:
            self._width_mm, self._speed_mm_s, self._true_force_n = w_new, v_new, 0.0
            return
        f_limit = self._force_limit_n
        f_now = reaction(w)
        if f_now > f_limit + _FORCE_TOL_N and w_new <= w:
            # Give way: open until the reaction no longer exceeds the limit.
            w_open = min(w + lim.max_speed_mm_s * h, lim.max_width_mm)
            f_open = reaction(w_open)
            w_eq = w_open if f_open > f_limit else self._solve_width(reaction, w, w_open, f_limit)
            self._blocked = True
            self._speed_mm_s = (w_eq - w) / h
            self._width_mm = w_eq
            self._true_force_n = reaction(w_eq)
            return
        if w_new < w:
            if f_now >= f_limit - _FORCE_TOL_N:
                # Stalled at the force limit (fast path: no search while holding).
                self._blocked = True
                self._width_mm, self._speed_mm_s, self._true_force_n = w, 0.0, f_now
                return
            f_new = reaction(w_new)
            if f_new > f_limit:
                w_eq = self._solve_width(reaction, w_new, w, f_limit)
                self._blocked = True
                self._width_mm, self._speed_mm_s = w_eq, 0.0
                self._true_force_n = reaction(w_eq)
                return
            self._width_mm, self._speed_mm_s, self._true_force_n = w_new, v_new, f_new
            return
        self._width_mm, self._speed_mm_s = w_new, v_new
        self._true_force_n = reaction(w_new) if w_new != w else f_now

    @staticmethod
    def _solve_width(
        reaction: Callable[[float], float], w_closed: float, w_open: float, f_limit: float
    ) -> float:
        """Width in [w_closed, w_open] where the reaction equals ``f_limit`` (bisection, closed side).

        Assumes reaction(w_closed) > f_limit >= reaction(w_open) (non-increasing in width). The
        closed-side end is returned so that the stall test ``F >= F_max - tol`` holds next step.
        """
        lo, hi = w_closed, w_open
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            f_mid = reaction(mid)
            if f_mid > f_limit:
                lo = mid
                if f_mid - f_limit <= 0.5 * _FORCE_TOL_N:
                    break
            else:
                hi = mid
                if f_limit - f_mid <= 0.5 * _FORCE_TOL_N:
                    lo = mid
                    break
            if hi - lo < 1e-12:
                break
        return lo
