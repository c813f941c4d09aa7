"""``letac dataset info/plot/import-letac`` and ``letac collect``.

Each command parses its options, calls one library function, and prints; heavy imports (zarr,
OpenCV, matplotlib, the simulator) happen inside the functions.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from letac.cli.main import CliGroups
from letac.cli.options import (
    ObjectsFileOption,
    SensorProfileOption,
    WorkersOption,
    in_flag_words,
    split_names,
)
from letac.outputs import claim_output_files

__all__ = ["register"]


def _print_info(summary: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console(width=132)
    console.print(
        f"format {summary['format']}  trials {summary['trials']}  frames {summary['frames']} "
        f"(in contact {summary['frames_in_contact']})  image {tuple(summary['image_shape'])}"
    )
    console.print(f"frames by label kind: {summary['frames_by_label_kind']}")
    table = Table("material", "trials", "frames", "label kinds (trials)", "p_slip mm", "width mm", "load")
    for name, m in summary["materials"].items():
        load = m["load_n"] and f"{m['load_n'][0]:.2f}..{m['load_n'][1]:.2f} N"
        load = load or (m["load_r_mm"] and f"r {m['load_r_mm'][0]:.2f}..{m['load_r_mm'][1]:.2f} mm") or "-"
        rng = m["p_slip_mm"]
        wid = m["width_mm"]
        table.add_row(
            name,
            str(m["trials"]),
            str(m["frames"]),
            ", ".join(f"{k} {v}" for k, v in m["trials_by_label_kind"].items()),
            f"{rng[0]:.2f}..{rng[1]:.2f}" if rng else "-",
            f"{wid[0]:.2f}..{wid[1]:.2f}" if wid else "-",
            load,
        )
    console.print(table)
    if "dropped_trials" in summary:
        console.print(f"dropped trials (label cut-offs): {summary['dropped_trials']}")
    console.print(f"fingerprint {summary['fingerprint']}")


def register(groups: CliGroups) -> None:
    """Add the dataset and collect commands."""

    @groups.dataset.command("info")
    def dataset_info(
        path: Annotated[Path, typer.Argument(help="A letac zarr store or the authors' dataset folder.")],
        json_out: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
        seed: Annotated[int, typer.Option(help="Seed of the authors' reader's random draws.")] = 0,
    ) -> None:
        """Counts per material, label ranges, frames, trials, image shape and fingerprint."""
        from letac.datasets import open_dataset
        from letac.datasets.summary import dataset_summary

        summary = dataset_summary(open_dataset(path, seed=seed, allow_partial=True))
        if json_out:
            print(json.dumps(summary, sort_keys=False))
        else:
            _print_info(summary)
        if "warning" in summary:
            print(f"letac: warning: {summary['warning']}", file=sys.stderr)

    @groups.dataset.command("plot")
    def dataset_plot(
        path: Annotated[Path, typer.Argument(help="A letac zarr store or the authors' dataset folder.")],
        out: Annotated[Path, typer.Option("--out", help="PNG to write.")],
        force: Annotated[bool, typer.Option("--force", help="Overwrite an existing PNG.")] = False,
        seed: Annotated[int, typer.Option(help="Seed of the authors' reader's random draws.")] = 0,
        title: Annotated[str, typer.Option(help="Figure title.")] = "",
    ) -> None:
        """p_slip against external load per material (the paper's Fig. 6) and sample frames."""
        from letac.datasets import open_dataset
        from letac.datasets.plotting import plot_dataset

        claim_output_files(out, force=force)
        written = plot_dataset(open_dataset(path, seed=seed), out, title=title)
        print(f"wrote {written}")

    @groups.dataset.command("import-letac")
    def dataset_import(
        src: Annotated[Path, typer.Argument(help="The authors' dataset folder (LeTac-MPC/dataset layout).")],
        dst: Annotated[
            Path, typer.Argument(help="New letac zarr store to write (a partial one from before is resumed).")
        ],
        force: Annotated[
            bool, typer.Option("--force", help="Replace an existing letac store at DST.")
        ] = False,
        seed: Annotated[int, typer.Option(help="Seed of the random training velocities / empty labels.")] = 0,
    ) -> None:
        """Convert the authors' released folders into a letac zarr store (labels resolved).

        The store is marked partial until the last trial is in (train and eval-offline refuse it);
        after Ctrl-C or an error, the same command goes on from where it stopped."""
        from rich.progress import Progress

        from letac.datasets.convert import import_authors_dataset

        with Progress(transient=True) as progress:
            task = progress.add_task("importing trials", total=None)

            def tick(done: int, total: int) -> None:
                progress.update(task, completed=done, total=total)

            n = import_authors_dataset(src, dst, seed=seed, force=force, on_trial=tick)
        print(f"wrote {n} trials to {dst}")

    @groups.root.command("collect")
    def collect(
        out: Annotated[Path, typer.Option("--out", help="Output letac zarr store.")],
        objects: Annotated[
            str,
            typer.Option(
                "--objects", help="Comma-separated catalogue names (default: the four training blocks)."
            ),
        ] = "",
        objects_file: ObjectsFileOption = None,
        trials: Annotated[
            int | None, typer.Option("--trials", help="Contact trials per object (default: config's, 20).")
        ] = None,
        sensor_profile: SensorProfileOption = None,
        config: Annotated[Path | None, typer.Option("--config", help="Collection config TOML.")] = None,
        seed: Annotated[
            int | None,
            typer.Option("--seed", help="Master seed (default: config's, 0); trial seeds derive from it."),
        ] = None,
        workers: WorkersOption = 0,
        resume: Annotated[bool, typer.Option("--resume", help="Continue an interrupted collection.")] = False,
        force: Annotated[bool, typer.Option("--force", help="Replace an existing store.")] = False,
        ray_address: Annotated[
            str | None,
            typer.Option("--ray-address", help="Run trials on a Ray cluster ('auto' or host:port)."),
        ] = None,
        quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar.")] = False,
    ) -> None:
        """Simulated release-until-slip data collection (paper Sec. III-D) into a letac store.

        With --objects-file and no --objects: the four training blocks plus every object of the file."""
        from letac.collect.cli_support import build_collection_config, run_collect_command

        names = ",".join(split_names(objects or None, "--objects") or ())
        with in_flag_words(trials_per_object="--trials", objects="--objects", objects_file="--objects-file"):
            collection = build_collection_config(config, names, trials, seed, objects_file, sensor_profile)
        run_collect_command(
            config=collection,
            out=out,
            workers=workers,
            resume=resume,
            force=force,
            ray_address=ray_address,
            quiet=quiet,
        )
