"""A live look at a tactile sensor before a hardware grasp (``letac tactile view``).

Reads a sensor (``letac.hardware.open_sensor``: a UVC camera or a recorded video) for a number of
seconds, turns every new frame into the inspection picture (markers and their displacement
arrows, the contact mask, the difference image; :class:`letac.tactile.inspect.FrameInspector`,
from the first frame as the untouched reference) and hands each picture to a sink: a window, a
PNG refreshed in place, or an MP4. It also measures the sensor's health: the frame rate it
delivered, the frames it dropped or repeated, the frames whose markers could not be tracked.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from letac.errors import DeviceError
from letac.interfaces import TactileSensor
from letac.tactile.inspect import FrameInspector
from letac.types import TactileFeatures

__all__ = ["SensorHealth", "live_view"]


@dataclass(frozen=True)
class SensorHealth:
    """What a view measured: new frames and the wall time they took (so frames/s), the sensor's
    own dropped / repeated counters (None where it keeps none), and the untrackable frames."""

    frames: int
    seconds: float
    dropped: int | None
    repeated: int | None
    invalid: int
    exposure: float | None = None

    @property
    def fps(self) -> float:
        """New frames per second of wall time."""
        return self.frames / self.seconds if self.seconds > 0 else float("nan")

    def line(self) -> str:
        """One line, e.g. ``sensor: 24.8 frames/s (124 in 5.0 s), dropped 0, repeated 3, ...``."""
        parts = [f"sensor: {self.fps:.1f} frames/s ({self.frames} in {self.seconds:.1f} s)"]
        parts.append(f"dropped {self.dropped if self.dropped is not None else 'n/a'}")
        parts.append(f"repeated {self.repeated if self.repeated is not None else 'n/a'}")
        parts.append(f"markers lost on {self.invalid}")
        parts.append(f"exposure {self.exposure:g}" if self.exposure is not None else "exposure n/a")
        return ", ".join(parts)


def live_view(
    sensor: TactileSensor,
    seconds: float,
    on_picture: Callable[[NDArray[np.uint8], TactileFeatures], None],
    *,
    stop_at_end: bool = False,
    clock: Callable[[], float] = time.monotonic,
) -> SensorHealth:
    """Inspect every new frame of ``sensor`` for ``seconds`` (wall time) and pass each picture on.

    The first frame is the reference: keep the gel untouched when the view starts.
    ``stop_at_end``: a recorded video that runs out ends the view instead of raising.
    """
    first = sensor.read_frame()
    inspector = FrameInspector(np.asarray(first.image, dtype=np.uint8))
    last_seq = first.seq
    frames = invalid = 0
    t0 = clock()
    while clock() - t0 < seconds:
        try:
            frame = sensor.read_frame()
        except DeviceError:
            if stop_at_end:
                break
            raise
        if frame.seq == last_seq:
            time.sleep(0.002)
            continue
        last_seq = frame.seq
        shown = inspector.inspect(f"#{frame.seq}", np.asarray(frame.image, dtype=np.uint8), frame.time_s)
        frames += 1
        invalid += 0 if shown.features.valid else 1
        on_picture(shown.picture, shown.features)
    elapsed = clock() - t0
    stats: Any = sensor.stats() if hasattr(sensor, "stats") else None
    exposure = getattr(sensor, "exposure", None)
    return SensorHealth(
        frames=frames,
        seconds=elapsed,
        dropped=int(stats.frames_dropped) if stats is not None else None,
        repeated=int(stats.frames_repeated) if stats is not None else None,
        invalid=invalid,
        exposure=float(exposure) if isinstance(exposure, int | float) else None,
    )
