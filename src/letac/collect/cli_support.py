"""Glue between ``letac collect`` and :func:`letac.collect.runner.collect_dataset` (config, progress)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from letac.collect.config import CollectionConfig, load_collection_config
from letac.collect.runner import CollectionReport, TrialOutcome, collect_dataset

__all__ = ["build_collection_config", "run_collect_command"]


def build_collection_config(
    config_path: Path | None,
    objects: str,
    trials: int | None,
    seed: int | None,
    objects_file: Path | None = None,
    sensor_profile: str | None = None,
) -> CollectionConfig:
    """The config file (or defaults) with the command-line overrides applied.

    ``objects_file`` (an objects TOML, e.g. from ``letac sim objects``) adds its objects to the
    catalogue; without ``objects`` the collection then runs the four training blocks plus every
    object of the file. ``sensor_profile`` (a profile TOML, or "default") renders on a real
    sensor's profile.
    """
    config = load_collection_config(config_path) if config_path is not None else CollectionConfig()
    changes: dict[str, object] = {}
    names = tuple(o.strip() for o in objects.split(",") if o.strip())
    if objects_file is not None:
        from letac.physics.objects import TRAINING_BLOCKS, load_objects_toml

        path = objects_file.resolve()
        extra = load_objects_toml(path)
        changes["objects_file"] = str(path)
        if not names:
            names = TRAINING_BLOCKS + tuple(n for n in extra if n not in TRAINING_BLOCKS)
    if names:
        changes["objects"] = names
    if sensor_profile is not None:
        changes["sensor_profile"] = (
            sensor_profile if sensor_profile == "default" else str(Path(sensor_profile).resolve())
        )
    if trials is not None:
        changes["trials_per_object"] = trials
    if seed is not None:
        changes["seed"] = seed
    return dataclasses.replace(config, **changes) if changes else config  # type: ignore[arg-type]


def run_collect_command(
    *,
    config: CollectionConfig,
    out: Path,
    workers: int,
    resume: bool,
    force: bool,
    ray_address: str | None,
    quiet: bool,
) -> CollectionReport:
    """Run ``letac collect`` with ``config`` (from :func:`build_collection_config`): a rich
    progress bar unless ``quiet``; prints a one-line summary."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    with Progress(
        TextColumn("collecting"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
        TextColumn("{task.fields[last]}"),
        disable=quiet,
        transient=True,
    ) as progress:
        task = progress.add_task("trials", total=None, last="")

        def tick(outcome: TrialOutcome, done: int, total: int) -> None:
            progress.update(
                task,
                completed=done,
                total=total,
                last=f"{outcome.trial_id}: {outcome.n_frames} frames, {outcome.label_kind}",
            )

        report = collect_dataset(
            config, out, workers=workers, resume=resume, force=force, ray_address=ray_address, on_trial=tick
        )
    print(
        f"wrote {report.trials_written} trials ({report.frames_written} frames) to {out} in "
        f"{report.elapsed_s:.1f} s ({report.frames_per_s:.0f} frames/s, {report.workers} workers); "
        f"{report.trials_skipped} already there"
    )
    return report
