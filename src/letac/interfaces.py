"""Protocols for the parts that can be swapped: devices, controllers, encoders and clocks.

Simulated and real implementations both satisfy these; code above L1 depends only on them
(DESIGN.md rule 4). Randomness and time are injected (rule 5).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from letac.types import GripperState, Observation, PlannedTrajectory, TactileFrame, WidthCommand

__all__ = ["Clock", "Controller", "Encoder", "Gripper", "PlanningController", "TactileSensor"]


@runtime_checkable
class Clock(Protocol):
    """A source of time. ``SimClock`` advances only when told; ``WallClock`` follows real time."""

    def now_s(self) -> float:
        """Current time in seconds (monotonic)."""
        ...

    def sleep_until(self, t_s: float) -> None:
        """Block (or advance) until ``now_s() >= t_s``."""
        ...


@runtime_checkable
class Gripper(Protocol):
    """A 1-DoF parallel gripper with a position controller (WSG 50 or the simulated one)."""

    def read_state(self) -> GripperState:
        """Latest width, speed and grip-force reading."""
        ...

    def command(self, command: WidthCommand) -> None:
        """Send a position goal; the newest goal replaces any earlier one."""
        ...

    def stop(self) -> None:
        """Stop moving and hold the current width."""
        ...


@runtime_checkable
class TactileSensor(Protocol):
    """A tactile camera (GelSight-type) delivering RGB frames of a fixed size."""

    @property
    def frame_shape(self) -> tuple[int, int]:
        """(height, width) of the frames in pixels."""
        ...

    def read_frame(self) -> TactileFrame:
        """The newest frame (it may be the same one as last time: check ``seq``)."""
        ...


@runtime_checkable
class Encoder(Protocol):
    """Turns one raw tactile image into an embedding f of length ``embedding_dim`` (float64)."""

    @property
    def embedding_dim(self) -> int:
        """M, the length of the embedding."""
        ...

    def encode(self, image: NDArray[np.uint8]) -> NDArray[np.float64]:
        """Embedding of one uint8 RGB image (H, W, 3)."""
        ...


@runtime_checkable
class Controller(Protocol):
    """A grasp controller: one width command per tick from one observation.

    ``reset`` starts an episode (``seed`` fixes any randomness); ``step`` must be deterministic
    given the seed and the observations, and must never raise for bad observations (return a
    safe command instead) except for programming errors.
    """

    @property
    def name(self) -> str:
        """Short name used on the command line and in reports ("letac", "mpc", "pd", ...)."""
        ...

    @property
    def rate_hz(self) -> float:
        """Control rate the controller was designed for."""
        ...

    def reset(self, gripper: GripperState, seed: int | None = None) -> None:
        """Start a new episode from the given gripper state."""
        ...

    def step(self, observation: Observation) -> WidthCommand:
        """The next width command."""
        ...


@runtime_checkable
class PlanningController(Protocol):
    """A controller that plans over a horizon (the MPCs): it can say what it planned last tick.

    Optional beside :class:`Controller`; the control loop records the plan of every tick the
    controller was asked (``TickRecord.plan``) and the Rerun view draws it.
    """

    def planned_trajectory(self) -> PlannedTrajectory | None:
        """The plan of the last :meth:`Controller.step` (None when it did not plan: approach, hold)."""
        ...
