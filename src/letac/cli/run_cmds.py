"""``letac run``: one episode, simulated or on hardware.

Each command parses its options, calls one library function (``letac.runtime``) and prints; heavy
imports (the simulator, OpenCV, matplotlib, torch for a checkpoint) happen inside the functions.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from letac.cli.main import CliGroups
from letac.cli.options import ObjectsFileOption, in_flag_words
from letac.cli.view_cmds import RERUN_HELP
from letac.outputs import claim_output_files

__all__ = ["register"]

DEFAULT_CHECKPOINT = Path(__file__).resolve().parents[1] / "checkpoints" / "letac-sim-blocks.pt"
RUN_CONTROLLERS = ("letac", "mpc", "pd", "open-loop", "hold")


def _letac_model(checkpoint: str | None, controller: str) -> Any:
    """The runtime model for ``--controller letac`` (None for the others); ``standin`` is the
    untrained stand-in (for trying the loop without a checkpoint)."""
    from letac.errors import CheckpointError

    if controller != "letac":
        return None
    if checkpoint == "standin":
        return "standin"
    path = Path(checkpoint) if checkpoint else DEFAULT_CHECKPOINT
    if not path.is_file():
        raise CheckpointError(
            f"no checkpoint at {path}; pass --checkpoint PATH (a `letac train` checkpoint or `letac export` "
            "file), or --checkpoint standin for the untrained stand-in"
        )
    from letac.learning.runtime import load_runtime_model

    return load_runtime_model(path, num_threads=1)


def _prepare_out(out: Path, force: bool) -> None:
    names = ("ticks.jsonl", "episode.json", "plot.png", "tactile.mp4")
    claim_output_files(*(out / n for n in names), force=force)
    out.mkdir(parents=True, exist_ok=True)


def _write_outputs(episode: Any, out: Path, force: bool, title: str, video: bool) -> list[Path]:
    from letac.runtime.media import plot_episode, write_frames_video
    from letac.runtime.records import save_episode

    paths = save_episode(episode, out, force=force)
    paths.append(plot_episode(episode, out / "plot.png", force=force, title=title))
    if video and episode.frames:
        fps = min(30.0, episode.rate_hz)
        paths.append(write_frames_video(episode.frames, out / "tactile.mp4", fps=fps, force=force))
    return paths


def _rerun_logger(target: str | None, name: str, force: bool) -> Any:
    """A RerunLogger for ``--rerun TARGET`` (None without the option)."""
    if target is None:
        return None
    from letac.runtime.rerun_log import RerunLogger

    return RerunLogger(target, name=name, force=force)


def _close_rerun(logger: Any, episode: Any) -> list[Path]:
    """Log the outcome, close the recording; the .rrd written (if any) as a list."""
    if logger is None:
        return []
    from letac.runtime.rerun_log import log_outcome

    log_outcome(logger, episode)
    path = logger.close()
    return [path] if path is not None else []


def _print_summary(summary: dict[str, Any], paths: list[Path], outcome: str | None = None) -> None:
    world = summary.get("final_world") or {}
    if outcome is not None:
        print(outcome)
    line = (
        f"{summary['controller']}: {summary['ticks']} ticks at {summary['rate_hz']:g} Hz, "
        f"final width {summary.get('final_width_mm', float('nan')):.2f} mm, "
        f"force {summary.get('final_force_n', float('nan')):.2f} N"
    )
    for key in ("slip_mm", "dropped", "broken"):
        if key in world:
            line += f", {key} {world[key]:g}"
    print(line)
    events = {k: v for k, v in summary.get("event_counts", {}).items() if v}
    if events:
        print("events: " + ", ".join(f"{k} {v}" for k, v in sorted(events.items())))
    print(f"tick time p50 {summary['tick_ms_p50']:.3f} ms, p99 {summary['tick_ms_p99']:.3f} ms")
    for p in paths:
        print(f"wrote {p}")


def register(groups: CliGroups) -> None:
    """Add ``letac run``."""

    @groups.root.command("run")
    def run(
        controller: Annotated[str, typer.Option(help=f"One of {', '.join(RUN_CONTROLLERS)}.")],
        sim: Annotated[bool, typer.Option("--sim", help="Run in the built-in simulator.")] = False,
        object_name: Annotated[
            str | None, typer.Option("--object", help="Catalogue object (with --sim).")
        ] = None,
        trajectory: Annotated[str, typer.Option(help="transport, shake, collision or hold (with --sim).")] = (
            "transport"
        ),
        out: Annotated[Path | None, typer.Option(help="Folder for records, plot and video.")] = None,
        checkpoint: Annotated[
            str | None,
            typer.Option(help="Model for --controller letac (default: the shipped letac-sim-blocks.pt)."),
        ] = None,
        seed: Annotated[int, typer.Option(help="Seed of the episode (object jitter, noise).")] = 0,
        objects_file: ObjectsFileOption = None,
        force: Annotated[bool, typer.Option("--force", help="Overwrite existing outputs in --out.")] = False,
        duration: Annotated[
            float | None, typer.Option(help="Episode length in s (default: the trajectory's).")
        ] = (None),
        rate: Annotated[
            float | None, typer.Option(help="Control rate in Hz (default: the controller's).")
        ] = None,
        preset: Annotated[str, typer.Option(help="mpc/pd parameters: paper or authors-code.")] = "paper",
        video: Annotated[bool, typer.Option(help="Write tactile.mp4 of the frames.")] = True,
        gripper: Annotated[
            str | None, typer.Option(help="Hardware gripper, e.g. wsg50://192.168.1.20:1000.")
        ] = (None),
        sensor: Annotated[str | None, typer.Option(help="Hardware sensor: uvc:DEVICE or video:FILE.")] = None,
        dry_run: Annotated[
            bool, typer.Option("--dry-run", help="Hardware: read devices and run the loop, send no commands.")
        ] = False,
        force_max: Annotated[float, typer.Option(help="Hardware: safety grip-force guard (N).")] = 40.0,
        rerun: Annotated[str | None, typer.Option(help=RERUN_HELP)] = None,
    ) -> None:
        """Run one grasp episode (simulated with --sim, else on --gripper/--sensor hardware) and write
        ticks.jsonl, episode.json, plot.png and tactile.mp4 into --out."""
        from letac.errors import ConfigError

        if controller not in RUN_CONTROLLERS:
            raise ConfigError(
                f"unknown controller {controller!r}; choose one of {', '.join(RUN_CONTROLLERS)}"
            )
        if sim:
            if object_name is None or out is None:
                raise ConfigError("letac run --sim needs --object NAME and --out DIR")
            from letac.runtime.sim_run import SimEpisodeSpec, episode_outcome, run_sim_episode

            with in_flag_words(duration_s="--duration", rate_hz="--rate"):
                spec = SimEpisodeSpec(
                    object_name=object_name,
                    controller=controller,
                    trajectory=trajectory,
                    seed=seed,
                    duration_s=duration,
                    preset=preset,
                    keep_frames_every=1 if video else 0,
                    rate_hz=rate,
                )
                _prepare_out(out, force)
                model = _letac_model(checkpoint, controller)
                logger = _rerun_logger(rerun, f"{controller}-{object_name}-{trajectory}-{seed}", force)
                on_tick = logger.log_tick if logger is not None else None
                try:
                    episode = run_sim_episode(spec, model=model, objects_file=objects_file, on_tick=on_tick)
                except BaseException:
                    if logger is not None:
                        logger.abort()
                    raise
                title = f"{controller} on {object_name} ({trajectory}, seed {seed})"
                paths = _write_outputs(episode, out, force, title, video)
                paths += _close_rerun(logger, episode)
            _print_summary(episode.summary(), paths, episode_outcome(episode).line())
            return
        if gripper is None or sensor is None:
            raise ConfigError("letac run needs --sim, or --gripper URL and --sensor SPEC for hardware")
        from letac.runtime.hardware_run import HardwareRunSpec, run_hardware_episode

        with in_flag_words(duration_s="--duration", rate_hz="--rate", force_max_n="--force-max"):
            hw_spec = HardwareRunSpec(
                gripper_url=gripper,
                sensor_spec=sensor,
                controller=controller,
                duration_s=duration if duration is not None else 20.0,
                rate_hz=rate,
                preset=preset,
                dry_run=dry_run,
                force_max_n=force_max,
                keep_frames_every=1 if (video and out is not None) else 0,
            )
        if out is not None:
            _prepare_out(out, force)
        logger = _rerun_logger(rerun, f"{controller}-hardware", force)
        try:
            episode = run_hardware_episode(
                hw_spec,
                model=_letac_model(checkpoint, controller),
                on_tick=logger.log_tick if logger is not None else None,
            )
        except BaseException:
            if logger is not None:
                logger.abort()
            raise
        paths = _write_outputs(episode, out, force, f"{controller} on hardware", video) if out else []
        paths += _close_rerun(logger, episode)
        _print_summary(episode.summary(), paths)
