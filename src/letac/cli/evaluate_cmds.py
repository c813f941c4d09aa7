"""``letac evaluate`` (the paper's experiments) and ``letac demo`` (a reduced suite, < 5 min)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from letac.cli.main import CliGroups
from letac.cli.options import ObjectsFileOption, SensorProfileOption, WorkersOption, split_names

__all__ = ["print_tables", "register"]


def print_tables(summary: Any) -> None:
    """The force table and success rates in the terminal (rich), ours beside the paper's."""
    from rich.console import Console
    from rich.table import Table

    from letac.experiments.paper_reference import PAPER_DAILY_FORCE, PAPER_SUCCESS
    from letac.experiments.report import is_success_experiment

    console = Console(width=200)
    for exp in summary.experiments():
        objs = summary.objects(exp)
        if is_success_experiment(exp):
            table = Table(title=f"{exp} ({objs[0]}): successes, ours vs paper")
            for col in ("controller", "ours", "paper", "details"):
                table.add_column(col)
            for ctrl in summary.controllers:
                cell = summary.cells.get((exp, objs[0], ctrl))
                if cell is None:
                    continue
                successes = PAPER_SUCCESS.get(exp, {}).get(ctrl)
                table.add_row(
                    ctrl,
                    f"{cell.n_success}/{cell.n_trials}",
                    "-" if successes is None else f"{successes}/10",
                    cell.text(),
                )
            console.print(table)
            continue
        table = Table(title=f"{exp}: grip force after stabilisation (ours / paper); * = lowest force")
        table.add_column("object")
        for ctrl in summary.controllers:
            table.add_column(ctrl)
        for obj in objs:
            row = [obj]
            best = summary.lowest_force_controller(exp, obj)
            for ctrl in summary.controllers:
                cell = summary.cells.get((exp, obj, ctrl))
                paper = PAPER_DAILY_FORCE.get(ctrl, {}).get(obj)
                ours = cell.text() if cell else "-"
                mark = "*" if best == ctrl else ""
                row.append(f"{mark}{ours}\n[dim]{paper.text() if paper else '-'}[/dim]")
            table.add_row(*row)
        console.print(table)


#: The sizes of the demo suite, as ``letac.experiments.suites`` builds it (DEMO_DAILY_TRIALS,
#: DEMO_MAX_TRIALS; tests/experiments/test_metrics_and_suites.py ties the two). Literal here so the
#: CLI starts without importing numpy.
SUITE_HELP = (
    "paper: Sec. V, every experiment --trials times per object and controller; demo: the daily "
    "objects 1 trial each, shaking and collision min(--trials, 2) (a few minutes)."
)


def _announce(line: str) -> None:
    typer.echo(f"running the {line}")


def evaluate_cmd(
    out: Annotated[Path, typer.Option("--out", help="Run folder (resumed if it holds the same run).")],
    suite: Annotated[str, typer.Option("--suite", help=SUITE_HELP)] = "paper",
    trials: Annotated[int, typer.Option("--trials", help="Trials per object and controller.")] = 10,
    controllers: Annotated[
        list[str] | None,
        typer.Option(
            "--controllers",
            help="Subset of letac, mpc, pd, open-loop (repeat the option or separate by commas).",
        ),
    ] = None,
    experiments: Annotated[
        list[str] | None,
        typer.Option(
            "--experiments",
            help="Only these experiments (daily, shaking, collision, egg; commas or repeats).",
        ),
    ] = None,
    objects: Annotated[
        list[str] | None,
        typer.Option("--objects", help="Only these objects (catalogue names; commas or repeats)."),
    ] = None,
    objects_file: ObjectsFileOption = None,
    checkpoint: Annotated[Path | None, typer.Option("--checkpoint", help="LeTac-MPC checkpoint.")] = None,
    sensor_profile: SensorProfileOption = None,
    workers: WorkersOption = 0,
    ray_address: Annotated[str | None, typer.Option("--ray-address", help="Run trials on Ray.")] = None,
    seed: Annotated[int, typer.Option("--seed", help="Base seed of the trial randomisation.")] = 0,
    force: Annotated[
        bool, typer.Option("--force", help="Replace a letac run folder in --out (never any other folder).")
    ] = False,
) -> None:
    """Run the paper's experiments in simulation and write results.json, summary.md, report.html.

    Objects of --objects-file join the daily experiment; --experiments and --objects narrow the
    suite (its trials and seeds stay those of the whole suite, so a narrowed run resumes into a
    whole one in the same --out only with the same selection)."""
    from letac.experiments.evaluate import evaluate

    result = evaluate(
        suite_name=suite,
        out_dir=out,
        trials=trials,
        seed=seed,
        controllers=split_names(controllers, "--controllers"),
        objects_file=objects_file,
        experiments=split_names(experiments, "--experiments"),
        objects=split_names(objects, "--objects"),
        sensor_profile=sensor_profile,
        checkpoint=checkpoint,
        workers=workers,
        ray_address=ray_address,
        force=force,
        on_plan=_announce,
    )
    print_tables(result.summary)
    typer.echo(f"{result.n_trials} trials in {result.wall_s:.0f} s; report: {out / 'report.html'}")


def demo_cmd(
    out: Annotated[Path, typer.Option("--out", help="Run folder.")] = Path("runs/demo"),
    full: Annotated[bool, typer.Option("--full", help="The whole paper suite (10 trials).")] = False,
    workers: WorkersOption = 0,
    force: Annotated[
        bool, typer.Option("--force", help="Replace a letac run folder in --out (never any other folder).")
    ] = False,
) -> None:
    """The demo: the shipped simulated-data checkpoint on a reduced suite, tables and a report.

    The demo suite runs each daily object once and the shaking and collision experiments twice,
    per controller (letac, mpc, pd, open-loop); --full runs the paper suite with 10 trials."""
    from letac.experiments.evaluate import default_checkpoint, evaluate

    typer.echo(
        f"LeTac-MPC model: {default_checkpoint().name}, the shipped model that grasps on the demo's "
        "synthetic sensor (7 of the 10 daily objects held in every paper-suite trial; letac-real-dev.pt, "
        "trained on the authors' frames, holds 0 of the 14 demo trials there; docs/sensor.md)"
    )
    result = evaluate(
        suite_name="paper" if full else "demo",
        out_dir=out,
        trials=10 if full else 2,
        workers=workers,
        force=force,
        on_plan=_announce,
    )
    print_tables(result.summary)
    typer.echo(
        f"{result.n_trials} trials in {result.wall_s:.0f} s; report: {(out / 'report.html').resolve()}"
    )


def register(groups: CliGroups) -> None:
    """Add ``evaluate`` and ``demo``."""
    groups.root.command("evaluate")(evaluate_cmd)
    groups.root.command("demo")(demo_cmd)
