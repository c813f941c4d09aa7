"""``letac dataset export`` and ``letac dataset import``: data sets in other projects' formats.

Today one format, ``lerobot`` (LeRobot v3.0: parquet tables, H.264 video, ``meta/info.json``);
see ``letac.datasets.lerobot_format``. Written and read locally (no hub, no network).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from letac.cli.main import CliGroups

__all__ = ["FORMATS", "register"]

FORMATS = ("lerobot",)


def _check_format(fmt: str) -> None:
    from letac.errors import ConfigError

    if fmt not in FORMATS:
        raise ConfigError(f"--format {fmt!r}: choose one of {', '.join(FORMATS)}")


def register(groups: CliGroups) -> None:
    """Add ``dataset export`` and ``dataset import``."""

    @groups.dataset.command("export")
    def dataset_export(
        src: Annotated[Path, typer.Argument(help="A letac zarr store (collected or imported).")],
        dst: Annotated[Path, typer.Argument(help="Folder of the new dataset (a local LeRobot root).")],
        fmt: Annotated[str, typer.Option("--format", help="Output format: lerobot.")] = "lerobot",
        fps: Annotated[
            int | None, typer.Option(help="Frames per second (default: from the capture times).")
        ] = None,
        crf: Annotated[int, typer.Option(help="x264 quality of the video, 0 (lossless) .. 51.")] = 18,
        force: Annotated[bool, typer.Option("--force", help="Replace an existing dataset at DST.")] = False,
    ) -> None:
        """Write a letac store as a LeRobot v3.0 dataset (tactile video, width, speed, force, the
        p_slip label, per-trial material, load and seed); prints meta/info.json's summary."""
        _check_format(fmt)
        from letac.datasets.lerobot_format import export_lerobot

        result = export_lerobot(src, dst, fps=fps, crf=crf, force=force)
        print(
            f"wrote {result.episodes} episodes, {result.frames} frames at {result.info['fps']} fps to {dst}"
        )
        print(json.dumps({k: v for k, v in result.info.items() if k not in ("features", "letac")}))

    @groups.dataset.command("import")
    def dataset_import(
        src: Annotated[Path, typer.Argument(help="A LeRobot dataset written by `letac dataset export`.")],
        dst: Annotated[Path, typer.Argument(help="New letac zarr store to write.")],
        fmt: Annotated[str, typer.Option("--format", help="Input format: lerobot.")] = "lerobot",
        force: Annotated[
            bool, typer.Option("--force", help="Replace an existing letac store at DST.")
        ] = False,
    ) -> None:
        """Read a LeRobot dataset back into a letac store (for `letac train --data DST`)."""
        _check_format(fmt)
        from letac.datasets.lerobot_format import import_lerobot

        n = import_lerobot(src, dst, force=force)
        print(f"wrote {n} trials to {dst}")
