"""Tactile camera sources on real files: a video written with OpenCV, PNG folders, arrays.

Frames carry a red border (15 % of each side) around a green field whose blue level encodes the
frame index, so the crop, the colour order (BGR on disk, RGB out) and the frame order can all be
checked from the pixels.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import cv2
import numpy as np
import pytest

from letac.errors import DataError, DeviceError, InputError
from letac.hardware import open_sensor, parse_sensor_spec
from letac.hardware.tactile_camera import (
    CameraConfig,
    DropCounter,
    OpenCVTactileCamera,
    ReplayTactileSensor,
    find_gelsight_devices,
    gelsight_mini_crop,
    resolve_camera_device,
)
from letac.interfaces import TactileSensor

RAW_H, RAW_W = 300, 400
N_FRAMES = 12
FPS = 25.0


def raw_frame_bgr(index: int) -> np.ndarray:
    frame = np.zeros((RAW_H, RAW_W, 3), np.uint8)
    frame[:] = (0, 0, 255)  # BGR red border
    dy, dx = int(RAW_H * 0.15), int(RAW_W * 0.15)
    frame[dy : RAW_H - dy, dx : RAW_W - dx] = (20 * index, 160, 0)  # BGR: blue level = 20 * index
    return frame


@pytest.fixture
def video_file(tmp_path: Path) -> Path:
    path = tmp_path / "tactile.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), FPS, (RAW_W, RAW_H))
    assert writer.isOpened()
    for i in range(N_FRAMES):
        writer.write(raw_frame_bgr(i))
    writer.release()
    return path


def test_crop_convention_removes_the_border_and_resizes() -> None:
    out = gelsight_mini_crop(cv2.cvtColor(raw_frame_bgr(3), cv2.COLOR_BGR2RGB))
    assert out.shape == (240, 320, 3) and out.dtype == np.uint8
    assert out[..., 0].max() == 0  # no red left anywhere
    assert np.all(out[..., 1] == 160) and np.all(out[..., 2] == 60)
    uncropped = gelsight_mini_crop(cv2.cvtColor(raw_frame_bgr(3), cv2.COLOR_BGR2RGB), crop_fraction=0.0)
    assert uncropped[0, 0, 0] == 255  # the border is still there without the crop
    with pytest.raises(InputError):
        gelsight_mini_crop(np.zeros((10, 10), np.uint8))


def test_video_file_source_frames_timestamps_and_end(video_file: Path) -> None:
    with OpenCVTactileCamera(video_file, CameraConfig(), is_file=True) as cam:
        assert isinstance(cam, TactileSensor)
        assert cam.frame_shape == (240, 320)
        frames = [cam.read_frame() for _ in range(N_FRAMES)]
        with pytest.raises(DeviceError, match="end of video"):
            cam.read_frame()
        stats = cam.stats()
    assert [f.seq for f in frames] == list(range(N_FRAMES))
    assert [f.time_s for f in frames] == pytest.approx([i / FPS for i in range(N_FRAMES)], abs=1e-6)
    for i, frame in enumerate(frames):
        image = frame.image
        assert image.shape == (240, 320, 3) and image.dtype == np.uint8
        centre = image[40:200, 40:280].reshape(-1, 3).mean(axis=0)
        assert centre[0] < 8  # red channel: the border was cropped away (JPEG keeps it near 0)
        assert centre[1] == pytest.approx(160, abs=6)
        assert centre[2] == pytest.approx(20 * i, abs=6)  # BGR on disk became RGB: index order kept
    assert stats.frames_captured == N_FRAMES and stats.frames_delivered == N_FRAMES
    assert stats.frames_dropped == 0 and stats.frames_skipped == 0


def test_video_file_loops_with_increasing_time(video_file: Path) -> None:
    sensor = open_sensor(f"video:{video_file}?loop=1&size=160x120")
    try:
        frames = [sensor.read_frame() for _ in range(N_FRAMES + 3)]
    finally:
        sensor.close()
    assert frames[0].image.shape == (120, 160, 3)
    times = [f.time_s for f in frames]
    assert all(b > a for a, b in itertools.pairwise(times))
    assert times[N_FRAMES] == pytest.approx(N_FRAMES / FPS, abs=1e-6)
    np.testing.assert_allclose(frames[N_FRAMES].image, frames[0].image, atol=0)


def test_video_realtime_playback_delivers_the_newest_frame(video_file: Path) -> None:
    with OpenCVTactileCamera(video_file, is_file=True, realtime=True, loop=True) as cam:
        first = cam.read_frame()
        again = cam.read_frame()
        import time

        time.sleep(0.25)  # about six frame periods
        later = cam.read_frame()
        stats = cam.stats()
    assert again.seq >= first.seq
    assert later.seq > first.seq
    assert stats.frames_repeated + stats.frames_delivered == 3
    assert stats.frames_skipped >= 1  # frames produced while nobody read were skipped, and counted


def test_missing_video_is_a_device_error(tmp_path: Path) -> None:
    with pytest.raises(DeviceError, match="not found"):
        open_sensor(f"video:{tmp_path / 'nope.mp4'}")


def test_drop_counter_counts_gaps() -> None:
    counter = DropCounter(fps=25.0)
    times = [0.0, 0.04, 0.08, 0.20, 0.24, 0.36]  # 0.08 -> 0.20 misses 2, 0.24 -> 0.36 misses 2
    missing = [counter.update(t) for t in times]
    assert missing == [0, 0, 0, 2, 0, 2]
    assert counter.dropped == 4


def test_replay_from_arrays_with_a_fake_clock_skips_and_counts() -> None:
    class FakeClock:
        def __init__(self) -> None:
            self.t = 10.0

        def now_s(self) -> float:
            return self.t

        def sleep_until(self, t_s: float) -> None:
            self.t = max(self.t, t_s)

    frames = [np.full((240, 320, 3), i, np.uint8) for i in range(10)]
    clock = FakeClock()
    replay = ReplayTactileSensor(frames, fps=10.0, clock=clock)
    assert replay.read_frame().seq == 0
    assert replay.read_frame().seq == 0  # same instant: same frame
    clock.t += 0.35  # frames 1 and 2 pass unread
    frame = replay.read_frame()
    assert frame.seq == 3 and frame.image[0, 0, 0] == 3 and frame.time_s == pytest.approx(0.3)
    stats = replay.stats()
    assert stats.frames_skipped == 2 and stats.frames_repeated == 1 and stats.frames_delivered == 2
    clock.t += 1.0
    with pytest.raises(DeviceError, match="end of replay"):
        replay.read_frame()


def test_replay_timestamps_with_gaps_count_drops() -> None:
    frames = [np.zeros((24, 32, 3), np.uint8) for _ in range(4)]
    replay = ReplayTactileSensor(frames, fps=25.0, timestamps_s=[0.0, 0.04, 0.16, 0.20])
    out = [replay.read_frame() for _ in range(4)]
    assert [f.time_s for f in out] == pytest.approx([0.0, 0.04, 0.16, 0.20])
    assert replay.stats().frames_dropped == 2
    with pytest.raises(InputError):
        ReplayTactileSensor(frames, timestamps_s=[0.0, 0.1, 0.1, 0.2])


def test_replay_image_folder_resizes_and_converts(tmp_path: Path) -> None:
    for i in range(3):
        cv2.imwrite(str(tmp_path / f"frame_{i:03d}.png"), raw_frame_bgr(i))
    (tmp_path / "notes.txt").write_text("not an image")
    replay = open_sensor(f"replay:{tmp_path}?crop=0.15")
    assert isinstance(replay, ReplayTactileSensor) and len(replay) == 3
    frames = [replay.read_frame() for _ in range(3)]
    for i, frame in enumerate(frames):
        assert frame.image.shape == (240, 320, 3)
        assert frame.image[..., 0].max() == 0  # PNG is lossless: exactly no red after the crop
        assert np.all(frame.image[..., 2] == 20 * i)
    with pytest.raises(DataError):
        ReplayTactileSensor(tmp_path / "absent")


def test_replay_from_a_dataset_shaped_object() -> None:
    class Rec:
        def __init__(self, trial_id: str) -> None:
            self.trial_id = trial_id

    class FakeDataset:
        def __init__(self) -> None:
            self.records = [Rec("a"), Rec("b"), Rec("a")]

        def image(self, index: int) -> np.ndarray:
            return np.full((24, 32, 3), index, np.uint8)

    replay = ReplayTactileSensor.from_dataset(FakeDataset(), trial_id="a")
    assert [replay.read_frame().image[0, 0, 0] for _ in range(2)] == [0, 2]
    with pytest.raises(InputError):
        ReplayTactileSensor.from_dataset(FakeDataset(), trial_id="zzz")


def test_device_resolution_by_id(tmp_path: Path) -> None:
    by_id = tmp_path / "by-id"
    by_id.mkdir()
    node = tmp_path / "video7"
    node.write_text("")
    (by_id / "usb-GelSight_GelSight_Mini_R0B_2BRA-video-index0").symlink_to(node)
    (by_id / "usb-Other_Camera-video-index0").symlink_to(node)
    assert find_gelsight_devices(by_id) == [by_id / "usb-GelSight_GelSight_Mini_R0B_2BRA-video-index0"]
    assert resolve_camera_device("usb-GelSight_GelSight_Mini_R0B_2BRA-video-index0", by_id) == str(node)
    assert resolve_camera_device(str(by_id / "usb-Other_Camera-video-index0"), by_id) == str(node)
    assert resolve_camera_device("gelsight", by_id) == str(node)
    assert resolve_camera_device("2", by_id) == 2
    with pytest.raises(DeviceError, match="not found"):
        resolve_camera_device("usb-Missing", by_id)
    with pytest.raises(DeviceError, match="no GelSight"):
        resolve_camera_device("gelsight", tmp_path / "empty")


def test_sensor_spec_parsing() -> None:
    spec = parse_sensor_spec("uvc:/dev/v4l/by-id/usb-X?crop=0.1&size=640x480&fps=30")
    assert spec["kind"] == "uvc" and spec["target"] == "/dev/v4l/by-id/usb-X"
    assert (spec["crop_fraction"], spec["width_px"], spec["height_px"], spec["fps"]) == (0.1, 640, 480, 30.0)
    assert parse_sensor_spec("video:a.mp4")["crop_fraction"] == 0.15
    assert parse_sensor_spec("replay:dir")["crop_fraction"] == 0.0
    for bad in (
        "camera:0",
        "uvc:",
        "uvc:0?bogus=1",
        "uvc:0?size=big",
        "video:a.mp4?loop=maybe",
        "uvc:0?crop=0.7",
    ):
        with pytest.raises(InputError):
            parse_sensor_spec(bad)
