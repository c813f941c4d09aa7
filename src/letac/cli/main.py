"""The ``letac`` command line: one Typer app with sub-groups, each command in its own module.

Each module in :data:`COMMAND_MODULES` exposes ``register(groups: CliGroups) -> None`` and adds
its commands to the groups. Modules are imported when the CLI starts, so they must import heavy
dependencies (torch, OpenCV-heavy work, matplotlib) inside the command functions.
Errors derived from :class:`letac.errors.LetacError` are printed as one line on stderr and exit
with status 2 (rule 6 of DESIGN.md).
"""

from __future__ import annotations

import importlib
import sys
from dataclasses import dataclass

import typer

from letac.errors import LetacError

__all__ = ["COMMAND_MODULES", "CliGroups", "build_app", "main"]

COMMAND_MODULES: tuple[str, ...] = (
    "letac.cli.sim_render",
    "letac.cli.sim_objects",
    "letac.cli.sim_episode",
    "letac.cli.tactile_cmds",
    "letac.cli.dataset_cmds",
    "letac.cli.learning_cmds",
    "letac.cli.mpc_cmds",
    "letac.cli.run_cmds",
    "letac.cli.hardware_cmds",
    "letac.cli.evaluate_cmds",
    "letac.cli.response_cmds",
    "letac.cli.sensor_cmds",
    "letac.cli.view_cmds",
    "letac.cli.exchange_cmds",
)


@dataclass(frozen=True)
class CliGroups:
    """The command groups modules add to: ``letac <cmd>``, ``letac sim <cmd>``, ..."""

    root: typer.Typer
    sim: typer.Typer
    bench: typer.Typer
    tactile: typer.Typer
    dataset: typer.Typer
    sensor: typer.Typer


def build_app() -> typer.Typer:
    """Create the Typer application with every registered command."""

    def group(help_text: str) -> typer.Typer:
        return typer.Typer(
            help=help_text, no_args_is_help=True, pretty_exceptions_enable=False, add_completion=False
        )

    root = group("Tactile-reactive grasping with a learned MPC (LeTac-MPC).")
    groups = CliGroups(
        root=root,
        sim=group("The built-in GelSight and grasp simulator."),
        bench=group("Benchmarks; each prints one JSON object."),
        tactile=group("Tactile perception on simulated or real frames."),
        dataset=group("Grasp data sets: inspect, plot, import, export (LeRobot)."),
        sensor=group("A tactile sensor's appearance: measure, compare real and simulated."),
    )
    root.add_typer(groups.sim, name="sim")
    root.add_typer(groups.bench, name="bench")
    root.add_typer(groups.tactile, name="tactile")
    root.add_typer(groups.dataset, name="dataset")
    root.add_typer(groups.sensor, name="sensor")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(groups)
    return root


def main(argv: list[str] | None = None) -> None:
    """Entry point of the ``letac`` console script."""
    app = build_app()
    try:
        app(args=argv, prog_name="letac")
    except LetacError as exc:
        print(f"letac: error: {exc}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:
        print("letac: interrupted; rerun with --resume where the command supports it", file=sys.stderr)
        sys.exit(130)


if __name__ == "__main__":
    main()
