"""The WSG 50 as a :class:`letac.interfaces.Gripper`: position goals streamed through the script
mode (the paper's setup) or MOVE commands, on a :class:`letac.hardware.wsg50.client.WSG50`.

Units: mm, mm/s, N, s.
"""

from __future__ import annotations

import time
from typing import Literal

from letac.clock import WallClock
from letac.hardware.wsg50.client import WSG50
from letac.hardware.wsg50.protocol import (
    Command,
    Status,
    WSG50CommandError,
    WSG50ConnectionError,
    WSG50Error,
    WSG50TimeoutError,
)
from letac.interfaces import Clock
from letac.types import GripperState, WidthCommand

__all__ = ["WSG50Gripper"]


class WSG50Gripper:
    """:class:`letac.interfaces.Gripper` on a real (or simulated) WSG 50.

    ``mode="script"`` (the paper's setup) streams position goals through the gripper's script
    mode at ``rate_hz``: :meth:`command` only replaces the pending goal, :meth:`read_state`
    returns the newest script reply. ``mode="move"`` works without the script: each new goal
    stops a running move and starts a MOVE towards it (jerkier, for grippers without the Lua
    script), and the state comes from auto-update pushes every ``1000 / rate_hz`` ms.
    :meth:`close` closes the client (announced disconnect).
    """

    def __init__(
        self,
        client: WSG50,
        *,
        mode: Literal["script", "move"] = "script",
        rate_hz: float = 30.0,
        default_speed_mm_s: float = 50.0,
        clock: Clock | None = None,
        owns_client: bool = True,
    ) -> None:
        if mode not in ("script", "move"):
            raise WSG50Error(f"mode must be 'script' or 'move', got {mode!r}")
        self.client = client
        self.mode = mode
        self.rate_hz = rate_hz
        self.default_speed_mm_s = default_speed_mm_s
        self._clock: Clock = clock if clock is not None else WallClock(spin_s=0.0)
        self._owns_client = owns_client
        #: read_state raises when the newest streamed state is older than this (s).
        self.stale_after_s = max(0.5, 5.0 / rate_hz) + client.timeout_s
        self._started = False
        self._last_goal: tuple[float, float] | None = None

    def _ensure_started(self) -> None:
        if self._started:
            return
        if not self.client.connected:
            self.client.connect()
        if self.mode == "script":
            self.client.start_position_stream(self.rate_hz, self.default_speed_mm_s)
        else:
            period_ms = max(1, round(1000.0 / self.rate_hz))
            for cid in (Command.GET_WIDTH, Command.GET_SPEED, Command.GET_FORCE):
                self.client.start_auto_update(cid, period_ms)
        self._started = True

    def read_state(self) -> GripperState:
        """Newest width (mm), speed (mm/s) and force (N); ``time_s`` from the injected clock."""
        self._ensure_started()
        now = self._clock.now_s()
        if self.mode == "script":
            if not self.client.connected:
                raise WSG50ConnectionError(
                    f"lost the WSG 50 at {self.client.host}:{self.client.port}; "
                    "reconnect before reading its state"
                )
            latest = self.client.stream_state
            if latest is None:
                reply = self.client.script_read()
            else:
                age_s = time.monotonic() - latest[0]
                if age_s > self.stale_after_s:
                    stats = self.client.stream_stats()
                    why = stats.last_error if stats is not None and stats.last_error else "no answers"
                    raise WSG50TimeoutError(
                        f"the newest gripper state is {age_s:.2f} s old ({why}); check the connection"
                    )
                reply = latest[1]
            return GripperState(now, reply.width_mm, reply.speed_mm_s, reply.motor_force_n)
        if not self.client.connected:
            raise WSG50ConnectionError(
                f"lost the WSG 50 at {self.client.host}:{self.client.port}; "
                "reconnect before reading its state"
            )
        pushed = self.client.latest(Command.GET_WIDTH)
        if pushed is not None and time.monotonic() - pushed[0] > self.stale_after_s:
            raise WSG50TimeoutError(
                f"the gripper stopped pushing its width ({time.monotonic() - pushed[0]:.2f} s ago); "
                "check the connection"
            )
        return GripperState(now, self.client.read_width(), self.client.read_speed(), self.client.read_force())

    def command(self, command: WidthCommand) -> None:
        """New position goal; the newest goal replaces any earlier one."""
        self._ensure_started()
        speed = self.default_speed_mm_s if command.speed_mm_s is None else command.speed_mm_s
        if self.mode == "script":
            self.client.set_goal(command.width_mm, speed)
            return
        goal = (command.width_mm, speed)
        if goal == self._last_goal:
            return
        try:
            self.client.move(goal[0], goal[1], wait=False)
        except WSG50CommandError as exc:
            if exc.status is not Status.ALREADY_RUNNING:
                raise
            self.client.stop()
            self.client.move(goal[0], goal[1], wait=False)
        self._last_goal = goal

    def stop(self) -> None:
        """Stop the fingers and hold the present width."""
        self._ensure_started()
        if self.mode == "script":
            width = self.read_state().width_mm
            self.client.set_goal(width)
        self.client.stop()
        self._last_goal = None

    def close(self) -> None:
        """Stop streaming and (if this adapter owns the client) disconnect with announcement."""
        self.client.stop_position_stream()
        if self._owns_client:
            self.client.close()
        self._started = False

    def __enter__(self) -> WSG50Gripper:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
