"""`letac tactile view` on a recorded video of simulated GelSight frames: the picture, the MP4,
and a health line whose frame count is the video's."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import cv2


def _letac(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "letac.cli.main", *args], capture_output=True, text=True, timeout=300
    )


def test_view_of_a_video_writes_the_overlay_and_a_health_line(tmp_path: Path) -> None:
    ep = tmp_path / "ep"
    made = _letac(
        "sim", "episode", "--object", "tomato", "--trajectory", "hold", "--duration", "1.0", "--out", str(ep)
    )
    assert made.returncode == 0, made.stderr
    video = ep / "frames.mp4"
    cap = cv2.VideoCapture(str(video))
    n_video = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    h, w = int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)), int(cap.get(cv2.CAP_PROP_FRAME_WIDTH))
    cap.release()

    png = tmp_path / "view.png"
    out = _letac("tactile", "view", "--sensor", f"video:{video}", "--seconds", "60", "--out", str(png))
    assert out.returncode == 0, out.stderr
    health = re.match(
        r"sensor: [\d.]+ frames/s \((\d+) in [\d.]+ s\), dropped (\d+), repeated \d+, markers lost on (\d+)",
        out.stdout,
    )
    assert health is not None, out.stdout
    assert int(health.group(1)) == n_video - 1  # every frame after the reference, video read to its end
    picture = cv2.imread(str(png))
    assert picture is not None and picture.shape[1] == 3 * 2 * w  # markers | contact | difference, x2
    assert picture.shape[0] > 2 * h

    mp4 = tmp_path / "view.mp4"
    out = _letac("tactile", "view", "--sensor", f"video:{video}", "--seconds", "60", "--out", str(mp4))
    assert out.returncode == 0, out.stderr
    assert int(cv2.VideoCapture(str(mp4)).get(cv2.CAP_PROP_FRAME_COUNT)) == n_video - 1
    again = _letac("tactile", "view", "--sensor", f"video:{video}", "--out", str(mp4))
    assert again.returncode == 2 and "--force" in again.stderr
    bad = _letac("tactile", "view", "--sensor", f"video:{video}", "--out", str(tmp_path / "v.gif"))
    assert bad.returncode == 2 and ".png or .mp4" in bad.stderr


def test_the_health_line_reports_the_cameras_exposure() -> None:
    """A camera that reports its exposure (as a UVC device does through OpenCV) shows it in the
    health line; a video file reports none."""
    from letac.runtime.live_view import live_view
    from letac.tactile.render import SimulatedGelSight
    from letac.types import TactileFrame

    sim = SimulatedGelSight()

    class _Camera:
        exposure = 156.0  # V4L2 units of 100 us: 15.6 ms
        frame_shape = sim.frame_shape

        def __init__(self) -> None:
            self.seq = 0

        def read_frame(self) -> TactileFrame:
            self.seq += 1
            if self.seq > 4:
                from letac.errors import DeviceError

                raise DeviceError("end of the recording")
            return sim.render(None, seq=self.seq)

    ticks = iter(range(100))
    health = live_view(_Camera(), 50.0, lambda *_: None, stop_at_end=True, clock=lambda: float(next(ticks)))
    assert health.exposure == 156.0
    assert "exposure 156" in health.line()
    assert health.frames == 3
