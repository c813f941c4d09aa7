"""Clocks: real time (:class:`WallClock`) and a hand-driven one for tests (:class:`ManualClock`).

In the bottom layer, so the control loop and the hardware drivers' threads share one real-time
clock. The simulator's clock (``letac.sim.world.SimClock``) advances the world on ``sleep_until``;
all three satisfy :class:`letac.interfaces.Clock`.
"""

from __future__ import annotations

import time

__all__ = ["ManualClock", "WallClock"]


class WallClock:
    """Monotonic real time, ``time.monotonic() - epoch_s`` (default epoch 0: the same time base as
    the hardware drivers' frame and state stamps); ``sleep_until`` blocks.

    The last ``spin_s`` (default 1 ms) before a deadline is spent spinning, because ``time.sleep``
    on Linux overshoots by up to ~1 ms, which is 2.5 % of a 25 Hz period; the drivers' background
    threads, which need no such precision, use ``spin_s=0`` (plain sleep).
    """

    def __init__(self, spin_s: float = 1e-3, epoch_s: float = 0.0) -> None:
        self._t0 = epoch_s
        self._spin_s = spin_s

    def now_s(self) -> float:
        """Seconds of ``time.monotonic()`` after the epoch."""
        return time.monotonic() - self._t0

    def sleep_until(self, t_s: float) -> None:
        """Block until ``now_s() >= t_s`` (returns at once if that time has passed)."""
        remaining = t_s - self.now_s()
        if remaining > self._spin_s:
            time.sleep(remaining - self._spin_s)
        while self.now_s() < t_s:
            pass


class ManualClock:
    """A clock that moves only when told: ``sleep_until`` jumps to the deadline, ``advance``
    simulates time spent computing (used to test deadline monitoring)."""

    def __init__(self, start_s: float = 0.0) -> None:
        self._t = float(start_s)

    def now_s(self) -> float:
        """The current (fake) time."""
        return self._t

    def sleep_until(self, t_s: float) -> None:
        """Jump to ``t_s`` if it lies ahead."""
        self._t = max(self._t, float(t_s))

    def advance(self, dt_s: float) -> None:
        """Let ``dt_s`` seconds pass."""
        self._t += max(0.0, float(dt_s))
