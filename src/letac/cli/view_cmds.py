"""``letac view RUN_DIR``: a run folder (or one trial of an evaluate run) in Rerun.

rerun-sdk is optional (``pip install 'letac[viz]'``); without it the command says how to install it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from letac.cli.main import CliGroups

__all__ = ["RERUN_HELP", "register"]

RERUN_HELP = (
    "Log every tick to Rerun: FILE.rrd (written at the end), 'spawn' (a local viewer) or a viewer "
    "address rerun+http://HOST:PORT/proxy. Needs the viz extra: pip install 'letac[viz]'."
)


def register(groups: CliGroups) -> None:
    """Add ``letac view``."""

    @groups.root.command("view")
    def view(
        run_dir: Annotated[
            Path, typer.Argument(help="A `letac run`/`sim episode` --out folder, or an evaluate run.")
        ],
        trial: Annotated[
            str | None, typer.Option(help="For an evaluate run: the trial id (a name in RUN_DIR/trials).")
        ] = None,
        rerun: Annotated[
            str | None,
            typer.Option(
                help="FILE.rrd, 'spawn' or rerun+http://HOST:PORT/proxy (default: an .rrd in RUN_DIR)."
            ),
        ] = None,
        force: Annotated[bool, typer.Option("--force", help="Overwrite an existing .rrd.")] = False,
    ) -> None:
        """Log a finished run to Rerun, tick by tick: tactile frame, markers and their displacement,
        contact, width/speed/force, the MPC's plan over its horizon, QP status, events."""
        from letac.runtime.rerun_view import view_run_folder

        result = view_run_folder(run_dir, trial=trial, target=rerun, force=force)
        line = f"logged {result.ticks} ticks, {result.frames} frames"
        if result.reproduced is not None:
            line += ", re-simulation " + ("matches the run" if result.reproduced else "DIFFERS from the run")
        print(line)
        if result.rrd_path is not None:
            print(f"wrote {result.rrd_path} (open it with `rerun {result.rrd_path}`)")
