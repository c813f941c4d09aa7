"""Tactile perception commands: ``letac tactile inspect``, ``letac tactile calibrate``,
``letac tactile pictures``, ``letac tactile view``.

``letac tactile inspect FRAMES... --out DIR`` draws tracked markers with arrows, the contact mask
and the depth map (with ``--calibration`` or ``--sim-calibration``; else the difference image)
for image files or folders of them; the first frame (or ``--reference``) is the no-contact
reference. ``letac tactile calibrate`` fits a depth calibration from ball presses (simulated with
``--sim``, or your own frames). ``letac tactile pictures`` rebuilds the docs pictures.
``letac tactile view --sensor uvc:0|video:FILE`` is a live look before a hardware grasp (a window,
a refreshed PNG or an MP4) with a sensor health line. (``letac bench tactile --json``, the
latency/accuracy figures, is in :mod:`letac.cli.bench_cmds`.)
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from letac.cli.main import CliGroups
from letac.outputs import claim_output_files

__all__ = ["register"]


def _inspect(
    frames: Annotated[list[Path], typer.Argument(help="Image files and/or folders of frames, in order.")],
    out: Annotated[Path, typer.Option("--out", help="Folder for the overlay PNGs.")],
    reference: Annotated[
        Path | None,
        typer.Option("--reference", help="No-contact reference frame (default: the first frame)."),
    ] = None,
    calibration: Annotated[
        Path | None, typer.Option("--calibration", help="Depth calibration .npz (letac tactile calibrate).")
    ] = None,
    sim_calibration: Annotated[
        bool,
        typer.Option("--sim-calibration", help="Calibrate depth on the default simulated sensor first."),
    ] = False,
    arrow_gain: Annotated[float, typer.Option("--arrow-gain", help="Arrow length over displacement.")] = 3.0,
    config: Annotated[
        Path | None, typer.Option("--config", help="FeatureConfig TOML (thresholds, morphology, markers).")
    ] = None,
    force: Annotated[bool, typer.Option("--force", help="Overwrite existing PNGs.")] = False,
) -> None:
    """Overlay PNGs (markers + arrows, contact mask, depth map) for simulated or real frames."""
    from letac.config import from_mapping, load_toml
    from letac.errors import DataError, InputError
    from letac.tactile.depth import DepthCalibration
    from letac.tactile.features import FeatureConfig
    from letac.tactile.inspect import inspect_frames, load_frame_paths, read_rgb, write_png

    if calibration is not None and sim_calibration:
        raise InputError("give --calibration or --sim-calibration, not both")
    paths = load_frame_paths(frames)
    ref_path = reference if reference is not None else paths[0]
    ref = read_rgb(ref_path)
    calib = None
    if calibration is not None:
        calib = DepthCalibration.load(calibration, expected_shape=(int(ref.shape[0]), int(ref.shape[1])))
    elif sim_calibration:
        from letac.tactile.depth import simulated_calibration
        from letac.tactile.render import GelSightRenderer

        calib = simulated_calibration(GelSightRenderer())
    if out.exists() and not out.is_dir():
        raise DataError(f"{out} exists and is not a folder")
    targets = [out / f"{i:04d}_{p.stem}.png" for i, p in enumerate(paths)]
    claim_output_files(*targets, force=force)
    feature_config = (
        from_mapping(FeatureConfig, load_toml(config), str(config)) if config is not None else None
    )
    results = inspect_frames(
        [(p.name, read_rgb(p)) for p in paths],
        ref,
        calibration=calib,
        config=feature_config,
        arrow_gain=arrow_gain,
    )
    n_invalid = 0
    for target, res in zip(targets, results, strict=True):
        write_png(target, res.picture, force=force)
        n_invalid += 0 if res.features.valid else 1
    typer.echo(f"{out}: {len(results)} overlay PNGs ({n_invalid} invalid frames), reference {ref_path}")


def _calibrate(
    out: Annotated[Path, typer.Option("--out", help="Calibration file to write (.npz).")],
    sim: Annotated[
        bool, typer.Option("--sim", help="Press a ball into the default simulated sensor.")
    ] = False,
    reference: Annotated[
        Path | None, typer.Option("--reference", help="No-contact frame of your sensor.")
    ] = None,
    press: Annotated[
        list[Path] | None, typer.Option("--press", help="Frame of a ball press (repeat for several).")
    ] = None,
    ball_radius_mm: Annotated[float, typer.Option("--ball-radius-mm", help="Radius of the ball, mm.")] = 4.0,
    mm_per_px: Annotated[float, typer.Option("--mm-per-px", help="Pixel pitch of your sensor, mm.")] = 0.063,
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing file.")] = False,
) -> None:
    """Fit the colour -> gradient map from ball presses and save it (for depth and --calibration)."""
    from letac.errors import InputError
    from letac.tactile.depth import calibrate_from_ball_presses, locate_ball_press
    from letac.tactile.inspect import read_rgb

    claim_output_files(out, force=force)
    if sim:
        from letac.tactile.depth import simulated_calibration
        from letac.tactile.render import GelSightRenderer

        calib = simulated_calibration(GelSightRenderer(), ball_radius_mm)
    else:
        if reference is None or not press:
            raise InputError("give --sim, or --reference FRAME and at least one --press FRAME of your sensor")
        ref = read_rgb(reference)
        presses = [locate_ball_press(read_rgb(p), ref, ball_radius_mm) for p in press]
        calib = calibrate_from_ball_presses(ref, presses, mm_per_px)
    calib.save(out, force=force)
    typer.echo(
        f"{out}: depth calibration for {calib.image_shape[0]}x{calib.image_shape[1]} frames from "
        f"{calib.n_presses} presses, gradient RMS error {calib.fit_rmse:.4f}"
    )


def _pictures(
    real_dir: Annotated[
        Path | None,
        typer.Option("--real-dir", help="The authors' data (letac-real-dev) for the real picture."),
    ] = None,
    out_dir: Annotated[Path, typer.Option("--out-dir", help="Folder for the pictures.")] = Path(
        "docs/images"
    ),
    force: Annotated[bool, typer.Option("--force", help="Overwrite existing pictures.")] = False,
) -> None:
    """Rebuild the docs pictures: real_overlays.png (with --real-dir) and real_overlays_sim.png."""
    from letac.tactile.inspect import real_overlays_picture, simulated_overlays_picture

    if real_dir is not None:
        path = real_overlays_picture(real_dir, out_dir / "real_overlays.png", force=force)
        typer.echo(f"{path}: real frames with overlays")
    path = simulated_overlays_picture(out_dir / "real_overlays_sim.png", force=force)
    typer.echo(f"{path}: simulated frames with overlays and depth")


def _view(
    sensor: Annotated[str, typer.Option("--sensor", help="uvc:DEVICE (e.g. uvc:0) or video:FILE.")],
    seconds: Annotated[float, typer.Option("--seconds", help="How long to look, s.")] = 5.0,
    out: Annotated[
        Path | None,
        typer.Option("--out", help="FILE.png (refreshed in place) or FILE.mp4; default: a window."),
    ] = None,
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing --out.")] = False,
) -> None:
    """A live look at a tactile sensor: markers, contact and the difference image on every frame,
    and a health line (frame rate, dropped frames, lost markers). Keep the gel untouched at the
    start: the first frame is the reference."""
    import time

    import numpy as np

    from letac.config import atomic_write_bytes
    from letac.errors import ConfigError, DataError
    from letac.hardware import open_sensor
    from letac.runtime.live_view import live_view
    from letac.types import TactileFrame

    if seconds <= 0:
        raise ConfigError(f"--seconds must be > 0, got {seconds:g}")
    if out is not None and out.suffix.lower() not in (".png", ".mp4"):
        raise ConfigError(f"--out must name a .png or .mp4 file, got {out}")
    if out is not None:
        claim_output_files(out, force=force)
    import cv2

    kept: list[TactileFrame] = []
    last_write = [0.0]

    def to_window(picture: np.ndarray, _features: object) -> None:
        cv2.imshow("letac tactile view", cv2.cvtColor(picture, cv2.COLOR_RGB2BGR))
        cv2.waitKey(1)

    def to_png(picture: np.ndarray, _features: object) -> None:
        kept[:] = [TactileFrame(picture, 0.0, 0)]
        if out is not None and time.monotonic() - last_write[0] > 0.5:  # refreshed twice a second
            _write_png(picture, out)
            last_write[0] = time.monotonic()

    def to_mp4(picture: np.ndarray, _features: object) -> None:
        kept.append(TactileFrame(picture, 0.0, len(kept)))

    def _write_png(picture: np.ndarray, path: Path) -> None:
        ok, buf = cv2.imencode(".png", cv2.cvtColor(picture, cv2.COLOR_RGB2BGR))
        if ok:
            atomic_write_bytes(path, buf.tobytes())

    if out is None:
        import os

        if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
            raise ConfigError("no display here; pass --out view.png (refreshed) or --out view.mp4")
        sink = to_window
    else:
        sink = to_png if out.suffix.lower() == ".png" else to_mp4
    source = open_sensor(sensor)
    try:
        health = live_view(source, seconds, sink, stop_at_end=sensor.startswith("video:"))
    finally:
        source.close()
    if out is not None and not kept:
        raise DataError(f"{sensor} gave no new frame after the reference; check the sensor")
    if out is not None and out.suffix.lower() == ".png":
        _write_png(kept[-1].image, out)
    elif out is not None:
        from letac.runtime.media import write_frames_video

        write_frames_video(kept, out, fps=max(1.0, min(30.0, health.fps)), force=True)
    typer.echo(health.line())
    if out is not None:
        typer.echo(f"wrote {out}")


def register(groups: CliGroups) -> None:
    """Add ``letac tactile inspect``, ``calibrate``, ``pictures`` and ``view``."""
    groups.tactile.command("inspect")(_inspect)
    groups.tactile.command("calibrate")(_calibrate)
    groups.tactile.command("pictures")(_pictures)
    groups.tactile.command("view")(_view)
