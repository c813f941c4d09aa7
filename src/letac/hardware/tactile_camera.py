"""Tactile camera sources behind :class:`letac.interfaces.TactileSensor`.

* :class:`OpenCVTactileCamera` reads a UVC camera (a GelSight Mini is one) by index, by device
  path or by its ``/dev/v4l/by-id`` name, or a video file, through OpenCV.
* :class:`ReplayTactileSensor` plays saved frames: a sequence of arrays, an image folder, or a
  data set with the ``GraspDataset`` shape (``records`` + ``image(i)``).

Every frame goes through the GelSight Mini conventions (:func:`gelsight_mini_crop`): a border
of ``crop_fraction`` (15 %) of the height and width is cut from each side, where the gel's edge
and the housing show, and the rest is resized to 320 x 240 (width x height); frames are RGB
uint8. Timestamps are seconds: for a live camera the injected clock's time at capture, for a
video file its presentation time, for a replay the given timestamps or ``seq / fps``.

Dropped frames: a live camera delivers about ``fps`` frames per second; a gap between
consecutive capture times longer than 1.5 periods counts ``round(gap * fps) - 1`` frames as
dropped (:class:`DropCounter`). Frames captured but replaced by a newer one before the consumer
read them are counted separately as ``frames_skipped`` (the consumer ran slower than the camera).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from letac.clock import WallClock
from letac.config import require
from letac.errors import DataError, DeviceError, InputError
from letac.interfaces import Clock
from letac.types import TactileFrame

__all__ = [
    "BY_ID_DIR",
    "CameraConfig",
    "CameraStats",
    "DropCounter",
    "OpenCVTactileCamera",
    "ReplayTactileSensor",
    "find_gelsight_devices",
    "gelsight_mini_crop",
    "resolve_camera_device",
]

BY_ID_DIR = Path("/dev/v4l/by-id")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


@dataclass(frozen=True)
class CameraConfig:
    """How raw camera frames become tactile frames.

    ``crop_fraction`` of the height and of the width is removed from each side (0.15: the
    GelSight Mini convention); the rest is resized to ``width_px`` x ``height_px``. ``fps`` is
    the nominal frame rate (GelSight Mini: about 25), used for drop detection and replay pacing.
    ``capture_width_px``/``capture_height_px`` ask the camera for a capture mode (None: keep its
    default).
    """

    crop_fraction: float = 0.15
    width_px: int = 320
    height_px: int = 240
    fps: float = 25.0
    capture_width_px: int | None = None
    capture_height_px: int | None = None

    def __post_init__(self) -> None:
        require(
            0.0 <= self.crop_fraction < 0.5, f"crop_fraction must be in [0, 0.5), got {self.crop_fraction}"
        )
        require(self.width_px > 0 and self.height_px > 0, "width_px and height_px must be > 0")
        require(math.isfinite(self.fps) and self.fps > 0.0, f"fps must be > 0, got {self.fps}")


@dataclass(frozen=True)
class CameraStats:
    """Counters of a tactile source: captured, delivered (new frames read), dropped, skipped."""

    frames_captured: int
    frames_delivered: int
    frames_dropped: int
    frames_skipped: int
    frames_repeated: int


def gelsight_mini_crop(
    image: NDArray[np.uint8], crop_fraction: float = 0.15, size_px: tuple[int, int] = (240, 320)
) -> NDArray[np.uint8]:
    """Cut ``crop_fraction`` of each dimension from every side, resize to ``size_px`` (H, W).

    Works on any channel order (it neither swaps nor mixes channels). Area interpolation when
    shrinking, linear when enlarging.
    """
    import cv2

    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise InputError(f"expected a uint8 (H, W, 3) image, got {image.dtype} {image.shape}")
    h, w = image.shape[:2]
    dy, dx = round(h * crop_fraction), round(w * crop_fraction)
    cropped = image[dy : h - dy, dx : w - dx]
    out_h, out_w = size_px
    if cropped.shape[:2] == (out_h, out_w):
        return np.ascontiguousarray(cropped)
    shrinking = cropped.shape[0] >= out_h and cropped.shape[1] >= out_w
    interp = cv2.INTER_AREA if shrinking else cv2.INTER_LINEAR
    return np.asarray(cv2.resize(cropped, (out_w, out_h), interpolation=interp), dtype=np.uint8)


class DropCounter:
    """Counts frames missing from a stream of capture times at a nominal ``fps``."""

    def __init__(self, fps: float, tolerance: float = 1.5) -> None:
        if not (math.isfinite(fps) and fps > 0):
            raise InputError(f"fps must be > 0, got {fps}")
        self.period_s = 1.0 / fps
        self.tolerance = tolerance
        self.dropped = 0
        self._last_s: float | None = None

    def update(self, t_s: float) -> int:
        """Record a capture at ``t_s``; returns how many frames went missing just before it."""
        missing = 0
        if self._last_s is not None:
            gap_s = t_s - self._last_s
            if gap_s > self.tolerance * self.period_s:
                missing = max(0, round(gap_s / self.period_s) - 1)
        self._last_s = t_s
        self.dropped += missing
        return missing


def find_gelsight_devices(by_id_dir: Path = BY_ID_DIR) -> list[Path]:
    """``/dev/v4l/by-id`` entries whose name mentions GelSight (sorted; index0 nodes first)."""
    if not by_id_dir.is_dir():
        return []
    found = [p for p in by_id_dir.iterdir() if "gelsight" in p.name.lower()]
    return sorted(found, key=lambda p: (not p.name.endswith("index0"), p.name))


def resolve_camera_device(device: str, by_id_dir: Path = BY_ID_DIR) -> int | str:
    """Turn a device spec into what ``cv2.VideoCapture`` takes.

    ``"0"`` -> 0 (index); ``"/dev/video2"`` -> the path; a ``/dev/v4l/by-id`` path or a bare
    by-id name -> the ``/dev/videoN`` it links to; ``"gelsight"`` -> the first GelSight device.
    """
    text = device.strip()
    if text.isdigit():
        return int(text)
    if text.lower() == "gelsight":
        found = find_gelsight_devices(by_id_dir)
        if not found:
            raise DeviceError(
                f"no GelSight camera under {by_id_dir}; plug it in, or give its index (uvc:0) or path"
            )
        return str(found[0].resolve())
    path = Path(text)
    if not path.is_absolute():
        path = by_id_dir / text
    if not path.exists():
        raise DeviceError(f"camera device {text!r} not found (looked for {path}); list {by_id_dir} for names")
    return str(path.resolve())


class _Capture(Protocol):
    def isOpened(self) -> bool: ...
    def read(self) -> tuple[bool, Any]: ...
    def get(self, prop: int) -> float: ...
    def set(self, prop: int, value: float) -> bool: ...
    def release(self) -> None: ...


class OpenCVTactileCamera:
    """A tactile camera or video file read through OpenCV (satisfies ``TactileSensor``).

    ``source``: camera index, device path (``/dev/video2``, ``/dev/v4l/by-id/...``) or video file.
    Live cameras are read by a grabber thread that keeps only the newest frame, so
    :meth:`read_frame` never blocks longer than ``timeout_s`` and returns the freshest image (the
    same one again, same ``seq``, if no new frame came). A video file is read frame by frame, one
    new frame per :meth:`read_frame` (``loop`` restarts it at the end; otherwise the end raises
    :class:`~letac.errors.DeviceError`); with ``realtime`` it plays at its own frame rate instead
    and :meth:`read_frame` returns the frame due now.
    """

    def __init__(
        self,
        source: int | str | Path,
        config: CameraConfig | None = None,
        *,
        clock: Clock | None = None,
        is_file: bool | None = None,
        loop: bool = False,
        realtime: bool = False,
        timeout_s: float = 2.0,
    ) -> None:
        import cv2

        self.config = config if config is not None else CameraConfig()
        self._clock: Clock = clock if clock is not None else WallClock(spin_s=0.0)
        self._source = str(source) if isinstance(source, Path) else source
        if is_file is None:
            is_file = (
                isinstance(self._source, str)
                and Path(self._source).is_file()
                and not (self._source.startswith("/dev/"))
            )
        self.is_file = is_file
        self.loop = loop
        self.realtime = realtime
        self.timeout_s = timeout_s
        if is_file and not Path(str(self._source)).is_file():
            raise DeviceError(f"video file {self._source} not found; check the path")
        cap: _Capture = cv2.VideoCapture(self._source)
        if not cap.isOpened():
            raise DeviceError(
                f"cannot open camera/video {self._source!r}; check the device (ls /dev/v4l/by-id), "
                "permissions (group 'video') and that no other program holds it"
            )
        if not is_file:
            if self.config.capture_width_px is not None:
                cap.set(cv2.CAP_PROP_FRAME_WIDTH, self.config.capture_width_px)
            if self.config.capture_height_px is not None:
                cap.set(cv2.CAP_PROP_FRAME_HEIGHT, self.config.capture_height_px)
        self._cap = cap
        file_fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
        self.source_fps = file_fps if is_file and file_fps > 0 else self.config.fps
        self._lock = threading.Condition()
        self._latest: TactileFrame | None = None
        self._captured = 0
        self._delivered = 0
        self._skipped = 0
        self._repeated = 0
        self._last_seq = -1
        self._drops = DropCounter(self.source_fps)
        self._error: str | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._t0_s: float | None = None
        self._loop_offset_s = 0.0
        self._last_file_time_s = 0.0
        if not is_file or realtime:
            self._thread = threading.Thread(target=self._grab_loop, name="tactile-camera", daemon=True)
            self._thread.start()

    # ------------------------------------------------------------------ TactileSensor
    @property
    def frame_shape(self) -> tuple[int, int]:
        """(height, width) of the delivered frames."""
        return (self.config.height_px, self.config.width_px)

    def read_frame(self) -> TactileFrame:
        """The newest frame (live camera / realtime file) or the next frame (file)."""
        if self._thread is None:
            frame = self._read_next_file_frame()
            with self._lock:
                self._captured += 1
                self._delivered += 1
            return frame
        deadline = time.monotonic() + self.timeout_s
        with self._lock:
            while self._latest is None:
                if self._error is not None:
                    raise DeviceError(self._error)
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise DeviceError(
                        f"no frame from {self._source!r} within {self.timeout_s:.1f} s; check the camera "
                        "cable and that it streams (e.g. with guvcview)"
                    )
                self._lock.wait(remaining)
            frame = self._latest
            if self._error is not None and frame.seq == self._last_seq:
                raise DeviceError(self._error)
            if frame.seq == self._last_seq:
                self._repeated += 1
            else:
                if self._last_seq >= 0:
                    self._skipped += max(0, frame.seq - self._last_seq - 1)
                self._delivered += 1
                self._last_seq = frame.seq
            return frame

    # ------------------------------------------------------------------ extras
    @property
    def exposure(self) -> float | None:
        """The camera's exposure as its driver reports it (OpenCV ``CAP_PROP_EXPOSURE``: on
        V4L2 the manual exposure time in units of 100 us; other backends use their own units),
        for the health line of ``letac tactile view``; None for a video file, or where the driver
        reports nothing (0 or not finite)."""
        if self.is_file:
            return None
        import cv2

        value = float(self._cap.get(cv2.CAP_PROP_EXPOSURE))
        return value if math.isfinite(value) and value != 0.0 else None

    def stats(self) -> CameraStats:
        """Counters since opening (see the module docstring)."""
        with self._lock:
            return CameraStats(
                frames_captured=self._captured,
                frames_delivered=self._delivered,
                frames_dropped=self._drops.dropped,
                frames_skipped=self._skipped,
                frames_repeated=self._repeated,
            )

    def close(self) -> None:
        """Stop the grabber thread and release the device."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self._cap.release()

    def __enter__(self) -> OpenCVTactileCamera:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ internals
    def _convert(self, raw: Any) -> NDArray[np.uint8]:
        import cv2

        image = np.asarray(raw)
        if image.ndim == 2:
            image = cv2.cvtColor(image, cv2.COLOR_GRAY2RGB)
        else:
            image = cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
        cfg = self.config
        return gelsight_mini_crop(
            np.asarray(image, dtype=np.uint8), cfg.crop_fraction, (cfg.height_px, cfg.width_px)
        )

    def _read_raw_file(self) -> tuple[Any, float]:
        """Next raw frame of the file and its presentation time in s (restarting when looping)."""
        import cv2

        ok, raw = self._cap.read()
        if not ok and self.loop:
            self._loop_offset_s = self._last_file_time_s + 1.0 / self.source_fps
            self._cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
            ok, raw = self._cap.read()
        if not ok:
            raise DeviceError(
                f"end of video {self._source} reached; pass loop=True (video:FILE?loop=1) to repeat"
            )
        t_s = self._loop_offset_s + float(self._cap.get(cv2.CAP_PROP_POS_MSEC)) / 1000.0
        self._last_file_time_s = t_s
        return raw, t_s

    def _read_next_file_frame(self) -> TactileFrame:
        raw, t_s = self._read_raw_file()
        self._drops.update(t_s)
        seq = self._captured
        return TactileFrame(image=self._convert(raw), time_s=t_s, seq=seq)

    def _publish(self, image: NDArray[np.uint8], t_s: float) -> None:
        with self._lock:
            self._drops.update(t_s)
            self._latest = TactileFrame(image=image, time_s=t_s, seq=self._captured)
            self._captured += 1
            self._lock.notify_all()

    def _grab_loop(self) -> None:
        try:
            if self.is_file:
                self._play_file()
            else:
                while not self._stop.is_set():
                    ok, raw = self._cap.read()
                    t_s = self._clock.now_s()
                    if not ok:
                        raise DeviceError(
                            f"camera {self._source!r} stopped delivering frames; check the cable"
                        )
                    self._publish(self._convert(raw), t_s)
        except DeviceError as exc:
            with self._lock:
                self._error = str(exc)
                self._lock.notify_all()

    def _play_file(self) -> None:
        start_s = time.monotonic()
        while not self._stop.is_set():
            raw, t_s = self._read_raw_file()
            delay = start_s + t_s - time.monotonic()
            if delay > 0 and self._stop.wait(delay):
                return
            self._publish(self._convert(raw), t_s)


