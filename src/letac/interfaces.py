"""Protocols for the parts that can be swapped: devices, controllers, encoders and clocks.

Simulated and real implementations both satisfy these; code above L1 depends only on them
(DESIGN.md rule 4). Randomness and time are injected (rule 5).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol, TypeAlias, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from letac.types import (
    GripperState,
    Observation,
    PlannedTrajectory,
    TactileFeatures,
    TactileFrame,
    WidthCommand,
)

__all__ = [
    "Clock",
    "Controller",
    "ControllerDiagnostics",
    "Encoder",
    "FeatureSource",
    "Gripper",
    "PlanningController",
    "ReferenceController",
    "TactileSensor",
]

#: A controller's own figures for its last tick, by name with the unit in it (``qp_us``,
#: ``encode_ms``, ...). Scalars are recorded per tick (``TickRecord.diagnostics``); a controller
#: may add arrays (e.g. a planned trajectory, mm) under new names: the loop's records keep the
#: scalars, callers read the rest.
ControllerDiagnostics: TypeAlias = Mapping[str, float | NDArray[np.float64]]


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
class FeatureSource(Protocol):
    """Perception for the control loop: tactile features of each new frame against a no-contact
    reference (``letac.tactile.features.TactileFeatureStream``)."""

    def reset(self, reference_image: NDArray[np.uint8]) -> None:
        """Take a no-contact reference frame (uint8 RGB, H x W x 3)."""
        ...

    def update(self, image: NDArray[np.uint8], time_s: float = 0.0) -> TactileFeatures:
        """Features of one frame taken at ``time_s`` (s)."""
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

    @property
    def uses_tactile(self) -> bool:
        """Whether it reads frames and features (then the watchdog holds on frame problems; the
        others get ``frame=None``)."""
        ...

    @property
    def fallback_count(self) -> int:
        """Ticks this episode on which it held on its own (e.g. its solver failed)."""
        ...

    def diagnostics(self) -> ControllerDiagnostics:
        """Its own figures for the last tick (empty if it has none)."""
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


@runtime_checkable
class ReferenceController(Protocol):
    """A controller whose perception needs the sensor's no-contact frame (e.g. LeTac-MPC with a
    difference-input model). Optional beside :class:`Controller`; the control loop gives it the
    episode's reference (the one its feature stream gets) before the first tick."""

    def set_reference(self, image: NDArray[np.uint8]) -> None:
        """Take the sensor's no-contact frame (uint8 RGB, H x W x 3)."""
        ...
