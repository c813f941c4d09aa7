"""``letac sim render``: one simulated GelSight frame of a catalogue object held at a width.

``letac sim render --object tomato --width-mm 60 --shear-n 2 --out frame.png --truth`` writes
the frame and, with ``--truth``, ``frame_truth.png`` (marker displacement arrows, depth map with
the contact outline) and ``frame_truth.npz`` (mask, depth in mm, marker positions, forces).
``letac sim render-compare --real-dir DIR --out docs/images/real_vs_sim.png`` rebuilds the
real-vs-simulated picture of the docs.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from letac.cli.main import CliGroups
from letac.cli.options import ObjectsFileOption, SensorProfileOption
from letac.outputs import claim_output_files

__all__ = ["register"]


def _render(
    object_name: Annotated[
        str, typer.Option("--object", help="Catalogue object name (or one of --objects-file).")
    ],
    width_mm: Annotated[
        float, typer.Option("--width-mm", help="Finger distance, mm (object squeezed below its width).")
    ],
    out: Annotated[Path, typer.Option("--out", help="PNG file to write.")],
    shear_n: Annotated[
        float, typer.Option("--shear-n", help="Side load on the object, N (shared by both fingers).")
    ] = 0.0,
    shear_dir_deg: Annotated[
        float, typer.Option("--shear-dir-deg", help="Load direction in the pad frame (x right, y down), deg.")
    ] = 90.0,
    centre_x_mm: Annotated[
        float, typer.Option("--centre-x-mm", help="Contact centre on the pad, x, mm.")
    ] = 0.0,
    centre_y_mm: Annotated[
        float, typer.Option("--centre-y-mm", help="Contact centre on the pad, y, mm.")
    ] = 0.0,
    truth: Annotated[
        bool, typer.Option("--truth", help="Also write FILE_truth.png and FILE_truth.npz.")
    ] = False,
    objects_file: ObjectsFileOption = None,
    render_config: Annotated[Path | None, typer.Option("--render-config", help="RenderConfig TOML.")] = None,
    size_224: Annotated[
        bool, typer.Option("--dataset-224", help="224x224 frames like the authors' data set.")
    ] = False,
    seq: Annotated[int, typer.Option("--seq", help="Frame sequence number (selects the noise frame).")] = 0,
    sensor_profile: SensorProfileOption = None,
    force: Annotated[bool, typer.Option("--force", help="Overwrite existing output files.")] = False,
) -> None:
    """Render one GelSight frame of an object gripped at a width (and its ground truth)."""
    from letac.config import from_mapping, load_toml
    from letac.errors import InputError
    from letac.physics.objects import load_catalogue, load_objects_toml
    from letac.tactile.render import GelSightRenderer, RenderConfig
    from letac.tactile.render.scene import patch_at_width
    from letac.tactile.render.sensor import pad_gel
    from letac.tactile.render.truth import save_frame_png, save_truth

    catalogue = load_catalogue()
    if objects_file is not None:
        catalogue.update(load_objects_toml(objects_file))
    if object_name not in catalogue:
        raise InputError(f"unknown object {object_name!r}; choose one of {', '.join(sorted(catalogue))}")
    if out.suffix.lower() != ".png":
        raise InputError(f"{out}: --out must end in .png")
    truth_png = out.with_name(out.stem + "_truth.png")
    truth_npz = out.with_name(out.stem + "_truth.npz")
    targets = [out, truth_png, truth_npz] if truth else [out]
    claim_output_files(*targets, force=force)
    if sensor_profile is not None and (render_config is not None or size_224):
        raise InputError(
            "--sensor-profile sets the frame (size, background, markers) itself; drop --render-config "
            "and --dataset-224"
        )
    if render_config is not None:
        config = from_mapping(RenderConfig, load_toml(render_config), str(render_config))
    elif size_224:
        config = RenderConfig.letac_dataset_224()
    else:
        config = RenderConfig()
    obj = catalogue[object_name]
    sensor = None
    if sensor_profile is not None:
        from letac.runtime.sim_run import profiled_sensor

        sensor = profiled_sensor(sensor_profile, 0)  # the profile's first no-contact recording
    grasp = patch_at_width(
        obj,
        width_mm,
        tangential_load_n=shear_n,
        direction_deg=shear_dir_deg,
        centre_mm=(centre_x_mm, centre_y_mm),
        gel=pad_gel(sensor),
    )
    renderer = sensor if sensor is not None else GelSightRenderer(config)
    frame = renderer.render(grasp.patch, seq=seq, with_truth=truth)
    save_frame_png(out, frame.image)
    message = f"{out}: {object_name} at {width_mm:g} mm, grip force {grasp.normal_force_n:.2f} N"
    if grasp.patch is None:
        message += f" (no contact: the object is {obj.width_mm:g} mm wide)"
    else:
        p = grasp.patch
        message += f", gel depth {p.gel_depth_mm:.3f} mm, conformity {p.conformity:.2f}"
        message += f", stick ratio {p.stick_ratio:.2f}"
        if grasp.gross_slip:
            message += " (load above the friction capacity: gross slip)"
    if truth and frame.truth is not None:
        save_truth(truth_png, truth_npz, frame)
        message += f"; truth in {truth_png} and {truth_npz}"
    typer.echo(message)


def _render_compare(
    real_dir: Annotated[Path, typer.Option("--real-dir", help="The authors' data (letac-real-dev).")],
    out: Annotated[Path, typer.Option("--out", help="PNG file to write.")] = Path(
        "docs/images/real_vs_sim.png"
    ),
    force_n: Annotated[
        float, typer.Option("--force-n", help="Grip force of the simulated blocks, N.")
    ] = 15.0,
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing picture.")] = False,
) -> None:
    """Rebuild the real-vs-simulated picture (four training blocks and no contact)."""
    from letac.tactile.render.compare import real_vs_sim_picture

    path = real_vs_sim_picture(real_dir, out, force_n=force_n, force=force)
    typer.echo(f"{path}: real (top) vs simulated (bottom) frames written")


def register(groups: CliGroups) -> None:
    """Add ``letac sim render`` and ``letac sim render-compare``."""
    groups.sim.command("render")(_render)
    groups.sim.command("render-compare")(_render_compare)