class _DatasetLike(Protocol):
    @property
    def records(self) -> Sequence[Any]: ...

    def image(self, index: int) -> NDArray[np.uint8]: ...


class ReplayTactileSensor:
    """Plays saved frames as a ``TactileSensor``.

    ``frames``: a sequence of uint8 (H, W, 3) RGB arrays, or an image folder (files sorted by
    name, loaded lazily). Frames of another size than ``frame_size_px`` (H, W) are cropped by
    ``crop_fraction`` and resized; with the default ``crop_fraction`` 0 only resized (saved
    frames are normally cropped already). Without a ``clock`` each :meth:`read_frame` returns the
    next frame; with one, the frame due at the clock's time at ``fps`` (a slow reader skips
    frames, counted in :meth:`stats`). ``timestamps_s`` (one per frame, increasing) replace
    ``seq / fps`` and feed the dropped-frame count. The end raises DeviceError unless ``loop``.
    """

    def __init__(
        self,
        frames: Sequence[NDArray[np.uint8]] | str | Path,
        *,
        fps: float = 25.0,
        timestamps_s: Sequence[float] | None = None,
        loop: bool = False,
        clock: Clock | None = None,
        frame_size_px: tuple[int, int] | None = None,
        crop_fraction: float = 0.0,
    ) -> None:
        if not (math.isfinite(fps) and fps > 0):
            raise InputError(f"fps must be > 0, got {fps}")
        self._paths: list[Path] | None = None
        self._arrays: Sequence[NDArray[np.uint8]] | None = None
        if isinstance(frames, str | Path):
            folder = Path(frames)
            if not folder.is_dir():
                raise DataError(f"replay folder {folder} not found; give a folder of image files")
            self._paths = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
            count = len(self._paths)
            self._source = str(folder)
        else:
            self._arrays = frames
            count = len(frames)
            self._source = "frames"
        if count == 0:
            raise InputError(f"nothing to replay in {self._source}; it holds no frames/images")
        if timestamps_s is not None:
            ts = np.asarray(timestamps_s, dtype=np.float64)
            if ts.shape != (count,) or not np.all(np.isfinite(ts)) or np.any(np.diff(ts) <= 0):
                raise InputError(f"timestamps_s must be {count} increasing finite values")
            self._timestamps: NDArray[np.float64] | None = ts
        else:
            self._timestamps = None
        self._count = count
        self.fps = fps
        self.loop = loop
        self._clock = clock
        self._t0_s: float | None = None
        self.crop_fraction = crop_fraction
        first = self._load(0)
        self._size = frame_size_px if frame_size_px is not None else (first.shape[0], first.shape[1])
        self._index = 0
        self._last_seq = -1
        self._last_frame: TactileFrame | None = None
        self._drops = DropCounter(fps)
        self._delivered = 0
        self._skipped = 0
        self._repeated = 0

    @classmethod
    def from_dataset(
        cls, dataset: _DatasetLike, trial_id: str | None = None, **kwargs: Any
    ) -> ReplayTactileSensor:
        """Replay the frames of one trial (or all) of a ``GraspDataset``-shaped object."""
        indices = [
            i
            for i, rec in enumerate(dataset.records)
            if trial_id is None or getattr(rec, "trial_id", None) == trial_id
        ]
        if not indices:
            raise InputError(f"trial {trial_id!r} has no frames in this data set; check dataset.trial_ids()")
        return cls(_LazyImages(dataset, indices), **kwargs)

    def __len__(self) -> int:
        return self._count

    @property
    def frame_shape(self) -> tuple[int, int]:
        """(height, width) of the delivered frames."""
        return self._size

    def _load(self, index: int) -> NDArray[np.uint8]:
        if self._paths is not None:
            import cv2

            raw = cv2.imread(str(self._paths[index]), cv2.IMREAD_COLOR)
            if raw is None:
                raise InputError(f"cannot read image {self._paths[index]}; is it a valid image file?")
            image = np.asarray(cv2.cvtColor(raw, cv2.COLOR_BGR2RGB), dtype=np.uint8)
        else:
            assert self._arrays is not None
            image = np.asarray(self._arrays[index])
        if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
            raise InputError(
                f"replay frame {index} is {image.dtype} {image.shape}; expected uint8 (H, W, 3) RGB"
            )
        return image

    def _time_of(self, seq: int) -> float:
        lap, index = divmod(seq, self._count)
        if self._timestamps is None:
            return seq / self.fps
        span = self._timestamps[-1] - self._timestamps[0] + 1.0 / self.fps
        return float(self._timestamps[index] - self._timestamps[0] + lap * span)

    def _seq_due(self) -> int:
        assert self._clock is not None
        now = self._clock.now_s()
        if self._t0_s is None:
            self._t0_s = now
        elapsed = now - self._t0_s
        if self._timestamps is None:
            return math.floor(elapsed * self.fps + 1e-9)
        rel = self._timestamps - self._timestamps[0]
        span = float(rel[-1]) + 1.0 / self.fps
        lap, within = divmod(elapsed, span) if self.loop else (0.0, elapsed)
        return int(lap) * self._count + int(np.searchsorted(rel, within + 1e-9, side="right")) - 1

    def read_frame(self) -> TactileFrame:
        """The next frame (no clock) or the one due now (with a clock)."""
        seq = self._index if self._clock is None else self._seq_due()
        if seq >= self._count and not self.loop:
            raise DeviceError(
                f"end of replay {self._source} reached after {self._count} frames; pass loop=True"
            )
        if seq == self._last_seq and self._last_frame is not None:
            self._repeated += 1
            return self._last_frame
        image = self._load(seq % self._count)
        if image.shape[:2] != self._size:
            image = gelsight_mini_crop(image, self.crop_fraction, self._size)
        t_s = self._time_of(seq)
        self._drops.update(t_s)
        if self._last_seq >= 0:
            self._skipped += max(0, seq - self._last_seq - 1)
        frame = TactileFrame(image=image, time_s=t_s, seq=seq)
        self._last_seq = seq
        self._last_frame = frame
        self._index = seq + 1
        self._delivered += 1
        return frame

    def stats(self) -> CameraStats:
        """Counters since the start (``frames_dropped`` from gaps in ``timestamps_s``)."""
        return CameraStats(
            frames_captured=self._delivered + self._skipped,
            frames_delivered=self._delivered,
            frames_dropped=self._drops.dropped,
            frames_skipped=self._skipped,
            frames_repeated=self._repeated,
        )

    def close(self) -> None:
        """Nothing to release (kept for symmetry with the camera)."""


class _LazyImages(Sequence[NDArray[np.uint8]]):
    """A sequence view of selected images of a data set, loaded on access."""

    def __init__(self, dataset: _DatasetLike, indices: list[int]) -> None:
        self._dataset = dataset
        self._indices = indices

    def __len__(self) -> int:
        return len(self._indices)

    def __getitem__(self, index: int) -> NDArray[np.uint8]:  # type: ignore[override]
        return self._dataset.image(self._indices[index])
