"""``letac eval-response``: a model's predicted travel vs grip force per object (docs/diagnostics.md)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from letac.cli.main import CliGroups
from letac.cli.options import ObjectsFileOption, SensorProfileOption, split_names
from letac.errors import InputError
from letac.outputs import claim_output_files

if TYPE_CHECKING:
    from letac.learning.response import ResponseTable
    from letac.physics.objects import ObjectSpec

__all__ = ["eval_response_cmd", "parse_forces", "register", "select_objects"]


def parse_forces(text: str) -> list[float]:
    """Comma-separated grip forces in N ("0.5,1,2"), each finite and > 0."""
    items = [t.strip() for t in text.split(",") if t.strip()]
    try:
        forces = [float(t) for t in items]
    except ValueError:
        raise InputError(
            f"--forces must be comma-separated numbers in N, e.g. 0.5,1,2,4, got {text!r}"
        ) from None
    if not forces or any(not (f > 0.0 and f < float("inf")) for f in forces):
        raise InputError(f"--forces must list one or more finite forces > 0 N, got {text!r}")
    return forces


def select_objects(names_text: str | None, objects_file: Path | None) -> dict[str, ObjectSpec]:
    """The objects to look at: ``--objects`` names from the catalogue (plus ``--objects-file``),
    else every object of ``--objects-file``, else the default set."""
    from letac.learning.response import DEFAULT_RESPONSE_OBJECTS
    from letac.physics.objects import load_catalogue, load_objects_toml

    pool = dict(load_catalogue())
    extra = load_objects_toml(objects_file) if objects_file is not None else {}
    pool.update(extra)
    given = split_names(names_text, "--objects")
    default = list(extra) if extra else list(DEFAULT_RESPONSE_OBJECTS)
    names = list(given) if given is not None else default
    unknown = [n for n in names if n not in pool]
    if unknown:
        raise InputError(
            f"unknown object {unknown[0]!r}; known: {', '.join(sorted(pool))} (or add it with --objects-file)"
        )
    return {n: pool[n] for n in dict.fromkeys(names)}


def print_table(table: ResponseTable) -> None:
    """Rows objects, columns forces, predicted terminal travel in mm; dim where the frame was not
    visible, '*' where the object slid under the load."""
    from rich.console import Console
    from rich.table import Table

    rich_table = Table()
    rich_table.add_column("object")
    for force in table.forces_n:
        rich_table.add_column(f"{force:g} N", justify="right")
    visible = table.visible
    for i, name in enumerate(table.object_names):
        cells = []
        for j in range(table.forces_n.size):
            text = f"{table.travel_mm[i, j]:+.2f}" + ("*" if table.sliding[i, j] else "")
            cells.append(text if visible[i, j] else f"[dim]{text}[/dim]")
        rich_table.add_row(name, *cells)
    console = Console(width=max(130, 16 + 9 * table.forces_n.size))
    console.print(
        f"predicted terminal travel p*(n+N) - p(n), mm, of {Path(table.source).name} at rest "
        f"(load {table.load_n:g} N, v {table.speed_mm_s:g} mm/s); < 0 closes, > 0 opens",
        highlight=False,
    )
    console.print(rich_table)
    console.print(
        f"no contact: {table.no_contact_travel_mm:+.2f} mm; dim: frame not visible "
        f"(< {100 * table.visible_min_fraction:g} % of it differs by > {table.visible_threshold_dn:g} DN); "
        "*: slid under the load",
        highlight=False,
    )


def eval_response_cmd(
    checkpoint: Annotated[
        Path | None,
        typer.Option(
            "--checkpoint", help="Checkpoint or runtime file (default: the shipped letac-sim-blocks)."
        ),
    ] = None,
    objects: Annotated[
        str | None,
        typer.Option("--objects", help="Comma-separated object names (default: blocks, daily, screwdriver)."),
    ] = None,
    objects_file: ObjectsFileOption = None,
    sensor_profile: SensorProfileOption = None,
    forces: Annotated[
        str, typer.Option("--forces", help="Comma-separated grip forces, N.")
    ] = "0.5,1,2,4,8,15",
    load_n: Annotated[float, typer.Option("--load-n", help="Tangential load on the object, N.")] = 0.0,
    speed_mm_s: Annotated[
        float, typer.Option("--speed-mm-s", help="Gripper speed v_n of the layer, mm/s.")
    ] = 0.0,
    seed: Annotated[int, typer.Option("--seed", help="World seed and sensor noise frame.")] = 0,
    out: Annotated[Path | None, typer.Option("--out", help="Write the plot (PNG) here.")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing --out.")] = False,
) -> None:
    """Predicted terminal travel of a model vs grip force per object, at rest in the simulator.

    With --objects-file and no --objects, the objects of the file are used. With
    --sensor-profile the frames are that sensor's (and the contact mechanics its gel pad's), as
    in `letac evaluate --sensor-profile`."""
    from letac.learning.response import model_response, plot_response
    from letac.learning.runtime import shipped_checkpoint

    force_list = parse_forces(forces)
    if out is not None:
        if out.suffix.lower() != ".png":
            raise InputError(f"--out must name a .png file, got {out}")
        claim_output_files(out, force=force)
    chosen = select_objects(objects, objects_file)
    model_path = checkpoint if checkpoint is not None else shipped_checkpoint("letac-sim-blocks")
    sensor = None
    if sensor_profile is not None:
        from letac.runtime.sim_run import profiled_sensor

        sensor = profiled_sensor(sensor_profile, seed)
    table = model_response(
        model_path, chosen, force_list, speed_mm_s=speed_mm_s, load_n=load_n, seed=seed, sensor=sensor
    )
    if out is not None:
        plot_response(table, out)
    if as_json:
        payload: dict[str, Any] = table.to_json_dict()
        payload["plot"] = str(out) if out is not None else None
        print(json.dumps(payload, indent=2, sort_keys=True))
        return
    print_table(table)
    if out is not None:
        typer.echo(f"plot: {out}")


def register(groups: CliGroups) -> None:
    """Add ``eval-response``."""
    groups.root.command("eval-response")(eval_response_cmd)
