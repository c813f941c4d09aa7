"""``letac sim episode``: a scripted grasp episode (video, plot, records)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import typer

from letac.cli.main import CliGroups
from letac.cli.options import ObjectsFileOption, SensorProfileOption, in_flag_words
from letac.cli.view_cmds import RERUN_HELP

TRAJECTORY_CHOICES = ("transport", "shake", "collision", "hold")


def sim_episode(
    object_name: Annotated[str, typer.Option("--object", help="Object name (catalogue or --objects-file).")],
    out: Annotated[Path, typer.Option("--out", help="Output folder (must be empty unless --force).")],
    trajectory: Annotated[
        str, typer.Option("--trajectory", help="transport, shake, collision or hold.")
    ] = "transport",
    controller: Annotated[
        str, typer.Option("--controller", help="hold: close to contact, squeeze, hold.")
    ] = "hold",
    seed: Annotated[int, typer.Option("--seed", help="Seed of the hand-over, noise and jitter.")] = 0,
    objects_file: ObjectsFileOption = None,
    duration_s: Annotated[
        float | None, typer.Option("--duration", help="Seconds (default: until settled).")
    ] = None,
    gif: Annotated[bool, typer.Option("--gif", help="Write a GIF instead of an MP4.")] = False,
    force: Annotated[bool, typer.Option("--force", help="Overwrite a non-empty output folder.")] = False,
    rerun: Annotated[str | None, typer.Option("--rerun", help=RERUN_HELP)] = None,
    sensor_profile: SensorProfileOption = None,
    scene_video: Annotated[
        bool,
        typer.Option(
            "--scene-video",
            help="Also write scene.mp4, the MuJoCo scene (needs OpenGL: EGL or OSMesa; says why not).",
        ),
    ] = False,
) -> None:
    """Run one scripted grasp episode in the simulator; save frames (MP4/GIF), a plot and records."""
    from letac.errors import ConfigError, DataError

    if controller != "hold":
        raise ConfigError(
            f"--controller {controller!r}: sim episode runs the scripted 'hold' grasp; "
            "use `letac run --sim --controller NAME` for the paper's controllers"
        )
    if trajectory not in TRAJECTORY_CHOICES:
        raise ConfigError(f"--trajectory {trajectory!r}: choose one of {', '.join(TRAJECTORY_CHOICES)}")
    if out.exists() and (not out.is_dir() or any(out.iterdir())) and not force:
        raise DataError(f"{out} is not empty; pass --force to overwrite or choose another --out")
    with in_flag_words(duration_s="--duration"):
        summary = run_scripted_episode(
            object_name,
            trajectory,
            out,
            seed=seed,
            objects_file=objects_file,
            duration_s=duration_s,
            gif=gif,
            rerun=rerun,
            force=force,
            sensor_profile=sensor_profile,
            scene_video=scene_video,
        )
    typer.echo(json.dumps(summary, indent=2))


def run_scripted_episode(
    object_name: str,
    trajectory: str,
    out: Path,
    *,
    seed: int = 0,
    objects_file: Path | None = None,
    duration_s: float | None = None,
    gif: bool = False,
    rerun: str | None = None,
    force: bool = False,
    sensor_profile: str | None = None,
    scene_video: bool = False,
) -> dict[str, object]:
    """The body of ``letac sim episode`` (overwrites files in ``out``); ``rerun``: a Rerun target
    (FILE.rrd, 'spawn', an address) that sees every tick (``force``: overwrite the .rrd);
    ``sensor_profile``: render on a real sensor's profile, with its gel pad in the mechanics;
    ``scene_video``: also write ``scene.mp4`` of the MuJoCo scene, or say in the summary (and on
    stderr) why it could not be made."""
    from letac.sim.scene_video import prefer_headless_gl

    if scene_video:
        prefer_headless_gl()  # before mujoco is imported
    from letac.config import atomic_write_text, to_mapping
    from letac.errors import ConfigError
    from letac.physics import trajectories as traj_mod
    from letac.physics.objects import load_catalogue, load_objects_toml
    from letac.runtime.loop import run_episode
    from letac.runtime.media import plot_episode, write_frames_video
    from letac.runtime.records import json_ready, save_episode
    from letac.runtime.safety import SafetyLimits
    from letac.sim.scenarios import ScriptedGraspController
    from letac.sim.world import GraspWorld, SimClock

    catalogue = dict(load_catalogue())
    if objects_file is not None:
        catalogue.update(load_objects_toml(objects_file))
    if object_name not in catalogue:
        raise ConfigError(
            f"unknown object {object_name!r}; choose one of {', '.join(sorted(catalogue))} "
            "or add it with --objects-file FILE"
        )
    factories: dict[str, Callable[[], traj_mod.ArmTrajectory]] = {
        "transport": traj_mod.transport,
        "shake": traj_mod.shaking,
        "collision": traj_mod.collision,
        "hold": traj_mod.hold,
    }
    traj = factories[trajectory]()
    sensor = None
    if sensor_profile is not None:
        from letac.runtime.sim_run import profiled_sensor

        sensor = profiled_sensor(sensor_profile, seed)
    world = GraspWorld(catalogue[object_name], traj, seed=seed, renderer=sensor)
    clock = SimClock(world)
    ctrl = ScriptedGraspController()
    setup = world.setup
    limit = setup.handover_timeout_s + setup.trajectory_delay_s + traj.duration_s + 2.0
    failed: list[float] = []

    def finished() -> bool:
        if duration_s is not None:
            return False
        if world.dropped or world.broken:
            failed.append(world.time_s)
            return world.time_s >= failed[0] + 0.5
        start = world.trajectory_start_s
        return start is not None and world.time_s >= start + traj.duration_s + 2.0

    limits = world.gripper_dynamics.limits
    logger = None
    if rerun is not None:
        from letac.runtime.rerun_log import RerunLogger

        logger = RerunLogger(rerun, name=f"hold-{object_name}-{trajectory}-{seed}", force=force)
    recorder = None
    scene_note = ""
    if scene_video:
        from letac.sim.scene_video import SceneRecorder, SceneVideoUnavailableError

        try:
            recorder = SceneRecorder(world)
        except SceneVideoUnavailableError as exc:
            scene_note = f"scene video not written: {exc}"
            typer.echo(scene_note, err=True)

    def on_tick(tick: Any, frame: Any) -> None:
        if logger is not None:
            logger.log_tick(tick, frame)
        if recorder is not None:
            recorder.capture()

    episode = run_episode(
        ctrl,
        world.gripper,
        world.sensor,
        clock,
        features=None,
        duration_s=duration_s if duration_s is not None else limit,
        safety=SafetyLimits(width_max_mm=limits.max_width_mm, force_max_n=limits.max_force_n),
        world_status=lambda: world.status,
        seed=seed,
        reference_image=world.sensor.reference_frame().image,
        keep_frames_every=1,
        meta={"object": object_name, "trajectory": trajectory, "seed": seed, "controller": "hold"},
        stop_when=finished,
        on_tick=on_tick if logger is not None or recorder is not None else None,
    )
    episode.meta["final_status"] = to_mapping(world.status)
    episode.meta["object_spec"] = to_mapping(world.obj)
    episode.meta["setup"] = to_mapping(world.setup)
    out.mkdir(parents=True, exist_ok=True)
    paths = save_episode(episode, out, force=True)
    plot = plot_episode(
        episode, out / "episode.png", force=True, title=f"{object_name} - {trajectory} - hold (seed {seed})"
    )
    if gif:
        import imageio.v2 as imageio
        import numpy as np

        video = out / "frames.gif"
        imgs: list[Any] = [np.asarray(f.image) for f in episode.frames[::3]]
        tmp = out / ".frames.tmp.gif"
        imageio.mimsave(tmp, imgs, duration=3 / 60.0)
        tmp.replace(video)
    else:
        video = write_frames_video(episode.frames, out / "frames.mp4", fps=60.0, force=True)
    scene: list[Path] = []
    if recorder is not None:
        from letac.runtime.media import write_images_video

        if recorder.frames:
            scene = [write_images_video(recorder.frames, out / "scene.mp4", fps=recorder.fps, force=True)]
        recorder.close()
    rrd: list[Path] = []
    if logger is not None:
        from letac.runtime.rerun_log import log_outcome

        log_outcome(logger, episode)
        closed = logger.close()
        rrd = [closed] if closed is not None else []
    summary = {
        "out": str(out),
        "files": [str(p) for p in (*paths, plot, video, *scene, *rrd)],
        "final_status": json_ready(to_mapping(world.status)),
        "sim_time_s": world.time_s,
    }
    if scene_note:
        summary["scene_video"] = scene_note
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2))
    return summary


def register(groups: CliGroups) -> None:
    """Add ``sim episode``."""
    groups.sim.command("episode")(sim_episode)
