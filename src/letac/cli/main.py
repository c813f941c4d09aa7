"""The ``letac`` command line: one Typer app with sub-groups, each command in its own module.

Each module in :data:`COMMAND_MODULES` exposes ``register(groups: CliGroups) -> None`` and adds
its commands to the groups. Modules are imported when the CLI starts, so they must import heavy
dependencies (torch, OpenCV-heavy work, matplotlib) inside the command functions.
Errors derived from :class:`letac.errors.LetacError` are printed as one line on stderr and exit
with status 2 (rule 6 of DESIGN.md); Ctrl-C exits with 130, printing how to resume where the
command said (:class:`letac.errors.RunInterrupted`).
"""

from __future__ import annotations

import importlib
import sys
from dataclasses import dataclass

import typer

from letac.errors import LetacError, RunInterrupted

__all__ = ["COMMAND_MODULES", "CliGroups", "build_app", "main"]

COMMAND_MODULES: tuple[str, ...] = (
    "letac.cli.sim_render",
    "letac.cli.sim_objects",
    "letac.cli.sim_episode",
    "letac.cli.tactile_cmds",
    "letac.cli.dataset_cmds",
    "letac.cli.learning_cmds",
    "letac.cli.bench_cmds",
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

    def show_version(value: bool) -> None:
        if value:
            from letac.version import code_version

            typer.echo(f"letac {code_version()}")
            raise typer.Exit()

    @root.callback()
    def _root(
        version: bool = typer.Option(
            False,
            "--version",
            callback=show_version,
            is_eager=True,
            help="Print letac's version (as the manifests record it: package + git commit) and exit.",
        ),
    ) -> None:
        """Tactile-reactive grasping with a learned MPC (LeTac-MPC)."""
        del version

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
    except (KeyboardInterrupt, SystemExit) as exc:
        # Typer turns Ctrl-C into a silent exit 130; the command's own note (how far it got and
        # how to resume) rides on the KeyboardInterrupt at the root of that exit.
        if isinstance(exc, SystemExit) and exc.code != 130:
            raise
        note = _interrupt_note(exc)
        print(f"letac: interrupted{': ' + note if note else ''}", file=sys.stderr)
        sys.exit(130)


def _interrupt_note(exc: BaseException) -> str:
    """The message of the :class:`RunInterrupted` behind ``exc`` (via its causes), or ""."""
    seen: set[int] = set()
    todo: list[BaseException | None] = [exc]
    while todo:
        cur = todo.pop()
        if cur is None or id(cur) in seen:
            continue
        seen.add(id(cur))
        if isinstance(cur, RunInterrupted):
            return str(cur)
        todo += [cur.__cause__, cur.__context__]
    return ""


if __name__ == "__main__":
    main()
