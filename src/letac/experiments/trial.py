"""One experiment trial: simulate the episode, compute its metrics, save traces and an image strip.

Runs in a worker process. The LeTac runtime model is loaded once per process and reused.
Traces are the simulator's truth (true grip force, width, slip) at the controller's tick times.
For trial 0 of each (experiment, object, controller), a strip of tactile frames at key moments
(first contact, settled, peak tangential load in contact, or the last frame in contact where the
object was lost, end) is saved for the report, every strip the same size.
"""

from __future__ import annotations

import functools
import io
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from letac.config import atomic_write_bytes
from letac.experiments.metrics import compute_metrics
from letac.experiments.runner import RunConfig
from letac.experiments.suites import TrialSpec

__all__ = ["run_paper_trial"]

#: Keep every n-th frame of trial 0 for the strip (60 Hz ticks: 10 frames/s).
STRIP_EVERY = 6


@functools.lru_cache(maxsize=2)
def _runtime_model(checkpoint: str) -> Any:
    from letac.learning.runtime import load_runtime_model

    return load_runtime_model(checkpoint, num_threads=1)


def _key_frames(
    episode: Any,
    time_s: np.ndarray,
    force_n: np.ndarray,
    load_n: np.ndarray,
    settle_s: float,
    failed: bool,
) -> list[tuple[str, np.ndarray | None]]:
    """The strip's four tiles, always the same four slots so every strip has one size: first
    contact, settled, peak tangential load while in contact (for a trial that dropped or broke
    the object: the last frame in contact instead), end. A moment that never came (no contact,
    never settled) is an empty tile saying so."""
    frames = episode.frames
    if not frames:
        return []
    frame_t = np.array([f.time_s for f in frames])
    touching = np.flatnonzero(force_n > 0.3)
    picks: list[tuple[str, float | None]] = [
        ("contact", float(time_s[touching[0]]) if touching.size else None),
        ("settled", float(time_s[0] + settle_s) if np.isfinite(settle_s) else None),
    ]
    if failed:
        picks.append(("last in contact", float(time_s[touching[-1]]) if touching.size else None))
    else:
        in_contact = touching[np.isfinite(load_n[touching])] if touching.size else touching
        peak = in_contact[int(np.argmax(load_n[in_contact]))] if in_contact.size else None
        picks.append(("peak load", float(time_s[peak]) if peak is not None else None))
    picks.append(("end", float(frame_t[-1])))
    out: list[tuple[str, np.ndarray | None]] = []
    for label, t in picks:
        if t is None:
            out.append((f"{label}: never", None))
            continue
        i = int(np.argmin(np.abs(frame_t - t)))
        out.append((f"{label} t={frame_t[i]:.2f}s", frames[i].image))
    return out


def _strip_png(tiles: list[tuple[str, np.ndarray | None]]) -> bytes:
    import cv2

    h = 150
    shape = next(img.shape for _, img in tiles if img is not None)
    w = round(shape[1] * h / shape[0])
    panels = []
    for label, img in tiles:
        if img is None:
            small = np.full((h, w, 3), 230, np.uint8)
        else:
            small = cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)
        bar = np.full((22, w, 3), 255, np.uint8)
        cv2.putText(bar, label, (4, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
        panels.append(np.vstack([bar, small]))
        panels.append(np.full((h + 22, 4, 3), 255, np.uint8))
    strip = np.hstack(panels[:-1])
    ok, buf = cv2.imencode(".png", cv2.cvtColor(strip, cv2.COLOR_RGB2BGR))
    return buf.tobytes() if ok else b""


def run_paper_trial(spec: TrialSpec, config: RunConfig, run_dir: Path) -> dict[str, Any]:
    """Simulate ``spec`` and return {'spec', 'metrics', 'episode'} (JSON-ready)."""
    from letac.runtime.sim_run import SimEpisodeSpec, run_sim_episode

    model = _runtime_model(config.checkpoint) if spec.controller == "letac" and config.checkpoint else None
    keep = STRIP_EVERY if spec.trial_index == 0 else 0
    episode = run_sim_episode(
        SimEpisodeSpec(
            object_name=spec.object_name,
            controller=spec.controller,
            trajectory=spec.trajectory,
            seed=spec.seed,
            keep_frames_every=keep,
        ),
        model=model,
        objects_file=config.objects_file,
        sensor_profile=config.sensor_profile,
    )
    time_s = episode.column("time_s")
    width_mm = episode.column("width_mm")
    force_n = episode.column("world.true_force_n")
    slip_mm = episode.column("world.slip_mm")
    load_n = episode.column("world.tangential_load_n")
    final = episode.meta.get("final_status", {})
    from letac.physics.gripper import GripperLimits

    metrics = compute_metrics(
        time_s,
        width_mm,
        force_n,
        force_limit_n=GripperLimits().max_force_n,
        dropped=bool(final.get("dropped", False)),
        broken=bool(final.get("broken", False)),
        slip_mm=float(final.get("slip_mm", np.nanmax(slip_mm) if slip_mm.size else 0.0)),
    )
    buf = io.BytesIO()
    np.savez_compressed(
        buf,
        time_s=time_s,
        width_mm=width_mm,
        force_n=force_n,
        slip_mm=slip_mm,
        load_n=load_n,
        rotation_deg=episode.column("world.rotation_deg"),  # the object's turn in the grasp
        slip_z_mm=episode.column("world.slip_z_mm"),  # its slide along the pads, up positive
        obstacle_force_n=episode.column("world.obstacle_force_n"),
        command_width_mm=episode.column("sent_width_mm"),
        dropped=episode.column("world.dropped") > 0.5,  # per tick: for the report's drop marks
        broken=episode.column("world.broken") > 0.5,
    )
    atomic_write_bytes(run_dir / "trials" / f"{spec.trial_id}.npz", buf.getvalue())
    if keep:
        failed = bool(final.get("dropped", False)) or bool(final.get("broken", False))
        tiles = _key_frames(episode, time_s, force_n, load_n, metrics.settle_time_s, failed)
        if tiles:
            atomic_write_bytes(run_dir / "strips" / f"{spec.trial_id}.png", _strip_png(tiles))
    summary = episode.summary()
    return {
        "spec": asdict(spec),
        "metrics": metrics.to_json(),
        "episode": {
            "ticks": len(episode.ticks),
            "event_counts": summary.get("event_counts", {}),
            "deadline_misses": summary.get("deadline_misses", 0),
            "tick_ms_p50": summary.get("tick_ms_p50"),
            "tick_ms_p99": summary.get("tick_ms_p99"),
        },
    }
