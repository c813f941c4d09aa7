"""One episode on real devices: ``open_gripper(url)``, ``open_sensor(spec)`` (letac.hardware),
a WallClock, the perception stream, a controller, :func:`letac.runtime.loop.run_episode`.

``dry_run`` reads the devices and runs the whole loop but sends no command to the gripper (the
records show what would have been sent). The gripper is stopped and both devices are closed when
the episode ends, fails or is interrupted.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from letac.clock import WallClock
from letac.config import require, to_mapping
from letac.control.registry import make_controller
from letac.runtime.loop import EpisodeRecord, TickObserver, run_episode
from letac.runtime.safety import SafetyLimits
from letac.runtime.watchdog import WatchdogConfig
from letac.types import GripperState, WidthCommand

__all__ = ["DryRunGripper", "HardwareRunSpec", "run_hardware_episode"]


@dataclass(frozen=True)
class HardwareRunSpec:
    """Devices, controller and limits of a hardware episode (force guard in N: well below the
    WSG 50's 80 N, since real objects break)."""

    gripper_url: str
    sensor_spec: str
    controller: str
    duration_s: float = 20.0
    rate_hz: float | None = None
    preset: str = "paper"
    dry_run: bool = False
    force_max_n: float = 40.0
    keep_frames_every: int = 0

    def __post_init__(self) -> None:
        require(self.duration_s > 0.0, "duration_s must be > 0")
        require(self.force_max_n > 0.0, "force_max_n must be > 0")
        require(self.keep_frames_every >= 0, "keep_frames_every must be >= 0")


class DryRunGripper:
    """Reads a real gripper, swallows commands (kept in ``commands``)."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.commands: list[WidthCommand] = []

    def read_state(self) -> GripperState:
        """The real gripper's state."""
        state: GripperState = self.inner.read_state()
        return state

    def command(self, command: WidthCommand) -> None:
        """Record, do not send."""
        self.commands.append(command)

    def stop(self) -> None:
        """Nothing to stop: nothing was sent."""


def run_hardware_episode(
    spec: HardwareRunSpec, *, model: Any | None = None, on_tick: TickObserver | None = None
) -> EpisodeRecord:
    """Run one episode on the devices; ``model`` as for ``make_controller('letac', model=...)``
    (``"standin"`` builds the stand-in from the sensor's first frame); ``on_tick`` sees every tick
    as it happens (e.g. a Rerun logger)."""
    from letac.hardware import open_gripper, open_sensor
    from letac.tactile.features import TactileFeatureStream

    sensor = open_sensor(spec.sensor_spec)
    gripper: Any = None
    try:
        gripper = open_gripper(spec.gripper_url)
        device: Any = DryRunGripper(gripper) if spec.dry_run else gripper
        reference = sensor.read_frame().image
        if spec.controller == "letac" and isinstance(model, str) and model == "standin":
            from letac.control.standin import standin_model

            model = standin_model(reference)
        controller = make_controller(spec.controller, model=model, preset=spec.preset)
        safety = SafetyLimits(force_max_n=spec.force_max_n)
        meta = {
            "sim": False,
            "gripper": spec.gripper_url,
            "sensor": spec.sensor_spec,
            "dry_run": spec.dry_run,
            "spec": to_mapping(spec),
            "safety": to_mapping(safety),
        }
        recorded = spec.sensor_spec.split(":", 1)[0] in ("video", "replay")
        watchdog = WatchdogConfig(frame_clock_shared=not recorded)
        return run_episode(
            controller,
            device,
            sensor,
            WallClock(),
            features=TactileFeatureStream(),
            duration_s=spec.duration_s,
            rate_hz=spec.rate_hz,
            safety=safety,
            watchdog=watchdog,
            reference_image=reference,
            keep_frames_every=spec.keep_frames_every,
            meta=meta,
            on_tick=on_tick,
        )
    finally:
        if gripper is not None:
            try:
                if not spec.dry_run:
                    gripper.stop()
            finally:
                gripper.close()
        sensor.close()
