"""``letac sim objects``: write procedurally generated training objects as an objects TOML file.

``letac sim objects --procedural 60 --seed 0 --out runs/procedural-objects.toml`` writes 60
seeded random objects (:mod:`letac.physics.procedural`) in the ``--objects-file FILE`` schema, for
``letac collect --objects-file``; ``--list`` prints the shipped catalogue instead.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from letac.cli.main import CliGroups
from letac.outputs import claim_output_files

__all__ = ["register"]


def _objects(
    out: Annotated[Path | None, typer.Option("--out", help="Objects TOML file to write.")] = None,
    procedural: Annotated[
        int, typer.Option("--procedural", help="Number of procedural objects to draw.")
    ] = 60,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the draw (same seed, same objects).")] = 0,
    prefix: Annotated[str, typer.Option("--prefix", help="Name prefix (<prefix>_000, ...).")] = "proc",
    list_catalogue: Annotated[
        bool, typer.Option("--list", help="Print the shipped catalogue's objects and exit.")
    ] = False,
    force: Annotated[bool, typer.Option("--force", help="Overwrite an existing --out file.")] = False,
) -> None:
    """Write seeded procedural training objects to a TOML file (or list the catalogue)."""
    import tomli_w

    from letac.config import atomic_write_text
    from letac.errors import InputError
    from letac.physics.objects import load_catalogue
    from letac.physics.procedural import objects_to_mapping, procedural_objects

    if list_catalogue:
        for name, obj in load_catalogue().items():
            kind = obj.surface.kind.value
            typer.echo(f"{name:14s} {kind:9s} {obj.width_mm:6.1f} mm  E {obj.elastic_modulus_mpa:g} MPa")
        return
    if out is None:
        raise InputError("letac sim objects needs --out FILE.toml (or --list)")
    claim_output_files(out, force=force)
    objects = procedural_objects(procedural, seed=seed, prefix=prefix)
    atomic_write_text(out, tomli_w.dumps(objects_to_mapping(objects)))
    kinds: dict[str, int] = {}
    for obj in objects.values():
        kinds[obj.surface.kind.value] = kinds.get(obj.surface.kind.value, 0) + 1
    summary = ", ".join(f"{k} {n}" for k, n in sorted(kinds.items()))
    typer.echo(f"wrote {len(objects)} procedural objects ({summary}) to {out}")


def register(groups: CliGroups) -> None:
    """Add ``letac sim objects``."""
    groups.sim.command("objects")(_objects)
