"""``letac view RUN_DIR``: a finished run in Rerun, from the folder it left.

Two kinds of folder:

* an episode folder (``letac run --out``, ``letac sim episode --out``): ``ticks.jsonl`` and
  ``episode.json`` are read back and the frames come from its video (``tactile.mp4`` or
  ``frames.mp4``, one video frame per new sensor frame, matched to the ticks by order of their
  ``frame_seq``);
* an ``letac evaluate`` run (``run.json`` and ``trials/``): the trial named by ``trial`` is
  simulated again from its spec (same seed, same episode: the simulator is deterministic) and
  logged as it runs; its width trace is compared with the one the run saved
  (``trials/<id>.npz``), and the result is logged as an event.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np

from letac.errors import DataError, InputError
from letac.runtime.loop import EpisodeRecord
from letac.runtime.records import load_episode
from letac.runtime.rerun_log import RerunLogger, log_episode, log_outcome
from letac.types import TactileFrame

__all__ = ["VIDEO_NAMES", "ViewResult", "view_run_folder"]

#: Video files of an episode folder, in the order they are looked for.
VIDEO_NAMES = ("tactile.mp4", "frames.mp4")


@dataclass(frozen=True)
class ViewResult:
    """What was logged: the .rrd written (None for a viewer), ticks, frames, and for an evaluate
    trial whether the re-simulation reproduced the saved width trace (None otherwise)."""

    rrd_path: Path | None
    ticks: int
    frames: int
    reproduced: bool | None = None


def _video_frames(path: Path, episode: EpisodeRecord) -> list[TactileFrame]:
    """The video's frames as TactileFrames carrying the ticks' frame seqs and times."""
    import imageio.v2 as imageio

    seqs: list[int] = []
    times: dict[int, float] = {}
    for t in episode.ticks:
        if t.frame_seq >= 0 and t.frame_seq not in times:
            seqs.append(t.frame_seq)
            times[t.frame_seq] = t.frame_time_s
    frames: list[TactileFrame] = []
    reader = imageio.get_reader(str(path))
    try:
        images = cast(Iterator[Any], reader.iter_data())  # imageio types it as one Array
        for seq, image in zip(seqs, images, strict=False):
            frames.append(TactileFrame(image=np.asarray(image)[..., :3], time_s=times[seq], seq=seq))
    finally:
        reader.close()
    return frames


def _episode_folder(run_dir: Path, target: str | os.PathLike[str], force: bool) -> ViewResult:
    episode = load_episode(run_dir)
    video = next((run_dir / n for n in VIDEO_NAMES if (run_dir / n).is_file()), None)
    frames = _video_frames(video, episode) if video is not None else []
    logger = RerunLogger(target, name=run_dir.name, force=force)
    try:
        log_episode(logger, episode, frames)
        if video is None:
            logger.log_text("no video in this folder: ticks only (run with --video to log frames)")
    except BaseException:
        logger.abort()
        raise
    path = logger.close()
    return ViewResult(path, logger.ticks_logged, logger.frames_logged)


def _resimulate(
    spec: dict[str, Any], config: dict[str, Any], model: Any, logger: RerunLogger
) -> EpisodeRecord:
    """The trial's episode again, from its spec (the seed makes it the same), logged as it runs."""
    from letac.runtime.sim_run import SimEpisodeSpec, run_sim_episode

    return run_sim_episode(
        SimEpisodeSpec(
            object_name=spec["object_name"],
            controller=spec["controller"],
            trajectory=spec["trajectory"],
            seed=int(spec["seed"]),
            keep_frames_every=0,
        ),
        model=model,
        objects_file=config.get("objects_file"),
        on_tick=logger.log_tick,
    )


def _evaluate_trial(run_dir: Path, trial: str, target: str | os.PathLike[str], force: bool) -> ViewResult:
    trial_json = run_dir / "trials" / f"{trial}.json"
    if not trial_json.is_file():
        names = sorted(p.stem for p in (run_dir / "trials").glob("*.json"))
        hint = f" (e.g. {names[0]})" if names else ""
        raise DataError(f"{trial_json}: no such trial; pick one of the names in {run_dir / 'trials'}{hint}")
    spec = json.loads(trial_json.read_text())["spec"]
    config = json.loads((run_dir / "run.json").read_text())
    model = None
    if spec["controller"] == "letac":
        checkpoint = config.get("checkpoint")
        if not checkpoint:
            raise DataError(f"{run_dir / 'run.json'}: no checkpoint recorded for the letac trials")
        from letac.learning.runtime import load_runtime_model

        model = load_runtime_model(checkpoint, num_threads=1)
    logger = RerunLogger(target, name=trial, force=force)
    try:
        episode = _resimulate(spec, config, model, logger)
    except BaseException:
        logger.abort()
        raise
    reproduced: bool | None = None
    traces = run_dir / "trials" / f"{trial}.npz"
    if traces.is_file():
        with np.load(traces) as saved:
            width = episode.column("width_mm")
            reproduced = bool(
                saved["width_mm"].shape == width.shape and np.allclose(saved["width_mm"], width)
            )
        logger.log_text(
            "re-simulated: the width trace matches the run's"
            if reproduced
            else "re-simulated: the width trace differs from the run's (other code version?)"
        )
    log_outcome(logger, episode)
    path = logger.close()
    return ViewResult(path, logger.ticks_logged, logger.frames_logged, reproduced)


def view_run_folder(
    run_dir: str | os.PathLike[str],
    *,
    trial: str | None = None,
    target: str | os.PathLike[str] | None = None,
    force: bool = False,
) -> ViewResult:
    """Log an episode folder, or one trial of an evaluate run, to ``target`` (default: an .rrd in
    the folder: ``recording.rrd``, or ``views/<trial>.rrd`` for an evaluate trial)."""
    root = Path(run_dir)
    if not root.is_dir():
        raise DataError(f"{root}: no such folder; give a `letac run --out` folder or an evaluate run")
    if (root / "run.json").is_file() and (root / "trials").is_dir():
        if trial is None:
            names = sorted(p.stem for p in (root / "trials").glob("*.json"))
            hint = f", e.g. --trial {names[0]}" if names else ""
            raise InputError(
                f"{root} is an evaluate run: pass --trial ID (a name in {root / 'trials'}{hint})"
            )
        return _evaluate_trial(root, trial, target or root / "views" / f"{trial}.rrd", force)
    if trial is not None:
        raise InputError(f"{root} is an episode folder, not an evaluate run: drop --trial")
    if not (root / "episode.json").is_file():
        raise DataError(
            f"{root}: neither an episode folder (episode.json) nor an evaluate run (run.json); "
            "give the --out folder of `letac run`, `letac sim episode` or `letac evaluate`"
        )
    return _episode_folder(root, target or root / "recording.rrd", force)
