"""Minimal deterministic devices for loop tests (the simulator has its own tests): a kinematic
gripper squeezing a linear-spring object, a sensor whose image darkens with squeeze, and a
feature stream reading c and d straight from the fake physics."""

from __future__ import annotations

import math

import numpy as np

from letac.types import GripperState, TactileFeatures, TactileFrame, WidthCommand

FRAME_HW = (48, 64)


class SpringObjectGripper:
    """A gripper that moves towards its goal at the commanded speed each ``advance``; an object of
    ``object_width_mm`` pushes back with ``stiffness_n_mm`` per mm of squeeze."""

    def __init__(
        self, width_mm: float = 60.0, object_width_mm: float | None = 40.0, stiffness_n_mm: float = 4.0
    ):
        self.width_mm = width_mm
        self.object_width_mm = object_width_mm
        self.stiffness_n_mm = stiffness_n_mm
        self.goal = WidthCommand(width_mm, 10.0)
        self.speed_mm_s = 0.0
        self.time_s = 0.0
        self.commands: list[WidthCommand] = []

    @property
    def squeeze_mm(self) -> float:
        if self.object_width_mm is None:
            return 0.0
        return max(0.0, self.object_width_mm - self.width_mm)

    def read_state(self) -> GripperState:
        return GripperState(
            self.time_s, self.width_mm, self.speed_mm_s, self.stiffness_n_mm * self.squeeze_mm
        )

    def command(self, command: WidthCommand) -> None:
        self.goal = command
        self.commands.append(command)

    def stop(self) -> None:
        self.goal = WidthCommand(self.width_mm, 1.0)

    def advance(self, dt_s: float) -> None:
        speed = self.goal.speed_mm_s or 10.0
        delta = self.goal.width_mm - self.width_mm
        step = math.copysign(min(abs(delta), speed * dt_s), delta)
        self.width_mm += step
        self.speed_mm_s = step / dt_s
        self.time_s += dt_s


class ShadingSensor:
    """Frames that darken in proportion to the squeeze (seq increments every read)."""

    def __init__(self, gripper: SpringObjectGripper, clock: object) -> None:
        self.gripper = gripper
        self.clock = clock
        self.seq = 0
        h, w = FRAME_HW
        self.reference = np.full((h, w, 3), 128, dtype=np.uint8)

    @property
    def frame_shape(self) -> tuple[int, int]:
        return FRAME_HW

    def read_frame(self) -> TactileFrame:
        self.seq += 1
        level = int(np.clip(128 - 20 * self.gripper.squeeze_mm, 0, 255))
        img = np.full_like(self.reference, level)
        return TactileFrame(image=img, time_s=self.clock.now_s(), seq=self.seq)  # type: ignore[attr-defined]


class SqueezeFeatures:
    """c grows 600 px per mm of squeeze; d follows an external load the test sets."""

    def __init__(self, gripper: SpringObjectGripper) -> None:
        self.gripper = gripper
        self.load_px = 0.0
        self.resets = 0

    def reset(self, reference_image: np.ndarray) -> None:
        self.resets += 1

    def update(self, image: np.ndarray, time_s: float = 0.0) -> TactileFeatures:
        return TactileFeatures(600.0 * self.gripper.squeeze_mm, self.load_px)


class SteppingClock:
    """A fake clock that advances the fake gripper on ``sleep_until`` (like SimClock does the world)."""

    def __init__(self, gripper: SpringObjectGripper, dt_s: float = 1e-3) -> None:
        self.gripper = gripper
        self.t = 0.0
        self.dt_s = dt_s

    def now_s(self) -> float:
        return self.t

    def sleep_until(self, t_s: float) -> None:
        while self.t < t_s - 1e-12:
            h = min(self.dt_s, t_s - self.t)
            self.gripper.advance(h)
            self.t += h
