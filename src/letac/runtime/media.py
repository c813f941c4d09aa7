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
from typing import Any

import numpy as np
from numpy.typing import NDArray

from letac.config import atomic_write_bytes
from letac.errors import InputError
from letac.outputs import claim_output_files
from letac.runtime.loop import EpisodeRecord
from letac.types import TactileFrame

__all__ = ["plot_episode", "write_frames_video"]


def plot_episode(episode: EpisodeRecord, path: str | Path, *, force: bool = False, title: str = "") -> Path:
    """Three stacked panels: width (measured and sent), force reading (and true force if the
    simulator recorded it), slip (simulator) or marker signal d (hardware), against time."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    out = Path(path)
    claim_output_files(out, force=force)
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
    _mark_phases_and_failure(axes, episode, float(t[-1]))
    fig.suptitle(title or f"{episode.controller} at {episode.rate_hz:g} Hz")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    atomic_write_bytes(out, buf.getvalue())
    return out


def _mark_phases_and_failure(axes: Any, episode: EpisodeRecord, end_s: float) -> None:
    """Shade the phases of a simulated episode (closing, hand-over, the trajectory, settling) and
    draw a red line where the object dropped or broke; hardware episodes carry no phases."""
    from letac.runtime.sim_run import episode_outcome, episode_phases

    if "release_time_s" not in episode.meta:
        return
    shades = ("#f2f2f2", "#ffffff")
    for k, (name, t0, t1) in enumerate(episode_phases(episode.meta, end_s)):
        for ax in axes:
            ax.axvspan(t0, t1, color=shades[k % 2], zorder=0)
            if k:
                ax.axvline(t0, color="0.5", lw=0.8, ls=":")
        axes[0].annotate(
            name,
            (t0, 1.0),
            xycoords=("data", "axes fraction"),
            xytext=(2, -10),
            textcoords="offset points",
            fontsize=8,
            color="0.35",
        )
    outcome = episode_outcome(episode)
    if outcome.time_s is not None:
        for ax in axes:
            ax.axvline(outcome.time_s, color="tab:red", lw=1.5)
        axes[1].annotate(
            outcome.line(),
            (outcome.time_s, 0.9),
            xycoords=("data", "axes fraction"),
            xytext=(-4, 0),
            textcoords="offset points",
            ha="right",
            fontsize=9,
            color="tab:red",
            bbox={"fc": "white", "ec": "none", "alpha": 0.85},
        )


def write_frames_video(
    frames: Sequence[TactileFrame], path: str | Path, *, fps: float, force: bool = False
) -> Path:
    """MP4 (H.264 via imageio-ffmpeg) of the frames' images; sizes are padded to even numbers."""
    if not frames:
        raise InputError("no frames to write; run the episode with frames kept")
    return write_images_video(
        [np.asarray(f.image, dtype=np.uint8) for f in frames], path, fps=fps, force=force
    )


def write_images_video(
    images: Sequence[NDArray[np.uint8]], path: str | Path, *, fps: float, force: bool = False
) -> Path:
    """MP4 (H.264 via imageio-ffmpeg) of RGB images (H, W, 3), written atomically (temp file +
    rename); odd sizes are padded to even numbers. Refuses to replace a file without ``force``."""
    import imageio.v2 as imageio

    out = Path(path)
    claim_output_files(out, force=force)
    if not images:
        raise InputError(f"no images to write to {out}")
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.stem}.", suffix=out.suffix or ".mp4", dir=out.parent)
    os.close(fd)
    try:
        # typed Any: imageio's stubs (in some releases) do not know the ffmpeg writer's methods
        writer: Any = imageio.get_writer(tmp, fps=fps, codec="libx264", macro_block_size=2, quality=7)
        with writer:
            for img in images:
                h, w = img.shape[:2]
                if h % 2 or w % 2:
                    img = np.pad(img, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")
                writer.append_data(img)
        os.replace(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return out
