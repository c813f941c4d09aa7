"""Pictures of an episode: a PNG of width, force and slip against time, and an MP4 of the frames.

matplotlib and imageio are imported inside the functions (importing this module stays cheap).
Both write atomically (temp file + rename) and refuse to overwrite unless ``force``.
"""

from __future__ import annotations

import io
import os
import tempfile
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from letac.config import atomic_write_bytes
from letac.errors import DataError, InputError
from letac.runtime.loop import EpisodeRecord
from letac.types import TactileFrame

__all__ = ["plot_episode", "write_frames_video"]


def _refuse(path: Path, force: bool) -> None:
    if path.exists() and not force:
        raise DataError(f"{path} exists; pass --force to overwrite or choose another --out")


def plot_episode(episode: EpisodeRecord, path: str | Path, *, force: bool = False, title: str = "") -> Path:
    """Three stacked panels: width (measured and sent), force reading (and true force if the
    simulator recorded it), slip (simulator) or marker signal d (hardware), against time."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    out = Path(path)
    _refuse(out, force)
    if not episode.ticks:
        raise InputError("episode has no ticks to plot")
    t = episode.column("time_s")
    t = t - t[0]
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True, constrained_layout=True)
    axes[0].plot(t, episode.column("width_mm"), label="measured")
    axes[0].plot(t, episode.column("sent_width_mm"), "--", lw=1, label="sent")
    axes[0].set_ylabel("width (mm)")
    axes[0].legend(loc="best", fontsize=8)
    axes[1].plot(t, episode.column("force_n"), lw=1, label="force reading")
    true_force = episode.column("world.true_force_n")
    if np.any(np.isfinite(true_force)):
        axes[1].plot(t, true_force, lw=1, label="true force")
    axes[1].set_ylabel("force (N)")
    axes[1].legend(loc="best", fontsize=8)
    slip = episode.column("world.slip_mm")
    if np.any(np.isfinite(slip)):
        axes[2].plot(t, slip, color="tab:red")
        axes[2].set_ylabel("slip (mm)")
    else:
        axes[2].plot(t, episode.column("marker_signal_px"), color="tab:purple")
        axes[2].set_ylabel("marker signal d (px)")
    held = episode.column("held") > 0.5
    if held.any():
        axes[0].plot(t[held], episode.column("sent_width_mm")[held], "x", color="k", ms=3, label="held")
    axes[2].set_xlabel("time (s)")
    fig.suptitle(title or f"{episode.controller} at {episode.rate_hz:g} Hz")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    atomic_write_bytes(out, buf.getvalue())
    return out


def write_frames_video(
    frames: Sequence[TactileFrame], path: str | Path, *, fps: float, force: bool = False
) -> Path:
    """MP4 (H.264 via imageio-ffmpeg) of the frames' images; sizes are padded to even numbers."""
    import imageio.v2 as imageio

    out = Path(path)
    _refuse(out, force)
    if not frames:
        raise InputError("no frames to write; run the episode with frames kept")
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.stem}.", suffix=out.suffix or ".mp4", dir=out.parent)
    os.close(fd)
    try:
        with imageio.get_writer(tmp, fps=fps, codec="libx264", macro_block_size=2, quality=7) as writer:
            for frame in frames:
                img = np.asarray(frame.image, dtype=np.uint8)
                h, w = img.shape[:2]
                if h % 2 or w % 2:
                    img = np.pad(img, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")
                writer.append_data(img)  # type: ignore[attr-defined]
        os.replace(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return out
